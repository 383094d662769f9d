"""The shipped tasks of issue 11 on the simulator: how each learns, beside an oracle.

Runs each task of ``programs/`` (its program on its own cell) for N seeds × M executions, twice:

* ``learnt`` — the program as shipped: the change function learnt while the task runs;
* ``oracle`` — f_est is the true change function of this seed's sensors (sampled noise-free from the
  simulator) and never changes: the floor that noise and the task's own tolerances leave.

Every seed has its own sensor units (gain and offset) and its own parts; both configurations meet the
same ones. Printed per mapping (rates as defined in docs/report.md), mean ± standard deviation over
seeds: hits overall and in the last 20 (Case 1: an update at the estimate's pose; Case 2: a correction done
in one motion) and the worst seed's last 20, the robot's
motions per execution (every MOVE, search steps and guarded descents included), corrective motions per
execution (Case 2) or searches per execution (Case 1), and failed executions.

Usage: ``python benchmarks/tasks.py [--seeds N] [--executions N] [--quick] [--task NAME]``.
Nothing is asserted; the figures go into docs/tasks.md.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from learning import mean_sd, num, pct  # noqa: E402
from rplang.api import load  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.backends.sim.cell import load_cell  # noqa: E402
from rplang.report import Report  # noqa: E402
from rplang.session import Session  # noqa: E402
from rplang.sweep.oracle import oracle  # noqa: E402

#: The tasks: name -> program (its cell lies beside it).
TASKS = {
    "box_height": ROOT / "programs" / "box_height.rp",
    "pocket_centre": ROOT / "programs" / "pocket_centre.rp",
    "peg_in_hole": ROOT / "programs" / "peg_in_hole.rp",
}


def run_task(program: Path, config: str, seed: int, executions: int) -> Report:
    """One run of a task: ``config`` "learnt" or "oracle", the seed's own sensor units."""
    cell = load_cell(program.with_suffix(".cell.toml"))
    loaded = load(program, backend=SimBackend(cell))
    backend = SimBackend(cell, seed=seed, units=seed)
    # the oracle: each mapping frozen on the true curve of this seed's sensors, sampled noise-free
    calibration = oracle(SimBackend(cell, seed=seed, units=seed)) if config == "oracle" else None
    session = Session(loaded.program, backend, loaded.builtins, out=lambda _: None, calibration=calibration)
    return session.run(executions)


def table(task: str, results: dict[str, list[Report]]) -> list[str]:
    lines = []
    first = next(iter(results.values()))[0]
    for mapping in first.tuples:
        case = first.summary(mapping).case
        extra = "corrections/exec" if case == 2 else "searches/exec"
        lines.append(f"{task}: {mapping} (Case {case})")
        lines.append(
            f"  {'configuration':<13} {'hits':>15} {'last 20':>15} {'worst seed':>10} {'motions/exec':>15} {extra:>17}"
            f" {'failed':>7} {'within TOLERANCE':>17}"
        )
        for config, reports in results.items():
            s = [r.summary(mapping) for r in reports]
            moves = [statistics.fmean(e.moves for e in r.executions) for r in reports]
            per = [
                (x.corrections or 0) if case == 2 else x.searches / max(1, r.count)
                for x, r in zip(s, reports, strict=True)
            ]
            failed = sum(r.failures for r in reports)
            lines.append(
                f"  {config:<13} {mean_sd([x.hit_rate or 0 for x in s], pct):>15}"
                f" {mean_sd([x.last or 0 for x in s], pct):>15} {pct(min(x.last or 0 for x in s)):>10}"
                f" {mean_sd(moves, num):>15}"
                f" {mean_sd(per, num):>17} {failed:>7}"
                f" {mean_sd([x.within_tolerance_rate or 0 for x in s], pct) if case == 1 else '-':>17}"
            )
        lines.append("")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--executions", type=int, default=100)
    parser.add_argument("--quick", action="store_true", help="3 seeds (CI)")
    parser.add_argument("--task", choices=list(TASKS), action="append", help="only these tasks (default: all)")
    args = parser.parse_args()
    seeds = 3 if args.quick else args.seeds
    print(f"The shipped tasks on the simulator: {args.executions} executions × {seeds} seeds\n")
    for task in args.task or list(TASKS):
        program = TASKS[task]
        results = {
            config: [run_task(program, config, seed, args.executions) for seed in range(1, seeds + 1)]
            for config in ("learnt", "oracle")
        }
        for line in table(task, results):
            print(line)


if __name__ == "__main__":
    main()
