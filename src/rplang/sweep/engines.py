"""Where a sweep's runs execute: this process, a local process pool, or a Dask cluster.

No scheduler of our own: the pool (:class:`concurrent.futures.ProcessPoolExecutor`)
and Dask (``dask.distributed``, the optional extra ``sweep``) do the
distributing. Runs go in batches, so a worker pays numpy's and scipy's
import and the program's check once, not per run; each engine yields the
batches' results as they finish, in any order (the results say which run
each is, and every run depends only on its seed and point).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from typing import Any

from rplang.errors import UsageError
from rplang.sweep.runs import Job, RunSpec, run_batch

Result = tuple[int, int, dict[str, Any]]
#: Runs per batch at most: a batch is well under a second of work, so the last batches balance the workers and
#: Ctrl-C and the progress bar stay lively; a batch costs a few ms to send, which a run's 50 ms hides.
MAX_BATCH = 4


def local_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def batches(runs: Sequence[RunSpec], workers: int) -> list[list[RunSpec]]:
    """``runs`` in batches: about eight per worker (for balance), at most :data:`MAX_BATCH` runs each."""
    size = max(1, min(MAX_BATCH, math.ceil(len(runs) / (8 * max(1, workers)))))
    return [list(runs[i : i + size]) for i in range(0, len(runs), size)]


def serial(job: Job, runs: Sequence[RunSpec]) -> Iterator[list[Result]]:
    """One worker: this process, run after run."""
    for run in runs:
        yield run_batch(job, [run])


def pool(job: Job, runs: Sequence[RunSpec], workers: int) -> Iterator[list[Result]]:
    """A local process pool of ``workers`` processes (see :func:`_context` for how they start)."""
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    context = _context()
    if context.get_start_method() == "fork":
        _import_preload()  # once, here: the workers are copies of this process
    executor = ProcessPoolExecutor(workers, mp_context=context, initializer=_warm)
    try:
        pending = {executor.submit(run_batch, job, batch) for batch in batches(runs, workers)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
    except BaseException:  # interrupted, or the consumer stopped: the runs under way are not waited for
        _stop(executor)
        executor.shutdown(wait=False, cancel_futures=True)
        raise
    # Every batch is done: wait for the pool's own thread too. Left running (wait=False), it could close its
    # wake-up pipe just as the interpreter's exit hook writes to it: "OSError: Bad file descriptor" at exit.
    executor.shutdown(wait=True)


def _stop(executor: Any) -> None:
    """End the pool's processes now: a few batches are already queued to them, which Ctrl-C should not wait for."""
    terminate = getattr(executor, "terminate_workers", None)  # Python 3.14
    if terminate is not None:
        terminate()
        return
    for process in list(getattr(executor, "_processes", {}).values()):  # before 3.14: the pool's own processes
        process.terminate()


def start_pool_server() -> None:
    """Start the pool's forkserver now, so that its imports (about 1.3 s of a core) overlap the sweep's planning."""
    if _context().get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()  # returns at once: the server imports while this process reads the program


def _context() -> Any:
    """How the workers start: the cheapest way that is safe here.

    * fork, on Linux while this process runs one thread: a worker starts in milliseconds with everything this
      process imported and nothing to deadlock on (a fork copies only the thread that forks);
    * else forkserver (workers fork from a clean server that imported :data:`PRELOAD` once, about 1.3 s of a
      core), where there is one;
    * else spawn.
    """
    import multiprocessing
    import sys
    import threading

    if sys.platform == "linux" and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    server = multiprocessing.get_context("forkserver")
    server.set_forkserver_preload(list(PRELOAD))
    return server


#: What every run needs: the language, the simulator, numpy, and scipy.optimize, which the default estimator
#: imports on its first fit (0.75 s: paid once before the workers start, not by every worker's first run).
PRELOAD = (
    "rplang.sweep.runs", "rplang.api", "rplang.session", "rplang.engine.calibration", "rplang.backends.sim",
    "scipy.optimize",
)  # fmt: skip


def _import_preload() -> None:
    import importlib

    for module in PRELOAD:
        importlib.import_module(module)


def _warm() -> None:
    """A new worker imports what every run needs once, before its first batch (after a fork: already done).

    Ctrl-C reaches every process of the terminal's group: the sweep's own process stops the pool and keeps
    what finished, so a worker ignores it rather than die with a traceback of its own.
    """
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _import_preload()


def dask(job: Job, runs: Sequence[RunSpec], address: str) -> Iterator[list[Result]]:
    """The Dask cluster whose scheduler is at ``address`` (rplang must be installed on its workers)."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UsageError("--dask needs dask.distributed: pip install 'rplang[sweep]'") from None
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError, ValueError) as error:
        raise UsageError(f"--dask {address}: cannot reach the scheduler: {error}") from None
    try:
        workers = max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
        shared = client.scatter(job, broadcast=True)
        futures = [client.submit(run_batch, shared, batch, pure=False) for batch in batches(runs, workers)]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
    finally:
        client.close()
