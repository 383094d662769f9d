"""Issue 17: one 3-D mapping (Broyden) against three 1-D mappings (secant) against an oracle, on the plate cell.

Runs ``programs/locate_part.rp`` (one mapping over x, y and the turn about z) and
``programs/locate_part_1d.rp`` (three mappings, one per offset, the same sensor expressions,
SNRs, ranges and initial slopes) on ``programs/locate_part.cell.toml`` for N seeds × M
executions; every seed has its own sensor units and its own parts, and every configuration
meets the same ones. ``3-D, rbf`` is the 3-D program with ``ESTIMATOR rbf`` (scattered-data
interpolation of the inverse, :mod:`rplang.engine.ndchangefn`); ``oracle`` is the 3-D program
whose f_est is the true change function of this seed's sensors, sampled noise-free by the
simulator on a 5×5×5 grid, never changed.

Printed per configuration, mean ± standard deviation over seeds:

* ``estimate within tolerance`` — the issue's hit: executions whose first estimate of the part's
  offsets was within TOLERANCE_MM, TOLERANCE_MM, TOLERANCE_DEG of the truth in all three offsets;
* ``right first time`` — executions in which every signal was at its reference after at most one
  corrective motion per mapping (docs/report.md's Case 2 hit; for three 1-D mappings: all three hit,
  so up to three motions);
* each with hits overall, in the last 20, and ``95% from``: the median execution at which 19 of the
  last 20 were hits (rolling-20 ≥ 95 %; "> M" when the median seed never gets there);
* ``corrective motions`` per execution, overall and in the last 20, every mapping's summed;
  ``failed`` — executions that ended in an error.

Usage: ``python benchmarks/ndim.py [--seeds N] [--executions N] [--quick]``. Nothing is asserted; the
figures go into docs/engine.md and docs/tasks.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import statistics
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from learning import mean_sd, num, pct  # noqa: E402
from rplang.api import load_source  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.backends.sim.cell import Cell, load_cell  # noqa: E402
from rplang.backends.sim.model import DistanceSensor, Distribution  # noqa: E402
from rplang.engine.ndcalibration import NdCalibration  # noqa: E402
from rplang.engine.spec import MappingSpec  # noqa: E402
from rplang.report import ExecutionRecord, Report  # noqa: E402
from rplang.session import Session  # noqa: E402

PROGRAMS = {
    "3-D mapping": ROOT / "programs" / "locate_part.rp",
    "3-D, rbf": ROOT / "programs" / "locate_part.rp",  # the program with ESTIMATOR rbf
    "three 1-D": ROOT / "programs" / "locate_part_1d.rp",
    "oracle 3-D": ROOT / "programs" / "locate_part.rp",
}
CELL = ROOT / "programs" / "locate_part.cell.toml"
#: An estimate within these of the truth is right (about what an SNR of 4-6 counts hides on this cell).
TOLERANCE_MM, TOLERANCE_DEG = 3.0, 1.0
#: The offsets (mm, mm, deg) the oracle's grid spans: the cell's, and a margin.
GRID = ((-20.0, 20.0), (-20.0, 20.0), (-5.0, 5.0))


class Frozen(NdCalibration):
    """An n-D calibration that never adds to S (the oracle's)."""

    def add(self, x: np.ndarray, s: np.ndarray, time: float, source: str) -> None:
        pass


def true_tuples(cell: Cell, seed: int, spec: MappingSpec) -> list[tuple[list[float], list[float]]]:
    """The plate's change function for this seed's sensors, noise-free, on a 5×5×5 grid of offsets."""
    quiet = dataclasses.replace(
        cell,
        sensors={n: dataclasses.replace(s, noise=0.0, spike_rate=0.0) if isinstance(s, DistanceSensor) else s
                 for n, s in cell.sensors.items()},
    )  # fmt: skip
    name, plate = next(iter(quiet.objects.items()))

    def signals(offsets: Sequence[float]) -> list[float]:
        draws = {k: Distribution("normal", v, 0.0) for k, v in zip("xya", offsets, strict=True)}
        twin = SimBackend(dataclasses.replace(quiet, objects={name: dataclasses.replace(plate, offsets=draws)}),
                          seed=seed, units=seed)  # fmt: skip
        twin.reset(1)
        return [sum(k * twin.read(n) for n, k in signal.terms) for signal in spec.signals]

    reference = signals((0.0, 0.0, 0.0))
    axes = [np.linspace(low, high, 5) for low, high in GRID]
    return [
        (list(point), [s - r for s, r in zip(signals(point), reference, strict=True)])
        for point in itertools.product(*axes)
    ]


def run(config: str, seed: int, executions: int) -> Report:
    program = PROGRAMS[config]
    cell = load_cell(program.with_suffix(".cell.toml"))
    text = program.read_text()
    if config == "3-D, rbf":
        text = text.replace("  SAMPLES   4;", "  SAMPLES   4; ESTIMATOR rbf;")
        assert "ESTIMATOR rbf" in text, "programs/locate_part.rp's SAMPLES row moved"
    loaded = load_source(text, str(program), backend=SimBackend(cell))
    backend = SimBackend(cell, seed=seed, units=seed)
    session = Session(loaded.program, backend, loaded.builtins, out=lambda _: None)
    if config.startswith("oracle"):

        def make(spec: MappingSpec) -> NdCalibration:
            cal = Frozen(spec)
            for x, s in true_tuples(cell, seed, spec):
                NdCalibration.add(cal, np.array(x), np.array(s), 0.0, "initial")
            return cal

        session.calibrations.nd.make = make
    return session.run(executions)


def right_first(record: ExecutionRecord) -> bool:
    return record.error is None and all(m.hit for m in record.mappings.values())


#: Each mapping's units, one per dimension.
UNITS = {"Part": ("mm", "mm", "deg"), "PartX": ("mm",), "PartY": ("mm",), "PartTurn": ("deg",)}


def within(record: ExecutionRecord) -> bool:
    """Every offset's first estimate within tolerance of the truth."""
    if record.error is not None:
        return False
    for name, stats in record.mappings.items():
        estimates = stats.x_est_all or (stats.x_est,)
        truths = stats.x_true_all or (stats.x_true,)
        for est, true, unit in zip(estimates, truths, UNITS[name], strict=True):
            if est is None or true is None or abs(est - true) > (TOLERANCE_DEG if unit == "deg" else TOLERANCE_MM):
                return False
    return True


def reliable_from(hits: list[bool], window: int = 20, need: int = 19) -> int | None:
    for n in range(window, len(hits) + 1):
        if sum(hits[n - window : n]) >= need:
            return n
    return None


def _reached(hits: list[list[bool]], executions: int) -> str:
    """The median over seeds of the execution at which rolling-20 first reached 95 %."""
    median = statistics.median(reliable_from(h) or executions + 1 for h in hits)
    return f"> {executions}" if median > executions else f"{median:g}"


def row(config: str, reports: list[Report], executions: int) -> str:
    firsts = [[right_first(e) for e in r.executions] for r in reports]
    withins = [[within(e) for e in r.executions] for r in reports]
    motions = [[sum(m.corrections for m in e.mappings.values()) for e in r.executions] for r in reports]
    return (
        f"  {config:<12} {mean_sd([statistics.fmean(h) for h in withins], pct):>14}"
        f" {mean_sd([statistics.fmean(h[-20:]) for h in withins], pct):>14} {_reached(withins, executions):>8}"
        f" {mean_sd([statistics.fmean(h) for h in firsts], pct):>14}"
        f" {mean_sd([statistics.fmean(h[-20:]) for h in firsts], pct):>14} {_reached(firsts, executions):>8}"
        f" {mean_sd([statistics.fmean(m) for m in motions], num):>12}"
        f" {mean_sd([statistics.fmean(m[-20:]) for m in motions], num):>12}"
        f" {sum(r.failures for r in reports):>6}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--executions", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="2 seeds × 30 executions (CI)")
    args = parser.parse_args()
    seeds, executions = (2, 30) if args.quick else (args.seeds, args.executions)
    print(f"The plate on its table (programs/locate_part*.rp): {executions} executions × {seeds} seeds")
    print(f"tolerance of an estimate: {TOLERANCE_MM:g} mm, {TOLERANCE_MM:g} mm, {TOLERANCE_DEG:g} deg\n")
    print(
        f"  {'':<12} {'estimate within tolerance':^39} {'right first time (<= 1 motion)':^39} "
        f"{'corrective motions':^25}"
    )
    print(
        f"  {'configuration':<12} {'hits':>14} {'last 20':>14} {'95% from':>8} {'hits':>14} {'last 20':>14}"
        f" {'95% from':>8} {'per exec':>12} {'last 20':>12} {'failed':>6}"
    )
    for config in PROGRAMS:
        reports = [run(config, seed, executions) for seed in range(1, seeds + 1)]
        print(row(config, reports, executions), flush=True)


if __name__ == "__main__":
    main()
