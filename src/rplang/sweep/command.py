"""``rp sweep``: its arguments, the progress bar, the table and the exit code.

cli.py adds the subcommand's arguments with :func:`add_arguments` and calls :func:`command`,
which returns the exit code: 0, 70 when a run could not run or an execution
failed (each such point is named with its message), 130 when interrupted
(the finished runs are in the results file; ``--resume`` goes on).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from rplang.errors import EX_OK, EX_SOFTWARE, UsageError, format_error
from rplang.messages import counted


def add_arguments(
    p: argparse.ArgumentParser, cell_help: str, positive: Callable[[str], int], path: Callable[[str], str]
) -> None:
    """The ``sweep`` subcommand's arguments (cli.py makes its parser, and gives its converters: ``path`` refuses an
    empty file name)."""
    p.add_argument("file", metavar="FILE", help="the .rp program")
    p.add_argument(
        "--grid", type=path, default=None, metavar="SWEEP.toml", help="the grid: seeds, keys and their values"
    )
    values = "a grid key and its values, e.g. sensors.Sensor1.noise=0.01,0.02 or cell.units=0..19 (repeatable)"
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUES", help=values)
    p.add_argument("--seeds", default=None, metavar="N|LIST", help="N derived seeds, or a list: 1,2,3 or 1..20")
    p.add_argument("--seed", type=int, default=None, help="the root the seeds are derived from (default 0)")
    p.add_argument("-n", "--executions", type=positive, default=None, metavar="N", help="per run (default 100)")
    p.add_argument("--block", type=positive, default=None, metavar="N", help="hit rates per block of N executions")
    engine = p.add_mutually_exclusive_group()
    engine.add_argument("--workers", type=positive, default=None, metavar="N", help="local processes (default: all)")
    engine.add_argument("--dask", default=None, metavar="ADDRESS", help="run on this Dask scheduler instead")
    p.add_argument(
        "-o", "--output", type=path, default=None, metavar="FILE", help="results, JSON lines (default: beside)"
    )
    p.add_argument("--resume", action="store_true", help="keep the runs already in the results file")
    plots = p.add_mutually_exclusive_group()
    plots.add_argument(
        "--plot", type=path, default=None, metavar="DIR", help="folder for the PNGs (default: <results>-plots)"
    )
    plots.add_argument("--no-plot", action="store_true", help="no plots")
    p.add_argument("-q", "--quiet", action="store_true", help="no table and no progress bar: errors only")
    p.add_argument("--entry", default=None, metavar="NAME", help="the PROGRAM to run (default: the first)")
    p.add_argument("--backend", default=None, help="backend name (default: sim, the simulator)")
    p.add_argument("--cell", type=path, default=None, metavar="FILE", help=cell_help)
    p.add_argument("--max-steps", type=positive, default=None, metavar="N", help="statements per execution")


def command(args: argparse.Namespace) -> int:
    """Plan, run, print; the exit code."""
    from rplang.sweep import plan, run_sweep
    from rplang.sweep.results import table_lines

    if args.dask is None and args.workers != 1:
        from rplang.sweep.engines import start_pool_server

        start_pool_server()  # its imports overlap the planning
    ready = plan(_sweep(args))
    output = Path(args.output) if args.output else _default_output(args)
    if output.exists() and not args.resume:
        raise UsageError(f"'{output}' exists: --resume continues it, or remove it (or write elsewhere with -o)")
    runs = len(ready.runs)
    engine = f"Dask at {args.dask}" if args.dask else _workers(args.workers, runs)
    if not args.quiet:
        points, seeds = counted(len(ready.points), "point"), counted(len(ready.seeds), "seed")
        print(f"{Path(args.file).name}: {counted(runs, 'run')} ({points} × {seeds}) "
              f"of {counted(ready.job.executions, 'execution')} on {engine}")  # fmt: skip
    try:
        with _progress(args, runs) as tick:
            result = run_sweep(ready, workers=args.workers, dask=args.dask, output=output, resume=args.resume,
                               on_runs=tick)  # fmt: skip
    except KeyboardInterrupt:
        from rplang.sweep.results import read

        kept = len(read(output)) if output.exists() else 0
        print(
            f"rp: interrupted: {counted(kept, 'run')} of {runs} written to {output}; --resume goes on from there",
            file=sys.stderr,
        )
        raise
    axes = [name for name, _ in ready.sweep.axes()]
    if not args.quiet:
        for line in table_lines(result.summaries, axes):
            print(line)
        print(f"  results: {output} ({counted(len(result.rows), 'run')})")
        if not args.no_plot:
            print(f"  plots: {_plots(result.summaries, axes, args.plot or _plot_folder(output))}")
    return _failures(result)


def _sweep(args: argparse.Namespace) -> Any:
    from rplang.sweep.grid import Sweep, load_grid, override, parse_set

    options = {
        "executions": args.executions, "seeds": _seeds(args.seeds) if args.seeds else None, "seed": args.seed,
        "block": args.block, "cell": args.cell, "backend": args.backend, "entry": args.entry,
        "max_steps": args.max_steps,
    }  # fmt: skip
    axes = [parse_set(text) for text in args.set]
    if args.grid:
        return override(load_grid(args.grid, args.file, **options), axes)
    return Sweep(args.file, grid=tuple(axes), **{k: v for k, v in options.items() if v is not None})


def _seeds(text: str) -> int | tuple[int, ...]:
    from rplang.sweep.grid import parse_values

    if text.isdigit() and int(text) > 0:
        return int(text)
    given = parse_values(text, "--seeds", lambda key, message, **_: UsageError(f"--seeds {text}: {message}"))
    if text.isdigit() or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in given):
        raise UsageError(f"--seeds {text}: expected a number of seeds, or seeds such as 1,2,3 or 1..20")
    return tuple(int(s) for s in given)  # type: ignore[call-overload]


def _default_output(args: argparse.Namespace) -> Path:
    """Beside the grid file (``paper.sweep.toml`` -> ``paper.sweep.jsonl``), else ``<program>.sweep.jsonl`` here."""
    if args.grid:
        return Path(args.grid).with_suffix(".jsonl")
    return Path(Path(args.file).stem + ".sweep.jsonl")


def _plot_folder(output: Path) -> Path:
    return output.with_name(output.stem + "-plots")


def _workers(workers: int | None, runs: int) -> str:
    from rplang.sweep.engines import local_workers

    count = min(workers or local_workers(), max(1, runs))
    return "1 worker (this process)" if count == 1 else f"{count} local worker processes"


def _plots(summaries: Any, axes: list[str], folder: Path | str) -> str:
    from rplang.sweep.plots import plot_sweep

    try:
        written = plot_sweep(summaries, axes, folder)
    except OSError as error:
        raise UsageError(f"cannot write the plots into '{folder}': {error.strerror or error}") from None
    return f"{counted(len(written), 'PNG')} in {folder}" if written else "none (nothing but the seed varies)"


def _failures(result: Any) -> int:
    """Each point with a run that could not run, or with failed executions, named on stderr; the exit code."""
    code = EX_OK
    for s in result.summaries:
        label = ", ".join(f"{k} = {v}" for k, v in s.point.label().items()) or "the only point"
        for error in s.errors:  # one placed in the grid file is shown under its line, as rp run shows a cell file's
            why = f":\n{format_error(error)}" if error.span is not None else f": {error.message}"
            print(f"rp: point {s.point.index} ({label}): a run could not run{why}", file=sys.stderr)
            code = EX_SOFTWARE
        if s.failed:
            first = next(r["first_failure"] for r in result.rows if r["point"] == s.point.index and r.get("failed"))
            failed = f"{counted(s.failed, 'execution')} failed"
            print(f"rp: point {s.point.index} ({label}): {failed}; the first: {first}", file=sys.stderr)
            code = EX_SOFTWARE
    return code


@contextlib.contextmanager
def _progress(args: argparse.Namespace, runs: int) -> Iterator[Callable[[int], None] | None]:
    """A progress bar over runs on a terminal; nothing in a pipe or with -q."""
    if args.quiet or runs < 2 or not sys.stdout.isatty():
        yield None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    bar = Progress(*columns, transient=True)
    task = bar.add_task(f"{Path(args.file).name} runs", total=runs)

    def tick(n: int) -> None:
        if not bar.live.is_started:  # drawn from the first finished runs on: its thread starts after the pool's
            bar.start()  # workers, which then fork from a process of one thread (engines._context)
        bar.advance(task, n)

    try:
        yield tick
    finally:
        bar.stop()
