"""Every run of a plan through an engine (one process, a local pool, Dask), gathered into a :class:`SweepResult`.

:func:`run_sweep` lists what is left to run (with ``resume``, the runs a results file already holds are
kept), hands the runs to the engine in batches, writes each finished run to the results file as it comes
and summarises every point's rates over its seeds at the end.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rplang.errors import ConfigError
from rplang.messages import counted
from rplang.sweep.grid import Sweep
from rplang.sweep.planning import Plan, plan
from rplang.sweep.results import PointSummary, ResultsFile, read, row, run_key, summarise


@dataclass
class SweepResult:
    """What a sweep produced: every run's line (in run order) and each point's rates over seeds."""

    plan: Plan
    rows: list[dict[str, Any]]
    summaries: list[PointSummary]
    complete: bool  # False: interrupted, ``rows`` are the runs that finished

    @property
    def errors(self) -> list[dict[str, Any]]:
        """The runs that could not run."""
        return [r for r in self.rows if r.get("error") is not None]

    @property
    def failed(self) -> bool:
        """A run that could not run, or an execution that failed: the sweep's exit is 70."""
        return any(r.get("error") is not None or r.get("failed") for r in self.rows)


def run_sweep(
    sweep: Sweep | Plan,
    *,
    workers: int | None = None,
    dask: str | None = None,
    output: str | Path | None = None,
    resume: bool = False,
    on_runs: Callable[[int], None] | None = None,
) -> SweepResult:
    """Run every (seed, point) of ``sweep`` and gather the results.

    ``workers``: local processes (default: every core; 1 runs in this
    process); ``dask``: a scheduler's address instead. ``output``: the JSON
    lines file; with ``resume`` the runs it already holds (without an error)
    are kept and not run again. ``on_runs(n)`` follows the progress (n runs
    just finished). A KeyboardInterrupt stops the sweep; the finished runs
    are in ``output`` and the interrupt is raised on.
    """
    if not isinstance(sweep, Plan) and dask is None and workers != 1:
        from rplang.sweep.engines import start_pool_server

        start_pool_server()
    ready = sweep if isinstance(sweep, Plan) else plan(sweep)
    order = {run_key(ready.points[r.point].label(), r.seed, ready.job.executions): i for i, r in enumerate(ready.runs)}
    made = ready.job.fingerprint()
    kept = _resumed(Path(output), order, made) if (resume and output is not None and Path(output).exists()) else []
    done = {run_key(r["label"], r["seed"], r["executions"]) for r in kept}
    todo = [r for r in ready.runs if run_key(ready.points[r.point].label(), r.seed, ready.job.executions) not in done]
    if on_runs is not None and kept:
        on_runs(len(kept))
    results = ResultsFile(Path(output), order, kept) if output is not None else None
    rows = list(kept)
    complete = False
    try:
        for batch in _engine(ready, todo, workers, dask):
            for point, replicate, outcome in batch:
                line = row(ready.points[point], replicate, ready.seeds[replicate], ready.job.executions, outcome, made)
                rows.append(line)
                if results is not None:
                    results.add(line)
            if on_runs is not None:
                on_runs(len(batch))
        complete = True
    finally:
        if results is not None:
            rows = results.finish(complete)
        else:
            rows.sort(key=lambda r: order[run_key(r["label"], r["seed"], r["executions"])])
    return SweepResult(ready, rows, summarise(ready.points, rows), complete)


def _engine(ready: Plan, todo: Sequence[Any], workers: int | None, dask: str | None) -> Iterator[list[Any]]:
    from rplang.sweep import engines

    if dask is not None:
        return engines.dask(ready.job, todo, dask)
    count = workers if workers is not None else engines.local_workers()
    if count <= 1 or len(todo) <= 1:
        return engines.serial(ready.job, todo)
    return engines.pool(ready.job, todo, min(count, len(todo)))


def _resumed(path: Path, order: dict[Any, int], made: str) -> list[dict[str, Any]]:
    """The finished runs of ``path``; a run of another sweep there is refused (resume with the same grid).

    So is a run of this grid made another way (``made``: another version of the program, a file it imports,
    the cell or rplang): its results would be mixed with the new ones under the same labels.
    """
    kept = []
    for line, data in enumerate(read(path), 1):
        try:
            key = run_key(data["label"], data["seed"], data["executions"])
        except (KeyError, TypeError):
            raise ConfigError(f"{path}: run {line}: not a run of a sweep (no label, seed or executions)") from None
        if key not in order:
            raise ConfigError(
                f"{path}: run {line} ({key[0]}, seed {key[1]}, {counted(key[2], 'execution')}) is not a run of this "
                "sweep: resume with the same program, grid, seeds and executions, or write to another file (-o)"
            )
        if data.get("error") is not None:  # run again
            continue
        if data.get("made") != made:
            how = (
                "was written by an older rp, which did not record how a run was made"
                if "made" not in data
                else "was made from another version of the program, a file it imports, the cell file or rplang"
            )
            raise ConfigError(
                f"{path}: run {line} ({key[0]}, seed {key[1]}) {how}: resume continues only the same sweep; write to "
                "another file (-o) or remove this one"
            )
        kept.append(data)
    return kept
