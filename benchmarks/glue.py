"""The glue: what an execution of programs/pickup_rod.rp costs beyond the simulator and the engine.

The glue is everything between the two: the interpreter, the binding (calibrations.py, binding.py), the
session's loop and the report. It is measured directly, not as a remainder: a run of the program is made
once with every backend call answered from a recording of that run (the *canned* run: the interpreter,
binding, session, report and engine, but no simulator), and the engine's calls of the same run are replayed
alone (:mod:`engine_replay`). Printed, CPU µs an execution (``time.process_time``: the load of the shared
machine enters it least), the median over three seeds, each timed once after one recording run:

* full — the run as it is;
* canned — the run on the recorded answers (its report — every execution's tallies and S — checked
  equal to the full run's);
* engine — the engine's calls replayed alone, one clock read around them all (each answer checked equal
  to the run's in a replay of its own);
* answers — the recorded answers read back alone through the canned backend's methods and readers (what
  canned pays for them);
* floor — the simulator's calls replayed alone (``throughput.replay``);
* glue = canned − engine − answers, and what the three cost together beyond their parts:
  full − floor − engine − glue (the processor's caches and branch predictors, shared by three working sets
  where each replay has one; in instructions — callgrind — the remainder is negative instead: each replay pays
  for its own loop).

Usage: ``python benchmarks/glue.py [--quick] [--estimator NAME|shipped]`` (default ``isotonic``, the project's
default engine: the program's ESTIMATOR rows replaced). Nothing is asserted about time.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import engine_replay  # noqa: E402
import throughput  # noqa: E402
from rplang.api import Loaded, run  # noqa: E402
from rplang.backends.base import DelegatingBackend, sensor_reader  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.report import Report  # noqa: E402

#: A backend call as recorded: its name, its arguments, its answer.
Answered = tuple[str, tuple[Any, ...], Any]


class _Recording(DelegatingBackend):
    """Forwards every call to the simulator and keeps it with its answer; hands out readers that keep theirs."""

    def __init__(self, inner: SimBackend) -> None:
        super().__init__(inner)
        self.calls: list[Answered] = []

    def reader(self, sensor: str) -> Callable[[], float]:
        read, calls = sensor_reader(self.inner, sensor), self.calls

        def reading() -> float:
            value = read()
            calls.append(("read", (sensor,), value))
            return value

        return reading


class _Canned(DelegatingBackend):
    """Answers every call with the next recorded answer (the run asks in the recorded order: same decisions)."""

    def __init__(self, inner: SimBackend, answers: Iterator[Any]) -> None:
        super().__init__(inner)  # the cell's sensors, actions and poses, for binding the program
        self.answers = answers

    def reader(self, sensor: str) -> Callable[[], float]:
        answers = self.answers
        return lambda: next(answers)


def _recording(name: str) -> Callable[..., Any]:
    forward = getattr(DelegatingBackend, name)

    def method(self: _Recording, *args: Any) -> Any:
        answer = forward(self, *args)
        self.calls.append((name, args, answer))
        return answer

    return method


def _canned(name: str) -> Callable[..., Any]:
    def method(self: _Canned, *args: Any) -> Any:
        return next(self.answers)

    return method


for _name in throughput.RECORDED:  # (no guarded motion: its readings would go unasked, as throughput's replay)
    setattr(_Recording, _name, _recording(_name))
    setattr(_Canned, _name, _canned(_name))


def _cpu_us(action: Callable[[], object], executions: int) -> float:
    t0 = time.process_time()
    action()
    return (time.process_time() - t0) / executions * 1e6


def measure(executions: int, seed: int, estimator: str | None) -> dict[str, float]:
    """One seed's figures (CPU µs an execution), from one recording run."""

    def program(backend: Any) -> Loaded:
        return dataclasses.replace(throughput.loaded(estimator, seed), backend=backend)

    recording = _Recording(SimBackend(seed=seed))
    calibrations, engine_calls = engine_replay.record(executions, program(recording))
    calls = recording.calls
    figures: dict[str, float] = {}
    full: list[Report] = []
    full_program = program(SimBackend(seed=seed))  # (loaded before the clock starts, as the canned one)
    figures["full"] = _cpu_us(lambda: full.append(run(full_program, executions, **_QUIET)), executions)
    canned_program = program(_Canned(SimBackend(seed=seed), iter([answer for _, _, answer in calls])))
    canned: list[Report] = []
    figures["canned"] = _cpu_us(lambda: canned.append(run(canned_program, executions, **_QUIET)), executions)
    if canned[0].to_json() != full[0].to_json():
        raise SystemExit(f"seed {seed}: the canned run decided otherwise than the run it was recorded from")
    engine_replay.replay(calibrations, engine_calls)  # each answer checked equal to the run's
    figures["engine"] = engine_replay.replay_untimed(calibrations, engine_calls) / executions * 1e6
    answering = _Canned(SimBackend(seed=seed), iter([answer for _, _, answer in calls]))
    readers = {args[0]: answering.reader(args[0]) for name, args, _ in calls if name == "read"}
    steps = [  # each answer through the canned backend's method or reader, as the canned run reads it
        (readers[args[0]], ()) if name == "read" else (getattr(answering, name), args) for name, args, _ in calls
    ]
    figures["answers"] = _cpu_us(lambda: [step(*args) for step, args in steps], executions)
    floor = [(name, args) for name, args, _ in calls]
    figures["floor"] = throughput.replay(floor, seed, time.process_time) / executions * 1e6
    figures["glue"] = figures["canned"] - figures["engine"] - figures["answers"]
    figures["together"] = figures["full"] - figures["floor"] - figures["engine"] - figures["glue"]
    figures["calls"] = len(calls) / executions
    return figures


_QUIET: dict[str, Any] = {"out": lambda _: None, "keep": throughput.KEEP}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer executions (CI)")
    parser.add_argument("--estimator", default="isotonic", help="isotonic (default), linear, … or shipped")
    args = parser.parse_args()
    estimator = None if args.estimator == "shipped" else args.estimator
    executions = 300 if args.quick else 3000
    import scipy.optimize  # noqa: F401 — as in a long run: the isotonic fit's kernel

    run(throughput.loaded(estimator), 50, **_QUIET)  # warm-up: imports, caches
    rounds = [measure(executions, seed, estimator) for seed in (1, 2, 3)]
    median = {key: statistics.median(r[key] for r in rounds) for key in rounds[0]}
    print(f"The glue of programs/pickup_rod.rp ({args.estimator}), {executions:,} executions x 3 seeds,")
    print(f"CPU us an execution, medians ({median['calls']:.1f} backend calls an execution):")
    for key, what in (
        ("full", "the run"),
        ("floor", "the simulator alone (its calls replayed)"),
        ("engine", "the engine alone (its calls replayed)"),
        ("canned", "the run on recorded answers: engine + glue"),
        ("answers", "  of it, reading the answers back"),
        ("glue", "the glue: canned - engine - answers"),
        ("together", "full - floor - engine - glue: the three together beyond their parts"),
    ):
        each = ", ".join(f"{r[key]:.0f}" for r in rounds)
        print(f"  {key:<9} {median[key]:>6.1f}   {what}  ({each})")


if __name__ == "__main__":
    main()
