"""The ``rp`` command: argument parsing, printing and exit codes — nothing else.

Only :func:`main` prints and decides the exit code; everything below raises
:class:`~rplang.errors.RpError`, which knows its code (64 usage, 65 bad
program or configuration, 70 runtime failure).
"""

from __future__ import annotations

import argparse
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from rplang import __version__
from rplang.errors import EX_OK, EX_SOFTWARE, RpError, UsageError, format_diagnostic

if TYPE_CHECKING:
    from rplang.backends.base import Backend
    from rplang.report import Report


CELL_HELP = "the simulator's cell file (default: <program>.cell.toml beside the program, else the paper's cell)"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="rp",
        description="Run and check rp robot programs that calibrate their sensors while they run.",
    )
    parser.add_argument("--version", action="version", version=f"rp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    check = sub.add_parser(
        "check",
        help="check programs without running them",
        description=("Parse and check programs; report every error at once. Exit 0 if all are fine, 65 otherwise."),
    )
    check.add_argument("files", nargs="+", metavar="FILE", help=".rp program files")
    check.add_argument("--backend", default=None, help="check against this backend's sensors and actions")
    check.add_argument("--cell", default=None, metavar="FILE", help=CELL_HELP)

    run = sub.add_parser(
        "run", help="run a program", description=("Run a program's entry PROGRAM N times (executions) on a backend.")
    )
    run.add_argument("file", metavar="FILE", help="the .rp program")
    run.add_argument("-n", "--executions", type=_positive, default=1, metavar="N", help="executions to run (default 1)")
    run.add_argument("--seed", type=int, default=None, help="random seed for the backend")
    run.add_argument("--entry", default=None, metavar="NAME", help="the PROGRAM to run (default: the first)")
    run.add_argument("--backend", default=None, help="backend name (default: sim, the simulator)")
    run.add_argument("--cell", default=None, metavar="FILE", help=CELL_HELP)
    run.add_argument("--report", default=None, metavar="FILE", help="write the report as JSON (docs/report.md)")
    run.add_argument(
        "--stop-on-error", action="store_true", help="end the run at the first failed execution (default: go on)"
    )
    run.add_argument(
        "--max-steps",
        type=_positive,
        default=None,
        metavar="N",
        help="statements allowed per execution before it is stopped (default 1,000,000)",
    )
    return parser


def _positive(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number of at least 1, got {value}")
    return value


def _report(error: RpError, sources: dict[str, str]) -> None:
    for item in error.diagnostics():
        source = _source(item.span.file, sources) if item.span else None
        print(format_diagnostic(item, source), file=sys.stderr)
    count = len(error.diagnostics())
    if count > 1:
        print(f"{count} errors", file=sys.stderr)


def _source(file: str, sources: dict[str, str]) -> str | None:
    """The text of ``file`` for a caret: the program's, or another file's (a cell file) read now."""
    if file not in sources:
        try:
            sources[file] = Path(file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
    return sources[file]


def _backend(name: str | None, program: str, cell: str | None, seed: int | None = None) -> Backend:
    """The backend to use; the cell file is ``--cell``, else ``<program>.cell.toml`` if it exists."""
    from rplang import backends
    from rplang.backends.cell import cell_path_for

    found = cell if cell is not None else cell_path_for(program)
    return backends.create(name or backends.DEFAULT_BACKEND, seed=seed, cell=found)


def _check(args: argparse.Namespace) -> int:
    from rplang.api import load_source, read_source

    worst = EX_OK
    for file in args.files:
        sources: dict[str, str] = {}
        try:
            sources[file] = read_source(file)
            load_source(sources[file], file, backend=_backend(args.backend, file, args.cell))
        except RpError as error:
            _report(error, sources)
            worst = max(worst, error.exit_code)
        else:
            print(f"{file}: ok")
    return worst


def _run(args: argparse.Namespace) -> int:
    from rplang.api import load_source, read_source, run

    sources: dict[str, str] = {}
    try:
        sources[args.file] = read_source(args.file)
        backend = _backend(args.backend, args.file, args.cell, args.seed)
        loaded = load_source(sources[args.file], args.file, backend=backend, entry=args.entry)
        kwargs = {"max_steps": args.max_steps} if args.max_steps else {}
        report = run(loaded, args.executions, stop_on_error=args.stop_on_error, **kwargs)
        if args.report:
            _write_report(report, args.report)
    except RpError as error:
        _report(error, sources)
        return error.exit_code
    from rplang.report import format_summary

    for line in format_summary(report, Path(args.file).name):
        print(line)
    if report.failed:
        first = report.failed[0]
        if first.failure is not None:
            print(f"rp: execution {first.number} of {len(report.executions)} failed:", file=sys.stderr)
            _report(first.failure, sources)
        return EX_SOFTWARE
    return EX_OK


def _write_report(report: Report, path: str) -> None:
    try:
        report.write_json(path)
    except OSError as error:
        raise UsageError(f"cannot write the report to '{path}': {error.strerror or error}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rp`` and ``python -m rplang``; returns the exit code."""
    try:
        args = _parser().parse_args(argv)
        if args.command == "check":
            return _check(args)
        if args.command == "run":
            return _run(args)
        _parser().print_help()
        return EX_OK
    except RpError as error:
        _report(error, {})
        return error.exit_code
    except KeyboardInterrupt:
        print("rp: interrupted", file=sys.stderr)
        return 130
    except Exception:  # a bug in rp itself, not in the user's program
        traceback.print_exc()
        print("rp: internal error (a bug in rp, not in your program): please report it", file=sys.stderr)
        return EX_SOFTWARE


def entry() -> NoReturn:
    sys.exit(main())
