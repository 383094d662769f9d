"""The engine alone on the shipped task: programs/pickup_rod.rp's calls into its calibrations, recorded and replayed.

A run of the shipped program on the simulator is made once with every call
the run makes into a :class:`~rplang.engine.calibration.Calibration`
recorded (``start_execution``, ``observed``, ``set_reference``, ``locate``,
``update``, ``step``, ``settle``: what ``calibrations.py`` asks of the
engine). The calls are then replayed on fresh calibrations of the same
mappings, with nothing else around them, and each answer is checked equal
to the recorded one (so the figure is of the very decisions the run made).
Printed: CPU time per execution (``time.process_time``: the load of the
shared machine enters it least), the median of ``--rounds`` replays, split
by mapping — each call timed, which adds its own ~13 µs an execution —
and beside it the *untimed* total: the same calls replayed with one clock
read around all of them (the steady figure; the per-mapping split is its
breakdown). ``--estimator NAME`` replaces every mapping's ESTIMATOR row as
``throughput.py`` does (``isotonic``: the language's default engine);
``--profile`` adds a cProfile of one more replay.

Usage: ``python benchmarks/engine_replay.py [-n 3000] [--seed 1] [--rounds 3] [--estimator NAME] [--profile]``.
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.api import Loaded, run  # noqa: E402
from rplang.engine import calibration as calibration_module  # noqa: E402
from rplang.engine.calibration import Calibration  # noqa: E402
from throughput import KEEP, loaded  # noqa: E402 — the program with its ESTIMATOR rows replaced, as there

#: The calls calibrations.py makes into a 1-D calibration during a run.
CALLS = ("start_execution", "observed", "set_reference", "locate", "update", "step", "settle")

Call = tuple[int, str, tuple[Any, ...], Any]  # which calibration, the method, its arguments, its answer


def record(executions: int, program: Loaded) -> tuple[list[Calibration], list[Call]]:
    """The calibrations of a run of ``program`` (the shipped one: ``loaded(estimator, seed)``; or one on a
    recording backend), and every call the run made into them, in order."""
    calls: list[Call] = []
    made: dict[int, int] = {}
    calibrations: list[Calibration] = []
    originals = {name: getattr(Calibration, name) for name in CALLS}
    depth = [0]

    def recording(name: str) -> Callable[..., Any]:
        method = originals[name]

        def wrapper(self: Calibration, *args: Any) -> Any:
            depth[0] += 1
            try:
                answer = method(self, *args)
            finally:
                depth[0] -= 1
            if depth[0] == 0:  # the run's own call, not one a calibration makes of itself
                if id(self) not in made:
                    made[id(self)] = len(calibrations)
                    calibrations.append(self)
                calls.append((made[id(self)], name, args, answer))
            return answer

        return wrapper

    for name in CALLS:
        setattr(Calibration, name, recording(name))
    try:
        run(program, executions, out=lambda _: None, keep=KEEP)
    finally:
        for name, method in originals.items():
            setattr(Calibration, name, method)
    return calibrations, calls


def replay(calibrations: list[Calibration], calls: list[Call]) -> tuple[dict[str, float], list[Calibration]]:
    """CPU seconds per mapping the calls take on fresh calibrations, and in the hybrid's cross-validations
    (key ``choice``); each answer checked against the recorded."""
    fresh = [Calibration(c.spec) for c in calibrations]
    names = [c.spec.name for c in fresh]
    spent = dict.fromkeys([*names, "choice"], 0.0)
    clock = time.process_time
    choose = calibration_module.hybrid_prefers_isotonic

    def timed_choice(*args: Any) -> bool:
        t0 = clock()
        try:
            return choose(*args)
        finally:
            spent["choice"] += clock() - t0

    calibration_module.hybrid_prefers_isotonic = timed_choice  # type: ignore[assignment]
    try:
        for index, name, args, answer in calls:
            method = getattr(fresh[index], name)
            t0 = clock()
            got = method(*args)
            spent[names[index]] += clock() - t0
            if got != answer:
                raise SystemExit(f"the replay answered {got!r} where the run had {answer!r} ({names[index]}.{name})")
    finally:
        calibration_module.hybrid_prefers_isotonic = choose
    return spent, fresh


def replay_untimed(calibrations: list[Calibration], calls: list[Call]) -> float:
    """CPU seconds all the calls take on fresh calibrations, one clock read around them all (answers unchecked:
    :func:`replay` checks the same calls)."""
    fresh = [Calibration(c.spec) for c in calibrations]
    bound = [(getattr(fresh[index], name), args) for index, name, args, _ in calls]
    t0 = time.process_time()
    for method, args in bound:
        method(*args)
    return time.process_time() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=3000, help="executions recorded (default 3000)")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--estimator", help="every mapping's ESTIMATOR row replaced by this (default: as shipped)")
    parser.add_argument("--profile", action="store_true", help="a cProfile of one more replay")
    args = parser.parse_args()
    import scipy.optimize  # noqa: F401 — as in a long run: every isotonic fit runs scipy's kernel

    calibrations, calls = record(args.n, loaded(args.estimator, args.seed))
    rounds, untimed = [], []
    for _ in range(args.rounds):  # alternating, so that a change of the machine's load meets both alike
        spent, fresh = replay(calibrations, calls)
        rounds.append(spent)
        untimed.append(replay_untimed(calibrations, calls))
    estimator = f"ESTIMATOR {args.estimator}" if args.estimator else "as shipped"
    print(f"The engine alone: {args.n:,} executions of pickup_rod.rp ({estimator}, seed {args.seed}), {len(calls):,}")
    print(f"  calls; every answer equal to the run's. CPU µs per execution, median of {args.rounds} replays:")
    per_execution = 1e6 / args.n
    total = statistics.median(sum(v for k, v in s.items() if k != "choice") for s in rounds) * per_execution
    parts = "  ".join(f"{name} {statistics.median(s[name] for s in rounds) * per_execution:,.0f}" for name in rounds[0])
    sizes = ", ".join(str(len(c.data)) for c in fresh)
    print(f"  untimed (one clock read around all the calls): {statistics.median(untimed) * per_execution:,.1f}")
    print(f"  each call timed: all {total:,.0f}   {parts} (of them, in the cross-validations); |S| at the end: {sizes}")
    if args.profile:
        profile = cProfile.Profile()
        profile.enable()
        replay(calibrations, calls)
        profile.disable()
        pstats.Stats(profile).sort_stats("tottime").print_stats(30)


if __name__ == "__main__":
    main()
