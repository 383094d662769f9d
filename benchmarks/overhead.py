"""Interpreter overhead: programs/pickup_rod.rp through the interpreter against the same task in plain Python.

Both run on the same engine binding and simulator, with the same seeds, so
they take the same decisions — checked here: every execution's hits,
corrections and tuples must agree before any time is printed. Printed: the
median CPU time per execution of each, over interleaved rounds (each round
starts with the next of the three, so neither side always follows the other
on a loaded machine, and each is as often first: the first run of a round's
seed fills the process's caches — the rotations of poses, the simulator's
rays — that the others then find filled), and the ratio interpreter / Python
(target ≤ 1.10, issue 20). Then the cost of the statement hook
(rplang.hooks) when a listener is attached: the same runs with coverage
counting every statement, beside the runs with nothing attached (which pay
one ``is not None`` test per statement).

Usage: ``python benchmarks/overhead.py [--quick]``. Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.api import load, run  # noqa: E402
from rplang.backends.base import Backend, BackendError  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.binding import CalibrationUseError  # noqa: E402
from rplang.builtins import BuiltinError  # noqa: E402
from rplang.calibrations import Calibrations  # noqa: E402
from rplang.coverage import Coverage  # noqa: E402
from rplang.geometry import Pose  # noqa: E402
from rplang.hooks import Listener  # noqa: E402
from rplang.interpreter import Interpreter  # noqa: E402
from rplang.values import MappingValue  # noqa: E402

PROGRAM = ROOT / "programs" / "pickup_rod.rp"
FORCE_CONTACT = 5.0  # N, the program's CONST forcecontact
SEARCH_STEP = 20.0  # mm, the program's CONST searchstep


def pickup_rod(engine: Calibrations, backend: Backend, poses: dict[str, Pose], m: dict[str, MappingValue]) -> None:
    """programs/pickup_rod.rp's PROGRAM pickupRod, statement for statement."""
    offsetest = engine.get_correction(m["Distance"])
    backend.move(offsetest, "PTP")
    if backend.read("ForceZ") < FORCE_CONTACT:
        search_rod(backend, poses["p_pickup"])
    engine.update(m["Distance"], backend.pose())
    grasp_rod(backend)
    backend.move(backend.pose() + Pose(z=20.0), "LIN")
    backend.move(poses["pref"], "PTP")
    while True:
        rotationest = engine.get_correction(m["Rotation"])
        backend.move(rotationest, "PTP")
        if engine.at_reference(m["Rotation"]):
            break
    backend.move(poses["pdropoff"], "PTP")
    backend.act("vacuumOff", [])


def grasp_rod(backend: Backend) -> None:
    """PROCEDURE graspRod's TRY: a failed grasp backs off, comes down again and is tried once more."""
    at = backend.pose()
    for retries in range(2):
        try:
            backend.act("vacuumOn", [])
            return
        except BackendError:
            if retries == 1:
                raise
            backend.move(at + Pose(z=20.0), "LIN")
            backend.move(at, "LIN")


def search_rod(backend: Backend, p_pickup: Pose) -> None:
    start = backend.pose()
    k = 1
    while True:
        dx = ((k + 1) // 2) * SEARCH_STEP
        if (k // 2) * 2 == k:
            dx = -dx
        probe = start + Pose(x=dx)
        if p_pickup.x - 240 <= probe.x <= p_pickup.x + 240:
            backend.move(probe + Pose(z=30.0), "LIN")
            backend.move(probe, "LIN")
        k += 1
        if not (backend.read("ForceZ") < FORCE_CONTACT and k <= 48):
            break


def by_hand(seed: int, executions: int) -> list[tuple[object, ...]]:
    """The task in Python on the same binding; returns each execution's decisions."""
    loaded = load(PROGRAM, backend=SimBackend(seed=seed))
    backend = loaded.backend
    engine = Calibrations(backend)
    helper = Interpreter(loaded.program, backend, loaded.builtins, calibrations=engine)
    helper.start()  # the POSE values and mappings, as the interpreter computes them; s_ref measured
    poses = {name: value for name, value in helper.globals.items() if isinstance(value, Pose)}
    mappings = {name: value for name, value in helper.globals.items() if isinstance(value, MappingValue)}
    decisions = []
    for number in range(1, executions + 1):
        backend.reset(number)
        engine.start_execution(number)
        try:
            pickup_rod(engine, backend, poses, mappings)
        except (BuiltinError, CalibrationUseError, BackendError):  # the session records the failure and goes on
            backend.stop()
        decisions.append(tuple((c.stats.hit, c.stats.corrections, c.stats.tuples_added)
                               for c in engine.calibrations.values()))  # fmt: skip
    return decisions


def interpreted(seed: int, executions: int, listeners: Sequence[Listener] = ()) -> list[tuple[object, ...]]:
    loaded = load(PROGRAM, backend=SimBackend(seed=seed))
    report = run(loaded, executions, out=lambda _: None, listeners=listeners)
    return [tuple((m.hit, m.corrections, m.tuples_added) for m in e.mappings.values()) for e in report.executions]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer executions (CI)")
    args = parser.parse_args()
    n, rounds = (300, 3) if args.quick else (2000, 5)
    same = interpreted(1, n) == by_hand(1, n)
    print(f"Interpreter overhead: programs/pickup_rod.rp, {n:,} executions per round, {rounds} interleaved rounds")
    print(f"  same decisions in every execution: {'yes' if same else 'NO — the comparison is void'}")
    times: dict[str, list[float]] = {"interpreter": [], "python": [], "+ coverage": []}  # CPU s per execution
    tasks: tuple[tuple[str, Callable[[int, int], object]], ...] = (
        ("interpreter", interpreted), ("python", by_hand),
        ("+ coverage", lambda seed, count: interpreted(seed, count, [Coverage()])),
    )  # fmt: skip
    for r in range(rounds):
        for name, task in tasks[r % 3 :] + tasks[: r % 3]:
            t0 = time.process_time()
            task(r + 2, n)
            times[name].append((time.process_time() - t0) / n)
    med = {k: statistics.median(v) for k, v in times.items()}
    for name, value in med.items():
        print(f"  {name:<12} {value * 1e6:8.0f} µs CPU per execution")
    print(f"  ratio interpreter / python: {med['interpreter'] / med['python']:.2f}   (target <= 1.10)")
    print(
        f"  ratio with a listener attached (coverage) / nothing attached: {med['+ coverage'] / med['interpreter']:.2f}"
    )


if __name__ == "__main__":
    main()
