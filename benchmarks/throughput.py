"""Throughput and memory: simulated executions of programs/pickup_rod.rp per second, and memory over a long run.

Prints, measured in one run:

* executions per second, single process, calibration store off (target
  ≥ 4,000 on the reference machine) and on (≥ 3,000; one transaction per
  execution), the median of three rounds after a warm-up, for the program as
  shipped (``ESTIMATOR hybrid``), the project's default engine (its ESTIMATOR
  rows replaced by ``isotonic``) and the paper's ``ESTIMATOR linear``, beside
  the *floor*: the same rounds' backend calls, recorded, replayed on a fresh
  simulator with no interpreter and no engine — what the simulator alone
  costs — and the ratio of the two;
* peak traced memory (``tracemalloc``) of runs of increasing length with the
  store off and on, beside the bytes S itself holds: memory must not grow
  with executions beyond S (the report keeps only its newest records, as the
  CLI does without --report/--plot/--json).

Usage: ``python benchmarks/throughput.py [--quick] [--floor]``; ``--floor`` prints the floor alone (the
shipped program's recorded calls, three seeds, replayed three times each: the median, and the fastest, which
is what a loaded machine distorts least). Nothing is asserted.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import statistics
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.api import Loaded, load, run  # noqa: E402
from rplang.backends.base import Backend, DelegatingBackend, sensor_reader  # noqa: E402
from rplang.backends.sim import SimBackend  # noqa: E402
from rplang.report import Report  # noqa: E402
from rplang.store import Store  # noqa: E402

PROGRAM = ROOT / "programs" / "pickup_rod.rp"
KEEP = 100  # records a long run keeps


def loaded(estimator: str | None = None, seed: int = 1) -> Loaded:
    result = load(PROGRAM, backend=SimBackend(seed=seed))
    if estimator is not None:
        program = result.program
        mappings = {k: dataclasses.replace(v, estimator=estimator) for k, v in program.mappings.items()}
        result = dataclasses.replace(result, program=dataclasses.replace(program, mappings=mappings))
    return result


#: The backend calls a run makes (the Backend protocol's, and the ground truth its report asks for).
RECORDED = ("reset", "pose", "move", "read", "measure_reference", "act", "wait", "time", "stop", "truth")


class Recorder(DelegatingBackend):
    """Forwards every call to the simulator and keeps it (name, arguments), to be replayed for the floor."""

    def __init__(self, inner: Backend) -> None:
        super().__init__(inner)
        self.calls: list[tuple[str, tuple[object, ...]]] = []


def _recording(name: str) -> object:
    forward = getattr(DelegatingBackend, name)

    def method(self: Recorder, *args: object) -> object:
        self.calls.append((name, args))
        return forward(self, *args)

    return method


for _name in RECORDED:
    setattr(Recorder, _name, _recording(_name))


Calls = list[tuple[str, tuple[object, ...]]]


def replay(calls: Calls, seed: int, clock: Callable[[], float] = time.perf_counter) -> float:
    """Seconds (of ``clock``) a fresh simulator takes to answer ``calls`` in order, with nothing around it.

    A reading is replayed through the sensor's reader, as a mapping's readings are in the run (``sensor_reader``:
    the recorder, a wrapper, hands out none, so it saw every reading as a ``read``; a built-in's, a ``read``
    in the run, is replayed so too: one call less an execution)."""
    backend = SimBackend(seed=seed)
    bound = {name: getattr(backend, name) for name in RECORDED}
    readers = {name: sensor_reader(backend, name) for name in backend.cell.sensors}
    steps = [(readers[args[0]], ()) if name == "read" else (bound[name], args) for name, args in calls]  # type: ignore[index]
    t0 = clock()
    for call, args in steps:
        call(*args)
    return clock() - t0


def recorded(executions: int, seed: int, estimator: str | None = None) -> Calls:
    """The backend calls of a run of ``executions`` (the interpreter and engine on the simulator)."""
    recorder = Recorder(SimBackend(seed=seed))
    run(dataclasses.replace(loaded(estimator, seed), backend=recorder), executions, out=lambda _: None, keep=KEEP)
    return recorder.calls


def floor_only(executions: int) -> None:
    """The floor of the shipped program, by itself: what the simulator alone costs an execution."""
    run(loaded(), 50, out=lambda _: None, keep=KEEP)  # warm-up: imports, caches
    print(f"Floor: programs/pickup_rod.rp's backend calls replayed on a fresh simulator, 3 seeds x 3 of {executions:,}")
    calls = {seed: recorded(executions, seed) for seed in (1, 2, 3)}
    for label, clock in (("wall", time.perf_counter), ("CPU", time.process_time)):
        rounds = [executions / replay(c, seed, clock) for seed, c in calls.items() for _ in range(3)]
        median, best = statistics.median(rounds), max(rounds)
        print(f"  {label:<4} median {median:>6,.0f}/s ({1e6 / median:>4.0f} us an execution), best {best:>6,.0f}/s")


def rate(executions: int, estimator: str | None) -> tuple[float, float, float]:
    """Median executions/s of three rounds, store off and on, and the floor's (the rounds' backend calls replayed)."""
    run(loaded(estimator), 50, out=lambda _: None, keep=KEEP)  # warm-up: imports, caches
    rounds, stored, floors = [], [], []
    for seed in (1, 2, 3):
        program = loaded(estimator, seed)
        t0 = time.perf_counter()
        run(program, executions, out=lambda _: None, keep=KEEP)
        rounds.append(executions / (time.perf_counter() - t0))
        with tempfile.TemporaryDirectory() as folder, Store(Path(folder) / "s.sqlite") as store:
            program = loaded(estimator, seed)
            t0 = time.perf_counter()
            run(program, executions, out=lambda _: None, keep=KEEP, store=store)
            stored.append(executions / (time.perf_counter() - t0))
        floors.append(executions / replay(recorded(executions, seed, estimator), seed))
    return statistics.median(rounds), statistics.median(stored), statistics.median(floors)


def memory(executions: int, store: bool) -> tuple[float, int]:
    """Peak traced MiB of a run of ``executions``, and the bytes its S holds."""
    gc.collect()
    with tempfile.TemporaryDirectory() as folder:
        program = loaded()
        opened = Store(Path(folder) / "s.sqlite") if store else None
        tracemalloc.start()
        try:
            report: Report = run(program, executions, out=lambda _: None, store=opened, keep=KEEP)
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
            if opened is not None:
                opened.close()
    s_bytes = sum(29 * _capacity(n) for n in report.tuples.values())  # S's columns as allocated (they double)
    return peak / 2**20, s_bytes


def _capacity(n: int, start: int = 16) -> int:
    capacity = start
    while capacity < n:
        capacity *= 2
    return capacity


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer and shorter runs (CI)")
    parser.add_argument("--floor", action="store_true", help="the floor alone (the simulator's cost)")
    args = parser.parse_args()
    n = 500 if args.quick else 3000
    if args.floor:
        floor_only(n)
        return
    print(f"Throughput: programs/pickup_rod.rp on the simulator, median of 3 rounds of {n:,}")
    configurations = (
        ("as shipped (hybrid; Distance SAMPLES 8)", None),
        ("default engine (isotonic, FORGET 0.97)", "isotonic"),
        ("paper (ESTIMATOR linear)", "linear"),
    )
    for label, estimator in configurations:
        executions, stored, floor = rate(n, estimator)
        print(
            f"  {label:<40} {executions:>8,.0f} executions/s   (target >= 4,000); "
            f"floor {floor:,.0f}/s, {executions / floor:.0%} of it (target >= 60 %); "
            f"store on {stored:,.0f}/s (target >= 3,000)"
        )
    # quick: two lengths past the report's KEEP records, enough to see memory flat beyond S; tracemalloc makes
    # them 3/4 of the quick run's CPU time at 1,000 and 3,000 (31 of 41 s)
    lengths = [300, 1_000] if args.quick else [1_000, 10_000, 100_000]
    print("\nPeak traced memory (tracemalloc; it slows the run) against S as allocated (29 B a tuple, doubling)")
    print(f"  {'executions':>10} {'store':>6} {'peak MiB':>9} {'S MiB':>7} {'peak - S':>9}")
    for store in (False, True):
        for length in lengths:
            peak, s_bytes = memory(length, store)
            s_mib = s_bytes / 2**20
            print(f"  {length:>10,} {'on' if store else 'off':>6} {peak:>9.1f} {s_mib:>7.2f} {peak - s_mib:>9.1f}")


if __name__ == "__main__":
    main()
