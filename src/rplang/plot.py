"""Plots of a run: how the calibration evolved (the paper's Figures 5–9), with matplotlib's Agg backend.

From a report (the JSON of ``rp run --report``, or ``Report.to_json()``):

* ``<mapping>-estimate.png`` — f_est after 0, 10 and the last execution over
  RANGE, the tuples of S as points (by source), the true change function
  where the backend knows it (Figures 5–7);
* ``<mapping>-hits.png`` — hit (1) or miss (0) per execution as dots, with
  the overall and rolling-20 hit rates as lines (Figures 8–9);
* ``run.png`` — corrective motions per execution (Case 2 mappings) and the
  cycle time per execution.

Every estimate is refitted here exactly as the engine fitted it, from the
spec and the tuples gathered up to that execution.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from rplang.engine.calibration import Calibration
from rplang.engine.spec import MappingSpec, spec_from_json
from rplang.messages import counted
from rplang.report import WINDOW

SOURCE_STYLE = {
    "update": ("o", "tab:blue"),
    "secant": ("s", "tab:orange"),
    "initial": ("^", "tab:green"),
    "import": ("D", "tab:purple"),
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # no display needed
    import matplotlib.pyplot as plt

    return plt


def estimate_at(spec: MappingSpec, tuples: Sequence[Sequence[Any]], upto: int) -> Calibration:
    """The calibration as it stood after execution ``upto`` (tuples: [x, s, execution, source])."""
    cal = Calibration(spec)  # holds the INITIAL TABLE already
    for x, s, n, source in tuples:
        if source != "initial" and int(n) <= upto:
            cal.data.append(float(x), float(s), 0.0, str(source), int(n))
    return cal


def plot_estimate(
    ax: Any, spec: MappingSpec, tuples: Sequence[Sequence[Any]], true_curve: Sequence[Sequence[float]] | None,
    snapshots: Sequence[int],
) -> None:  # fmt: skip
    """f_est at each snapshot (after that many executions), the tuples, and the true curve, on ``ax``."""
    low, high = spec.range
    grid = [low + (high - low) * i / 200 for i in range(201)]
    if true_curve:
        ax.plot([p[0] for p in true_curve], [p[1] for p in true_curve], color="black", lw=2.5, alpha=0.35,
                label="true change function")  # fmt: skip
    styles = ("--", "-.", "-")
    for i, upto in enumerate(snapshots):
        est = estimate_at(spec, tuples, upto).estimate
        label = "initial estimate" if upto == 0 else f"f_est after {counted(upto, 'execution')}"
        ax.plot(grid, [est(x) for x in grid], styles[min(i, 2)], lw=1.6, label=label)
    for source, (marker, color) in SOURCE_STYLE.items():
        points = [(float(t[0]), float(t[1])) for t in tuples if t[3] == source]
        if points:
            ax.scatter([p[0] for p in points], [p[1] for p in points], s=14, marker=marker, color=color,
                       alpha=0.7, label=f"tuples ({source})", zorder=3)  # fmt: skip
    ax.axhline(0, color="grey", lw=0.6)
    ax.axvline(0, color="grey", lw=0.6)
    ax.set_xlim(low, high)
    ax.set_xlabel(f"offset of the object from the reference ({spec.unit})")
    ax.set_ylabel("signal change s − s_ref (sensor units)")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)


def plot_report(data: Mapping[str, Any], out: str | Path) -> list[Path]:
    """Write the run's PNGs into ``out`` (created); returns their paths."""
    plt = _pyplot()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    executions = data["executions"]
    last = executions[-1]["number"] if executions else 0
    first = executions[0]["number"] - 1 if executions else 0
    written = []
    program = Path(str(data.get("program", ""))).name
    if data.get("interrupted"):  # the plots show only the executions that finished before Ctrl-C
        program += " (run interrupted)"
    for name, calib in data.get("calibrations", {}).items():
        spec = spec_from_json(calib["spec"])
        if spec.is_nd:  # a curve is drawn over one dimension: an n-D mapping gets its hits plot only
            written.append(_save(plt, _hits_figure(plt, executions, name, spec, program), folder / f"{name}-hits.png"))
            continue
        snapshots = sorted({first, min(first + 10, last), last})
        fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
        plot_estimate(ax, spec, calib["tuples"], calib.get("true_curve"), snapshots)
        ax.set_title(f"{program}: mapping {name} ({spec.kind.lower()} {spec.axis}) — the change function learnt")
        written.append(_save(plt, fig, folder / f"{name}-estimate.png"))

        fig = _hits_figure(plt, executions, name, spec, program)
        written.append(_save(plt, fig, folder / f"{name}-hits.png"))

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6.5), dpi=110, sharex=True)
    numbers = [e["number"] for e in executions]
    for name, calib in data.get("calibrations", {}).items():
        if calib["spec"]["modifies"]:
            top.plot(numbers, [e["mappings"].get(name, {}).get("corrections", 0) for e in executions], ".-",
                     label=f"{name}: corrective motions")  # fmt: skip
    top.set_ylabel("motions per execution")
    top.set_title(f"{program}: corrective motions and cycle time per execution")
    if top.get_legend_handles_labels()[0]:
        top.legend(fontsize=8)
    top.grid(alpha=0.3)
    bottom.plot(numbers, [e["cycle_time"] for e in executions], ".-", color="tab:purple", label="cycle time")
    failed = [e["number"] for e in executions if e["error"]]
    if failed:
        bottom.scatter(failed, [0] * len(failed), marker="x", color="red", label="failed execution", zorder=3)
    bottom.set_xlabel("execution")
    bottom.set_ylabel("cycle time (s, simulated)")
    bottom.legend(fontsize=8)
    bottom.grid(alpha=0.3)
    written.append(_save(plt, fig, folder / "run.png"))
    return written


def _hits_figure(plt: Any, executions: Sequence[Mapping[str, Any]], name: str, spec: MappingSpec, program: str) -> Any:
    """Hit or miss per execution and the hit rates; the legend below the axes, where it covers no late miss."""
    numbers = [e["number"] for e in executions if e["mappings"].get(name, {}).get("hit") is not None]
    hits = [1.0 if e["mappings"][name]["hit"] else 0.0 for e in executions if e["number"] in set(numbers)]
    fig, ax = plt.subplots(figsize=(8, 5), dpi=110, layout="constrained")
    overall = [sum(hits[: i + 1]) / (i + 1) for i in range(len(hits))]
    rolling = [sum(hits[max(0, i - WINDOW + 1) : i + 1]) / min(WINDOW, i + 1) for i in range(len(hits))]
    what = "no search needed" if not spec.modifies else "one corrective motion or none"
    ax.scatter(numbers, hits, s=10, color="tab:red", label=f"hit: {what} (1) or not (0)", zorder=3)
    ax.plot(numbers, overall, color="tab:green", label="hit rate over all executions so far")
    ax.plot(numbers, rolling, color="tab:blue", label=f"hit rate over the last {WINDOW}")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("execution")
    ax.set_ylabel("hit (0/1), hit rate")
    ax.set_title(f"{program}: mapping {name} — how often the estimate was right")
    fig.legend(fontsize=8, loc="outside lower center", ncol=2)
    ax.grid(alpha=0.3)
    return fig


def plot_stored(spec: MappingSpec, tuples: Sequence[Sequence[Any]], file: str | Path, title: str) -> Path:
    """``rp calib show MAPPING --plot FILE``: the stored tuples and the estimate now."""
    plt = _pyplot()
    last = max((int(t[2]) for t in tuples), default=0)
    fig, ax = plt.subplots(figsize=(8, 5.5), dpi=110)
    plot_estimate(ax, spec, tuples, None, [0, last] if last else [0])
    ax.set_title(title)
    return _save(plt, fig, Path(file))


def _save(plt: Any, fig: Any, path: Path) -> Path:
    if fig.get_layout_engine() is None:  # a constrained figure lays itself out
        fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
