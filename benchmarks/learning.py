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

Usage: ``python benchmarks/learning.py [--seeds N] [--first-seed N] [--executions N] [--quick] [--noise V]
[--cell FILE] [--configs a,b]``. Nothing is asserted; the figures go into docs/paper-reproduction.md. The study
functions (:func:`run_config`, :func:`study`, :func:`figures`) are importable.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.api import Loaded, load  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.backends.sim.cell import Cell, DistanceSensor, default_cell_path, load_cell  # noqa: E402
from rplang.calibrations import task_axes  # noqa: E402
from rplang.engine.calibration import Calibration  # noqa: E402
from rplang.engine.spec import MappingSpec  # noqa: E402
from rplang.geometry import Pose  # noqa: E402
from rplang.report import Report  # noqa: E402
from rplang.session import Session  # noqa: E402

PROGRAM = ROOT / "programs" / "pickup_rod.rp"
CONFIGS = ("paper", "default", "isotonic", "oracle", "bound", "no learning")
#: The bound's readings per signal (s_ref keeps its 10): the noise of their mean is a tenth of one reading's.
MANY = 100
#: Distance searches are also counted over these execution bands (first execution, one past the last).
BANDS = ((1, 10), (10, 30), (30, 101))


class Frozen(Calibration):
    """A calibration that never adds to S (the oracle's, and no learning's)."""

    def add(self, x: float, s: float, time: float, source: str) -> None:
        pass


def with_noise(cell: Cell, sigma: float, **changes: float) -> Cell:
    """The cell with every distance sensor's noise sigma (V) replaced (and other fields, e.g. spike_rate)."""
    sensors = {
        n: dataclasses.replace(s, noise=sigma, **changes) if isinstance(s, DistanceSensor) else s
        for n, s in cell.sensors.items()
    }
    return dataclasses.replace(cell, sensors=sensors)


def true_table(cell: Cell, seed: int, spec: MappingSpec, position: Pose) -> tuple[tuple[float, float], ...]:
    """The change function of this seed's sensors, sampled without noise by the simulator.

    ``position`` is the mapping's POSITION; the offsets are along its task axes (FRAME WORLD: the world's).
    """
    backend = SimBackend(cell, seed=seed, units=seed)
    axes = task_axes(spec, position)
    return tuple(backend.true_curve(axes, spec.kind, spec.axis, spec.sensors.terms, spec.range, position=position))


def config_spec(name: str, spec: MappingSpec) -> MappingSpec:
    """A mapping's spec as configuration ``name`` runs it."""
    if name == "paper":
        return dataclasses.replace(spec, estimator="linear", samples=1)
    if name == "isotonic":
        return dataclasses.replace(spec, estimator="isotonic")
    if name == "oracle":
        return dataclasses.replace(spec, reference="fixed")
    if name == "bound":
        return dataclasses.replace(spec, reference="fixed", samples=MANY)
    return spec


def run_config(
    name: str, seed: int, executions: int, cell: Cell, base: Loaded, rows: dict[str, object] | None = None
) -> Report:
    """One run of ``base`` on ``cell``: configuration ``name``, and ``rows`` set on every mapping's spec."""
    backend = SimBackend(cell, seed=seed, units=seed)  # every seed its own pair of sensor units
    program = base.program
    mappings = {k: config_spec(name, dataclasses.replace(v, **(rows or {}))) for k, v in program.mappings.items()}
    program = dataclasses.replace(program, mappings=mappings)
    calibration = None
    if name in ("oracle", "bound", "no learning"):

        def calibration(spec: MappingSpec, frame: Pose) -> Calibration:
            if name != "no learning":
                spec = dataclasses.replace(spec, initial_table=true_table(cell, seed, spec, frame))
            return Frozen(spec)

    return Session(program, backend, base.builtins, out=lambda _: None, calibration=calibration).run(executions)


def study(
    seeds: int,
    executions: int,
    configs: list[str],
    noise: float | None = None,
    cell_path: Path | None = None,
    first_seed: int = 1,
) -> dict[str, list[Report]]:
    """Every configuration over ``seeds`` seeds from ``first_seed`` on: name -> one report per seed."""
    cell = load_cell(cell_path or default_cell_path())
    if noise is not None:  # a sensitivity study
        cell = with_noise(cell, noise)
    base = load(PROGRAM, backend=SimBackend(cell))
    chosen = range(first_seed, first_seed + seeds)
    return {c: [run_config(c, seed, executions, cell, base) for seed in chosen] for c in configs}


def rolling_at(report: Report, mapping: str, beyond: int) -> int:
    reached = report.summary(mapping).reached_at
    return reached if reached is not None else beyond


def figures(reports: list[Report], executions: int) -> dict[str, list[float]]:
    """Per-seed values of every printed figure (rates in [0, 1], searches per 100 executions)."""
    out: dict[str, list[float]] = {}

    def put(key: str, value: float) -> None:
        out.setdefault(key, []).append(value)

    for r in reports:
        d, rot = r.summary("Distance"), r.summary("Rotation")
        put("d.hits", d.hit_rate or 0.0)
        put("d.last", d.last or 0.0)
        put("d.at", rolling_at(r, "Distance", executions + 1))
        put("d.searches", 100 * d.searches / max(1, d.executions))
        for first, end in BANDS:
            band = [
                e.mappings["Distance"] for e in r.executions if first <= e.number < end and "Distance" in e.mappings
            ]
            put(f"d.searches[{first},{end})", float(sum(m.searched for m in band)))
        put("d.tolerance", d.within_tolerance_rate or 0.0)
        put("d.readings", d.readings or 0.0)
        put("r.hits", rot.hit_rate or 0.0)
        put("r.last", rot.last or 0.0)
        put("r.at", rolling_at(r, "Rotation", executions + 1))
        put("r.recognised", rot.recognised_rate or 0.0)
        put("r.motions", rot.corrections or 0.0)
        put("r.readings", rot.readings or 0.0)
        done = [e for e in r.executions if e.error is None]
        put("moves", statistics.fmean(e.moves for e in done) if done else 0.0)
        put("cycle", r.cycle_time() or 0.0)
        put("failed", float(r.failures))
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


#: (heading, key, format): the rows of each table; a format None prints the median execution number.
DISTANCE: tuple[tuple[str, str, Callable[[float], str] | None], ...] = (
    ("hits", "d.hits", pct),
    ("last 20", "d.last", pct),
    ("rolling-20≥95% at", "d.at", None),
    ("searches/100", "d.searches", num),
    *((f"searches in [{a},{min(b, 101) - 1}]", f"d.searches[{a},{b})", num) for a, b in BANDS),
    ("est. err. within tol. (not a hit)", "d.tolerance", pct),
    ("readings/exec", "d.readings", num),
)
ROTATION: tuple[tuple[str, str, Callable[[float], str] | None], ...] = (
    ("hits (≤ 1 motion)", "r.hits", pct),
    ("last 20", "r.last", pct),
    ("rolling-20≥95% at", "r.at", None),
    ("one-motion where a motion was needed", "r.recognised", pct),
    ("motions/exec", "r.motions", num),
    ("readings/exec", "r.readings", num),
)
RUN: tuple[tuple[str, str, Callable[[float], str] | None], ...] = (
    ("robot motions/exec", "moves", num),
    ("cycle time (s)", "cycle", num),
)


def table(results: dict[str, list[Report]], executions: int) -> list[str]:
    """The figures as text: one block per mapping and one for the run, a column per configuration."""
    data = {name: figures(reports, executions) for name, reports in results.items()}
    width = 17
    lines: list[str] = []

    def block(title: str, rows: tuple[tuple[str, str, Callable[[float], str] | None], ...]) -> None:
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


def summary(results: dict[str, list[Report]], executions: int) -> dict[str, Any]:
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
    results = study(seeds, args.executions, configs, args.noise, args.cell, args.first_seed)
    for line in table(results, args.executions):
        print(line)


if __name__ == "__main__":
    main()
