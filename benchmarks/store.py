"""The calibration store at scale: bytes per tuple on disk, and the time to open a big store.

Builds stores as many executions would (one mapping; per execution one tuple,
one hit and one execution row, written in large transactions to save time;
closed as a run closes it), then prints for each size, measured side by side in
one run (medians of 3, wall and CPU seconds):

* the store's size per tuple on disk (WAL checkpointed);
* the time to open it for writing (``Store(path)``: the lock and every check of
  :func:`rplang.store_schema.validate`) and to load its active mappings
  (``Store.active()``: S from its packed snapshot, the rows after it as
  :class:`DataTuple` records), against the goal of 0.2 s for 10^6 tuples and
  for every smaller store; beside it what a run asks next (``last_execution``,
  ``last_clock``);
* the cost of committing an execution (``Store.commit_execution`` as a run
  calls it: two mappings, a tuple as a span of S, two hits, two residuals), wall and CPU
  microseconds, with one transaction per execution (``GROUP_COMMIT_S`` 0) and
  with the group commit, against the goal of about 80 us.

Usage: ``python benchmarks/store.py [--quick]`` (10^4, 10^5 and 10^6 tuples; --quick: 10^4 and 10^5).
Nothing is asserted.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang import store as store_module  # noqa: E402
from rplang.engine.dataset import DataSet  # noqa: E402
from rplang.engine.record import DataTuple  # noqa: E402
from rplang.engine.spec import LinearCombination, MappingSpec  # noqa: E402
from rplang.geometry import Pose  # noqa: E402
from rplang.store import GROUP_COMMIT_S, Store  # noqa: E402
from rplang.store_schema import open_read_only, validate  # noqa: E402

GOAL_S = 0.2
COMMIT_GOAL_US = 80
BATCH = 10_000


def _spec(name: str, sensor: str) -> MappingSpec:
    return MappingSpec(
        name=name, position="p_ref", kind="TRANSLATION", axis="X", sensors=LinearCombination(((sensor, 1.0),)),
        snr=5.0, modifies=False, range=(-240.0, 240.0),
    )  # fmt: skip


def build(path: Path, tuples: int) -> None:
    """A store of ``tuples`` tuples, one per execution, as a long run leaves it."""
    spec = _spec("Belt", "Sensor1")
    frame = Pose(600, 0, 150, 0, 180, 0)
    with Store(path) as store:
        run = store.begin_run("bench.rp", None, 1, "sim")
        mapping, _ = store.open_mapping(spec, frame)
        for start in range(1, tuples + 1, BATCH):
            numbers = range(start, min(start + BATCH, tuples + 1))
            store._db.execute("BEGIN")  # a benchmark's shortcut: one transaction per batch, not per execution
            store._db.executemany(
                "INSERT INTO tuples (mapping, x, s, time, source, execution) VALUES (?, ?, ?, ?, ?, ?)",
                ((mapping.id, *DataTuple((n % 480) - 240.0, 0.27 * (n % 480), n * 2.5, "update", n)) for n in numbers),
            )
            store._db.executemany(
                "INSERT INTO executions (run, number, clock, error) VALUES (?, ?, ?, NULL)",
                ((run, n, n * 2.5) for n in numbers),
            )
            store._db.executemany(
                "INSERT INTO hits (mapping, execution, hit) VALUES (?, ?, ?)", ((mapping.id, n, n % 2) for n in numbers)
            )
            store._db.execute("COMMIT")
    with Store(path) as store:  # closed after the run: the snapshot of S is cut
        store._db.execute("PRAGMA wal_checkpoint(TRUNCATE)")


Clock = tuple[float, float]  # (wall, CPU) seconds


def _now() -> Clock:
    return time.perf_counter(), time.process_time()


def _since(start: Clock) -> Clock:
    wall, cpu = _now()
    return wall - start[0], cpu - start[1]


def time_open(path: Path) -> dict[str, Clock]:
    """(wall, CPU) seconds of each phase of opening the store for writing and loading S."""
    times = {}
    start = _now()
    db = open_read_only(path)
    validate(db, path)
    db.close()
    times["validate"] = _since(start)
    start = _now()
    store = Store(path)
    times["Store(path)"] = _since(start)
    start = _now()
    store.active()
    times["active()"] = _since(start)
    start = _now()
    store.last_execution()
    store.last_clock()
    times["last_*()"] = _since(start)  # what a run asks next: where numbering and the clock go on
    store.close()
    times["open + load"] = (
        times["Store(path)"][0] + times["active()"][0],
        times["Store(path)"][1] + times["active()"][1],
    )
    return times


def commit_cost(executions: int, window: float) -> Clock:
    """(wall, CPU) microseconds a run's commit of one execution takes, with group commit window ``window`` s."""
    specs = [_spec("Distance", "Sensor1"), _spec("Rotation", "Sensor2")]
    saved = store_module.GROUP_COMMIT_S
    store_module.GROUP_COMMIT_S = window
    try:
        with tempfile.TemporaryDirectory() as folder, Store(Path(folder) / "c.calib.sqlite") as store:
            run = store.begin_run("bench.rp", None, 1, "sim")
            ids = [store.open_mapping(spec, Pose(600, 0, 150, 0, 180, 0))[0].id for spec in specs]
            # The mapping's S, grown as a run grows it (the append, ~1 us, is timed with the commit): an
            # execution's new tuples are a span of it, read at the group's flush from S as it is then
            data = DataSet()
            start = _now()
            for n in range(1, executions + 1):
                data.append((n % 480) - 240.0, 0.27 * n, n * 2.5, "update", n)
                store.commit_execution(
                    run, n, n * 2.5, (), None, [(i, 0.0) for i in ids], [(i, n % 3 > 0) for i in ids],
                    spans=[(ids[0], data, n - 1, n)],
                )  # fmt: skip
            store.flush()
            wall, cpu = _since(start)
    finally:
        store_module.GROUP_COMMIT_S = saved
    return wall / executions * 1e6, cpu / executions * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="10^4 and 10^5 tuples, not 10^6 (CI)")
    args = parser.parse_args()
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    print(f"Opening a store for a run, median of 3 (goal: open + load <= {GOAL_S} s at every size up to 10^6 tuples)")
    print(f"  {'tuples':>10} {'MB':>6} {'B/tuple':>8} {'phase':<12} {'wall s':>7} {'CPU s':>7}")
    for tuples in sizes:
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "big.calib.sqlite"
            build(path, tuples)
            size = path.stat().st_size
            rounds = [time_open(path) for _ in range(3)]
        for i, phase in enumerate(rounds[0]):
            wall, cpu = (statistics.median(r[phase][k] for r in rounds) for k in (0, 1))
            head = f"{tuples:>10,} {size / 1e6:>6.1f} {size / tuples:>8.0f}" if i == 0 else " " * 26
            goal = f"   (goal <= {GOAL_S})" if phase == "open + load" else ""
            print(f"  {head} {phase:<12} {wall:>7.3f} {cpu:>7.3f}{goal}")
    executions = 500 if args.quick else 5_000
    print(f"Committing an execution, {executions:,} of them, median of 3 (goal: about {COMMIT_GOAL_US} us)")
    for label, window in (("one transaction each", 0.0), (f"group commit ({GROUP_COMMIT_S * 1e3:g} ms)", None)):
        rounds = [commit_cost(executions, GROUP_COMMIT_S if window is None else window) for _ in range(3)]
        wall, cpu = (statistics.median(r[k] for r in rounds) for k in (0, 1))
        print(f"  {label:<26} {wall:7.0f} us wall {cpu:7.0f} us CPU")


if __name__ == "__main__":
    main()
