"""Sample efficiency on the simulator: how fast the paper's task learns, per configuration, scored the paper's way.

Runs ``programs/pickup_rod.rp`` through the interpreter on the simulated
cell, 100 executions per seed, the same seeds (hence the same sensors and the
same rods) for every configuration:

* ``paper`` — the paper's method: ``ESTIMATOR linear`` (no forgetting, a
  fixed reference), the bisecting-line start, one reading per signal
  (``SAMPLES 1`` on every mapping);
* ``default`` — the program as shipped (its rows, the project's defaults);
* ``isotonic`` — the default with ``ESTIMATOR isotonic`` on both mappings:
  what the hybrid's rational prior buys;
* ``oracle`` — the **noise floor**: f_est is the true change function of
  this seed's sensors (sampled noise-free from the simulator), never changed,
  s_ref fixed, the default's reading budget. What noise leaves of the task;
  not a bound on learning with that budget;
* ``bound`` — the oracle reading the mean of :data:`MANY` readings per
  signal on every mapping: what the task leaves with (nearly) no noise;
* ``no learning`` — the bisecting line forever, nothing added to S. For the
  rotation this is also *secant without memory*.

Printed (rates as defined in docs/report.md and ``rplang.report``), mean ±
standard deviation over seeds: per mapping hits overall and in the last 20,
the execution at which the rolling-20 hit rate first reaches 95 % (median
over seeds; a run that never reaches it counts as beyond the last); Distance
searches per 100 executions, overall and in the executions [1, 10), [10, 30),
[30, 100], and the older "estimate error within tolerance" rate (NOT a hit);
Rotation one-motion rate where a motion was needed and motions per
execution; readings per execution of each mapping; robot motions and the
simulated cycle time per execution (and its excess over ``paper``); failed
executions.

Run through the sweep API (:mod:`rplang.sweep`): one sweep whose
configurations are the ones above (key paths of ``mapping.*`` rows and
``run.calibration``), on seeds N.. with every seed its own pair of sensor
units (``cell.units = "seed"``), a learning curve per execution (``block =
1``: the search bands), on every local core.

Usage: ``python benchmarks/learning.py [--seeds N] [--first-seed N] [--executions N] [--quick] [--noise V]
[--cell FILE] [--configs a,b]``. Nothing is asserted; the figures go into docs/paper-reproduction.md. The study
functions (:func:`study`, :func:`figures`, :func:`table`) are importable.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.backends.sim.cell import DistanceSensor, default_cell_path, load_cell  # noqa: E402
from rplang.sweep import Axis, Sweep, run_sweep  # noqa: E402

PROGRAM = ROOT / "programs" / "pickup_rod.rp"
#: The bound's readings per signal (s_ref keeps its 10): the noise of their mean is a tenth of one reading's.
MANY = 100
#: Each configuration as the sweep's keys: mapping rows on every mapping, and the run's calibration.
SETTINGS: dict[str, dict[str, object]] = {
    "paper": {"mapping.*.ESTIMATOR": "linear", "mapping.*.SAMPLES": 1},
    "default": {},
    "isotonic": {"mapping.*.ESTIMATOR": "isotonic"},
    "oracle": {"run.calibration": "oracle", "mapping.*.REFERENCE": "fixed"},
    "bound": {"run.calibration": "oracle", "mapping.*.REFERENCE": "fixed", "mapping.*.SAMPLES": MANY},
    "no learning": {"run.calibration": "frozen"},
}
CONFIGS = tuple(SETTINGS)
#: Distance searches are also counted over these execution bands (first execution, one past the last).
BANDS = ((1, 10), (10, 30), (30, 101))
UNITS_PER_SEED = Axis("cell.units", ("seed",))  # every seed its own pair of sensor units
#: One run's line of the results (:mod:`rplang.sweep.results`).
Run = dict[str, Any]


class StudyError(Exception):
    """Runs of the study that could not run (a bad cell, a program error): their messages."""


def study(
    seeds: int,
    executions: int,
    configs: list[str],
    noise: float | None = None,
    cell_path: Path | None = None,
    first_seed: int = 1,
) -> dict[str, list[Run]]:
    """Every configuration over ``seeds`` seeds from ``first_seed`` on: name -> one run's results per seed."""
    cell = cell_path or default_cell_path()
    grid = [UNITS_PER_SEED]
    if noise is not None:  # a sensitivity study: every distance sensor's noise sigma (V) replaced
        sensors = [n for n, s in load_cell(cell).sensors.items() if isinstance(s, DistanceSensor)]
        grid.append(Axis(f"sensors.{{{','.join(sensors)}}}.noise", (noise,)))
    sweep = Sweep(str(PROGRAM), executions=executions, seeds=tuple(range(first_seed, first_seed + seeds)),
                  grid=tuple(grid), configurations={c: SETTINGS[c] for c in configs}, cell=str(cell),
                  block=1)  # fmt: skip
    result = run_sweep(sweep)
    if result.errors:
        raise StudyError(sorted({r["error"] for r in result.errors}))
    return {c: [r for r in result.rows if r["label"]["configuration"] == c] for c in configs}


def rolling_at(run: Run, mapping: str, beyond: int) -> int:
    reached = run["mappings"][mapping]["reached_at"]
    return reached if reached is not None else beyond


def figures(runs: list[Run], executions: int) -> dict[str, list[float]]:
    """Per-seed values of every printed figure (rates in [0, 1], searches per 100 executions)."""
    out: dict[str, list[float]] = {}

    def put(key: str, value: float | None) -> None:
        out.setdefault(key, []).append(value or 0.0)

    for r in runs:
        d, rot = r["mappings"]["Distance"], r["mappings"]["Rotation"]
        for key, mapping in (("d", "Distance"), ("r", "Rotation")):
            m = r["mappings"][mapping]
            put(f"{key}.hits", m["hit_rate"])
            put(f"{key}.last", m["last"])
            put(f"{key}.at", rolling_at(r, mapping, executions + 1))
            put(f"{key}.readings", m["readings"])
        put("d.searches", 100 * d["searches"] / max(1, d["executions"]))
        searched = r["blocks"]["Distance"]["searches"]  # per execution (a block of 1): 1 searched, None not used
        for first, end in BANDS:
            put(f"d.searches[{first},{end})", float(sum(s for s in searched[first - 1 : end - 1] if s is not None)))
        put("d.tolerance", d["within_tolerance_rate"])
        put("r.recognised", rot["recognised_rate"])
        put("r.motions", rot["corrections"])
        put("moves", r["moves"])
        put("cycle", r["cycle_time_mean"])
        put("failed", float(r["failed"]))
    return out


def mean_sd(values: list[float], fmt: Callable[[float], str]) -> str:
    if len(values) < 2:
        return fmt(values[0]) if values else "-"
    return f"{fmt(statistics.fmean(values))} ± {fmt(statistics.stdev(values))}"


def pct(v: float) -> str:
    return f"{100 * v:.1f}%"


def num(v: float) -> str:
    return f"{v:.2f}"


def _at(values: list[float], executions: int) -> str:
    at = statistics.median(values)
    return f"> {executions}" if at > executions else f"{at:g}"


#: (heading, key, format): a row of a table; a format None prints the median execution number.
Row = tuple[str, str, Callable[[float], str] | None]


def mapping_rows(key: str, hits: str, *own: Row) -> tuple[Row, ...]:
    """A mapping's rows (its figures' keys start with ``key``): hits, last 20, rolling-20, its own, readings."""
    return (
        (hits, f"{key}.hits", pct),
        ("last 20", f"{key}.last", pct),
        ("rolling-20≥95% at", f"{key}.at", None),
        *own,
        ("readings/exec", f"{key}.readings", num),
    )


DISTANCE = mapping_rows(
    "d",
    "hits",
    ("searches/100", "d.searches", num),
    *((f"searches in [{a},{min(b, 101) - 1}]", f"d.searches[{a},{b})", num) for a, b in BANDS),
    ("est. err. within tol. (not a hit)", "d.tolerance", pct),
)
ROTATION = mapping_rows(
    "r",
    "hits (≤ 1 motion)",
    ("one-motion where a motion was needed", "r.recognised", pct),
    ("motions/exec", "r.motions", num),
)
RUN: tuple[Row, ...] = (
    ("robot motions/exec", "moves", num),
    ("cycle time (s)", "cycle", num),
)


def table(results: dict[str, list[Run]], executions: int) -> list[str]:
    """The figures as text: one block per mapping and one for the run, a column per configuration."""
    data = {name: figures(reports, executions) for name, reports in results.items()}
    width = 17
    lines: list[str] = []

    def block(title: str, rows: tuple[Row, ...]) -> None:
        lines.append(title)
        lines.append(f"  {'':<38}" + "".join(f"{name:>{width}}" for name in data))
        for heading, key, fmt in rows:
            cells = [_at(d[key], executions) if fmt is None else mean_sd(d[key], fmt) for d in data.values()]
            lines.append(f"  {heading:<38}" + "".join(f"{c:>{width}}" for c in cells))
        lines.append("")

    block("Distance (Case 1): a hit is an update at the estimate's pose; any other update is a search", DISTANCE)
    block("Rotation (Case 2): a hit is at most one corrective motion; one reading per correction", ROTATION)
    block("The run", RUN)
    if "paper" in data:
        paper = statistics.fmean(data["paper"]["cycle"])
        excess = [f"{100 * (statistics.fmean(d['cycle']) / paper - 1):+.1f}%" for d in data.values()]
        lines.insert(len(lines) - 1, f"  {'cycle time against paper':<38}" + "".join(f"{c:>{width}}" for c in excess))
    failed = [f"{sum(d['failed']):g}" for d in data.values()]
    lines.insert(len(lines) - 1, f"  {'failed executions (all seeds)':<38}" + "".join(f"{c:>{width}}" for c in failed))
    if "oracle" in data and "default" in data:
        floor, ours = statistics.fmean(data["oracle"]["d.searches"]), statistics.fmean(data["default"]["d.searches"])
        ratio = f"{ours / floor:.1f}×" if floor > 0 else "-"
        lines.append(f"Distance searches/100: default {ours:.2f}, noise floor (oracle) {floor:.2f}: {ratio}")
    return lines


def summary(results: dict[str, list[Run]], executions: int) -> dict[str, Any]:
    """The means of every figure per configuration (for other tools)."""
    return {name: {k: statistics.fmean(v) for k, v in figures(r, executions).items()} for name, r in results.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1, help="seeds from this on (e.g. 21: held-out seeds)")
    parser.add_argument("--executions", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="3 seeds (CI)")
    parser.add_argument("--noise", type=float, default=None, metavar="V", help="replace the sensors' noise sigma (V)")
    parser.add_argument("--cell", type=Path, default=None, help="another cell file (e.g. benchmarks/tanh.cell.toml)")
    parser.add_argument("--configs", default=",".join(CONFIGS), help="comma-separated, of: " + ", ".join(CONFIGS))
    args = parser.parse_args()
    seeds = 3 if args.quick else args.seeds
    configs = [c.strip() for c in args.configs.split(",") if c.strip()]
    unknown = [c for c in configs if c not in CONFIGS]
    if unknown:
        parser.error(f"unknown configuration {unknown[0]!r}; choose from {', '.join(CONFIGS)}")
    noise = f", sensor noise {1000 * args.noise:g} mV" if args.noise is not None else ""
    cell = f", cell {args.cell}" if args.cell is not None else ""
    runs = f"{args.executions} executions × {seeds} seeds"
    if args.first_seed != 1:
        runs += f" (seeds {args.first_seed}-{args.first_seed + seeds - 1})"
    print(f"Learning on the simulator: programs/pickup_rod.rp, {runs}{noise}{cell}\n")
    try:
        results = study(seeds, args.executions, configs, args.noise, args.cell, args.first_seed)
    except StudyError as error:
        sys.exit("runs that could not run:\n  " + "\n  ".join(error.args[0]))
    for line in table(results, args.executions):
        print(line)


if __name__ == "__main__":  # the sweep's process pool re-imports this file in its workers
    main()
