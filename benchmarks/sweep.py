"""rp sweep's engines side by side: one worker, all local cores, and a Dask LocalCluster on loopback.

The issue's sweep — ``programs/pickup_rod.rp`` over 20 seeds × 2 noise
levels × 2 estimators, 100 executions per run — timed on one worker (this
process), on a local process pool over every core (started anew, as by each
``rp sweep``), and on a ``dask.distributed.LocalCluster`` of as many
single-threaded worker processes on 127.0.0.1 (warmed by a small sweep
first, as a long-lived cluster is). Printed: wall time, runs per second, the speed-up
over one worker, and the Dask path's overhead per run against the pool
(same workers, same batches). A second, tiny sweep (1 execution per run)
shows each engine's cost per run when a run itself costs next to nothing.
Every engine's results are checked identical to one worker's.

Usage: ``python benchmarks/sweep.py [--seeds N] [--executions N] [--quick]``.
Each engine's wall time is the median of ``--repeat`` turns (and the best
beside it). Nothing is asserted on time; figures go into benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from rplang.sweep import Axis, Sweep, SweepResult, run_sweep  # noqa: E402
from rplang.sweep.engines import local_workers  # noqa: E402

PROGRAM = str(ROOT / "programs" / "pickup_rod.rp")
GRID = (Axis("sensors.{Sensor1,Sensor2}.noise", (0.01, 0.02)), Axis("mapping.*.ESTIMATOR", ("linear", "isotonic")))


def cpu_time(sweep: Sweep, workers: int) -> tuple[float, float]:
    """Wall and CPU seconds of a sweep, this process and its workers together (they are its children: forked)."""
    import multiprocessing

    before, start = os.times(), time.perf_counter()
    run_sweep(sweep, workers=workers)
    wall = time.perf_counter() - start
    while multiprocessing.active_children():  # the workers end after the pool's shutdown: wait, so they count
        time.sleep(0.01)
    after = os.times()
    return wall, sum(after[i] - before[i] for i in range(4))  # user, system, children's user, children's system


def estimate(sweep: Sweep, workers: int) -> None:
    """What the load of a shared machine does not change: the CPU time each engine spends on the same runs."""
    run_sweep(Sweep(PROGRAM, executions=1, seeds=1), workers=1)  # the first fit's imports: not the first engine's
    one_wall, one_cpu = cpu_time(sweep, 1)
    pool_wall, pool_cpu = cpu_time(sweep, workers)
    print(f"CPU time (load-independent), {sweep.executions} executions per run:")
    print(f"  1 worker: {one_cpu:.2f} CPU s ({one_wall:.2f} s wall); local pool: {pool_cpu:.2f} CPU s over {workers}"
          f" processes ({pool_wall:.2f} s wall)")  # fmt: skip
    print(f"  speed-up on {workers} idle cores, at most: {workers * one_cpu / pool_cpu:.2f}x"
          f" (the pool's overhead: {pool_cpu - one_cpu:+.2f} CPU s)\n")  # fmt: skip


def compare(sweep: Sweep, workers: int, title: str, repeat: int) -> None:
    """Each engine ``repeat`` times, taking turns (a burst of load then hits all three alike): median and best."""
    from distributed import LocalCluster

    runs = len(sweep.points()) * (sweep.seeds if isinstance(sweep.seeds, int) else len(sweep.seeds))
    print(f"{title}: {runs} runs of {sweep.executions} executions, {repeat} times, the engines taking turns")
    times: dict[str, list[float]] = {}
    results: dict[str, SweepResult] = {}
    with LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        # A cluster lives longer than one sweep: its workers have imported rplang and checked the program before.
        run_sweep(Sweep(PROGRAM, executions=1, seeds=2 * workers), dask=cluster.scheduler_address)
        engines: dict[str, Callable[[], SweepResult]] = {
            "1 worker (this process)": lambda: run_sweep(sweep, workers=1),
            f"local pool, {workers} processes": lambda: run_sweep(sweep, workers=workers),
            f"Dask LocalCluster, {workers} processes": lambda: run_sweep(sweep, dask=cluster.scheduler_address),
        }
        for _ in range(repeat):
            for name, engine in engines.items():
                start = time.perf_counter()
                results[name] = engine()
                times.setdefault(name, []).append(time.perf_counter() - start)
    median = {name: statistics.median(t) for name, t in times.items()}
    one_time, pool_time, dask_time = median.values()
    same = len({json.dumps(r.rows) for r in results.values()}) == 1
    heads = f"{'wall s':>8} {'best s':>8} {'runs/s':>8} {'speed-up':>9} {'ms per run':>11}"
    print(f"  {'engine (median wall time)':<34} {heads}")
    for name, wall in median.items():
        print(f"  {name:<34} {wall:>8.2f} {min(times[name]):>8.2f} {runs / wall:>8.1f} {one_time / wall:>8.2f}x"
              f" {1000 * wall / runs:>11.1f}")  # fmt: skip
    overhead = 1000 * (dask_time - pool_time) * workers / runs
    print(f"  Dask's overhead over the pool: {overhead:+.1f} ms of worker time per run; results identical: {same}\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--executions", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=3, help="time each engine this many times (median, best)")
    parser.add_argument("--quick", action="store_true", help="4 seeds of 20 executions, timed once (CI)")
    args = parser.parse_args()
    seeds, executions = (4, 20) if args.quick else (args.seeds, args.executions)
    repeat = 1 if args.quick else args.repeat
    workers = local_workers()
    load = os.getloadavg()[0]  # a shared machine: a load above the cores leaves the pool less than a core each
    print(f"rp sweep engines on {workers} cores (load average {load:.1f}): programs/pickup_rod.rp, 2 noise levels"
          " x 2 estimators\n")  # fmt: skip
    issue = Sweep(PROGRAM, executions=executions, seeds=seeds, grid=GRID)
    estimate(issue, workers)  # first, while this process has one thread: the pool's workers are its children
    compare(issue, workers, "the issue's sweep", repeat)
    tiny = Sweep(PROGRAM, executions=1, seeds=5 * seeds, grid=GRID)
    compare(tiny, workers, "cost per run (1 execution each)", repeat)
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":  # a process pool re-imports this file in its workers
    main()
