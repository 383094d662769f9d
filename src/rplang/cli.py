"""The ``rp`` command: argument parsing, printing and exit codes — nothing else.

Only :func:`main` prints and decides the exit code; everything below raises
:class:`~rplang.errors.RpError`, which knows its code (64 usage, 65 bad
program or configuration, 70 runtime failure).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, NoReturn

from rplang import __version__
from rplang.errors import (
    EX_INTERRUPTED,
    EX_OK,
    EX_SOFTWARE,
    ConfigError,
    ErrorList,
    NameNotFound,
    NoProgram,
    RpError,
    UsageError,
    format_error,
)
from rplang.messages import counted
from rplang.streams import reader_may_go

if TYPE_CHECKING:
    from rplang.api import Loaded
    from rplang.backends.base import Backend
    from rplang.checker import Program
    from rplang.coverage import Coverage
    from rplang.hooks import Listener
    from rplang.report import ExecutionRecord, Report
    from rplang.store import Store
    from rplang.trace import Tracer


#: Diagnostics printed for one file; the rest are counted ("… and N more").
MAX_PRINTED_ERRORS = 50

SEED_HELP = "the simulator's seed, a whole number from 0 to 2**63 - 1 (default 0): same seed, same run"
CELL_HELP = "the simulator's cell file (default: <program>.cell.toml beside the program, else the paper's cell)"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


def _help_of(args: argparse.Namespace) -> str:
    """The command whose ``--help`` lists the options ``args`` were parsed with: ``rp run``, ``rp calib show``."""
    words = ["rp", getattr(args, "command", None), getattr(args, "calib_command", None)]
    return " ".join(w for w in words if w)


def _command_of(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names, if it names one before any help option (None: build them all)."""
    for arg in argv:
        if arg in ("-h", "--help"):
            return None
        if not arg.startswith("-"):
            return arg if arg in _SUBCOMMANDS else None
    return None


def _parser(command: str | None = None) -> argparse.ArgumentParser:
    """The argument parser; given ``command``, only that subcommand's arguments are defined.

    Defining all of them (~110 arguments, ~15 parsers) is a tenth of ``rp check``'s start-up; a subcommand's
    parsing, help and errors depend only on its own parser, and an unknown name or ``rp --help`` gets all.
    """
    parser = _Parser(
        prog="rp",
        description="Run and check rp robot programs that calibrate their sensors while they run.",
    )
    parser.add_argument("--version", action="version", version=f"rp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, each in _SUBCOMMANDS.items():
        if command is None or command == name:
            each.arguments(sub.add_parser(name, help=each.help, description=each.description))
    return parser


class _Subcommand(NamedTuple):
    """One subcommand: its line in ``rp --help``, its ``--help``'s description, its arguments and what runs it."""

    help: str
    description: str | None
    arguments: Callable[[_Parser], None]
    run: Callable[[argparse.Namespace], int]


def _check_arguments(check: _Parser) -> None:
    check.add_argument("files", nargs="+", metavar="FILE", help=".rp program files")
    check.add_argument("--backend", default=None, help="check against this backend's sensors and actions")
    check.add_argument("--cell", type=_path, default=None, metavar="FILE", help=CELL_HELP)


def _run_arguments(run: _Parser) -> None:
    run.add_argument("file", metavar="FILE", help="the .rp program")
    _run_options(run)


def _debug_arguments(debug: _Parser) -> None:
    debug.add_argument("file", metavar="FILE", nargs="?", help="the .rp program (with --dap: from the launch request)")
    debug.add_argument("--dap", action="store_true", help="speak the Debug Adapter Protocol on stdio (editors)")
    _run_options(debug)


def _plot_arguments(plot: _Parser) -> None:
    plot.add_argument("report", metavar="REPORT.json")
    plot.add_argument(
        "-o", "--output", type=_path, default="plots", metavar="DIR", help="folder for the PNGs (default: plots)"
    )


def _fmt_arguments(fmt: _Parser) -> None:
    fmt.add_argument("files", nargs="+", metavar="FILE", help=".rp program files")
    fmt.add_argument("--check", action="store_true", help="change nothing: print a diff, exit 1 if a file would change")


def _no_arguments(parser: _Parser) -> None:
    """rp lsp takes none: the editor speaks to it on stdio."""


def _sweep_arguments(sweep: _Parser) -> None:
    from rplang.sweep.command import add_arguments

    add_arguments(sweep, CELL_HELP, _positive, _path)


def _view_arguments(view: _Parser) -> None:
    view.add_argument("file", metavar="FILE", help="a .rp program or a .cell.toml cell file")
    view.add_argument("--cell", type=_path, default=None, metavar="FILE", help=CELL_HELP)
    view.add_argument(
        "-o", "--output", type=_path, default="cell.png", metavar="OUT", help=".png or .html (default: cell.png)"
    )
    view.add_argument("--execution", type=_positive, default=None, metavar="K", help="the tool's path in execution K")
    view.add_argument("--seed", type=int, default=None, help="the simulator's seed (default 0)")
    view.add_argument(
        "--zoom", action="store_true", help="PNG: frame the task (objects, beams, poses), not the whole workspace"
    )


def _run_options(run: argparse.ArgumentParser) -> None:
    """The options of rp run, which rp debug takes too."""
    run.add_argument("-n", "--executions", type=_positive, default=1, metavar="N", help="executions to run (default 1)")
    run.add_argument("--seed", type=_seed, default=None, help=SEED_HELP)
    run.add_argument("--entry", default=None, metavar="NAME", help="the PROGRAM to run (default: the first)")
    run.add_argument("--backend", default=None, help="backend name (default: sim, the simulator)")
    run.add_argument("--cell", type=_path, default=None, metavar="FILE", help=CELL_HELP)
    run.add_argument(
        "--robot", type=_path, default=None, metavar="FILE", help="--backend ur: the robot file (docs/ur.md)"
    )
    run.add_argument("--dry-run", action="store_true", help="--backend ur: connect to nothing, print the commands")
    run.add_argument("--yes", action="store_true", help="--backend ur: do not ask before the first motion")
    run.add_argument(
        "--report", type=_path, default=None, metavar="FILE", help="write the report as JSON (docs/report.md)"
    )
    run.add_argument("--plot", type=_path, default=None, metavar="DIR", help="write PNG plots of the learning into DIR")
    run.add_argument(
        "--trace", action="store_true", help="print every statement, pose, reading and engine decision (to stderr)"
    )
    run.add_argument(
        "--trace-file", type=_path, default=None, metavar="FILE", help="write the trace as JSON lines to FILE"
    )
    quiet = run.add_mutually_exclusive_group()
    quiet.add_argument("-q", "--quiet", action="store_true", help="no summary and no progress bar: errors only")
    quiet.add_argument("--json", action="store_true", help="the report as JSON on standard output, no summary")
    store = run.add_mutually_exclusive_group()
    store.add_argument(
        "--store",
        type=_path,
        default=None,
        metavar="PATH",
        help="calibration store (default: <program>.calib.sqlite beside it)",
    )
    store.add_argument("--no-store", action="store_true", help="learn in memory only; keep nothing")
    run.add_argument("--fresh", action="store_true", help="start a new calibration (the old one stays archived)")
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
    run.add_argument(
        "--coverage", type=_path, default=None, metavar="FILE",
        help="write which statements and branches ran: .json, or .lcov/.info (LCOV); a table is printed too",
    )  # fmt: skip


def _calib_arguments(calib: _Parser) -> None:
    commands = calib.add_subparsers(dest="calib_command", metavar="COMMAND", parser_class=_Parser, required=True)
    _store_target(commands.add_parser("list", help="the stored mappings"))
    show = _store_target(commands.add_parser("show", help="a mapping's tuples and its current estimate"), "MAPPING")
    show.add_argument(
        "--plot", type=_path, default=None, metavar="FILE", help="also draw the tuples and the estimate as a PNG"
    )
    export = _store_target(commands.add_parser("export", help="the stored tuples as CSV or JSON"))
    export.add_argument(
        "-o", "--output", type=_path, default=None, metavar="FILE", help="write here (default: standard output)"
    )
    export.add_argument("--format", choices=("csv", "json"), default=None, help="default: from -o's suffix, else csv")
    imp = _store_target(
        commands.add_parser("import", help="add tuples from a CSV file or a JSON export (source 'import')"), "FILE"
    )
    imp.add_argument("--mapping", default=None, metavar="NAME", help="only this mapping (or: the CSV's mapping)")
    _store_target(
        commands.add_parser("reset", help="archive a mapping's data: the next run starts it afresh"), "MAPPING"
    )
    reref = commands.add_parser("reref", help="measure a mapping's reference signal again, on the backend")
    reref.add_argument("target", metavar="PROGRAM", help="the program (for its backend and cell)")
    reref.add_argument("mapping", metavar="MAPPING")
    reref.add_argument(
        "--store", type=_path, default=None, metavar="PATH", help="the store (default: beside the program)"
    )
    reref.add_argument("--backend", default=None)
    reref.add_argument("--cell", type=_path, default=None, metavar="FILE", help=CELL_HELP)
    reref.add_argument("--seed", type=_seed, default=None, help=SEED_HELP)


def _store_target(parser: _Parser, operand: str | None = None) -> _Parser:
    """TARGET (a program or a store file), or ``--store FILE`` as rp run takes it; then the command's operand."""
    parser.add_argument("target", metavar="TARGET", nargs="?", help="a program (its store beside it) or a store file")
    if operand is not None:
        parser.add_argument("operand", metavar=operand, nargs="?")
        parser.set_defaults(operand_dest=operand.lower())  # args.mapping or args.file, once resolved
    parser.add_argument("--store", type=_path, default=None, metavar="FILE", help="the store file (instead of TARGET)")
    return parser


def _resolve_target(args: argparse.Namespace) -> None:
    """``--store FILE`` stands for TARGET: then the one positional argument is the operand (MAPPING, FILE)."""
    needs = "operand_dest" in args
    if args.store is not None:
        if needs and args.operand is None:
            args.operand = args.target
        elif args.target is not None:
            raise UsageError("give the store as TARGET or as --store, not both")
        args.target = args.store
    if args.target is None or (needs and args.operand is None):
        missing = "TARGET" if args.target is None else f"the {args.operand_dest.upper()} after TARGET"
        command = f"rp calib {args.calib_command}"
        raise UsageError(f"{command}: {missing} is missing (see '{command} --help')")
    if args.target.endswith(".toml"):  # "is not an SQLite file" says what it is not
        raise UsageError(f"'{args.target}' is a cell or robot file: give the program (its store is beside it) "
                         "or the store file")  # fmt: skip
    if needs:
        setattr(args, args.operand_dest, args.operand)


def _calib(args: argparse.Namespace) -> int:
    from rplang import calib

    command = args.calib_command
    if command == "reref":
        return _reref(args)
    _resolve_target(args)
    if command == "import":
        return _calib_import(args)
    looking = command in ("list", "show", "export")  # these work on a read-only store
    with calib.open_store(args.target, read_only=looking) as store:
        if command == "list":
            lines = calib.list_lines(store)
        elif command == "show":
            lines = calib.show_lines(store, args.mapping)
            if args.plot:
                lines.append(f"{calib.plot_mapping(store, args.mapping, args.plot)}: the tuples and the estimate")
        elif command == "export":
            kind = args.format or ("json" if args.output and args.output.endswith(".json") else "csv")
            text = calib.export_text(store, kind)
            if args.output is None:
                sys.stdout.write(text)
                return EX_OK
            try:
                Path(args.output).write_text(text, encoding="utf-8")
            except OSError as error:
                raise UsageError(f"cannot write '{args.output}': {error.strerror or error}") from None
            lines = [f"{args.output}: {counted(len(store.active()), 'mapping')} exported as {kind}"]
        else:
            lines = calib.reset_lines(store, args.mapping)
    for line in lines:
        print(line)
    return EX_OK


def _calib_import(args: argparse.Namespace) -> int:
    """rp calib import: the file is read first, the import is one transaction (a failure midway keeps none of
    it), and a store this import created is removed again if the import fails (a file that cannot be read or
    parsed, a mapping the store lacks): a failed import leaves the store as it was, a failed first one nothing."""
    from rplang import calib
    from rplang.source import read_text

    text = read_text(args.file, "file to import")
    path = calib.store_path(args.target)
    fresh = not path.exists()
    try:
        with calib.open_store(args.target, must_exist=False) as store:
            lines = calib.import_file(store, args.file, text, args.mapping)
    except BaseException:
        if fresh:
            for made in (path, path.with_name(path.name + "-wal"), path.with_name(path.name + "-shm")):
                made.unlink(missing_ok=True)
        raise
    for line in lines:
        print(line)
    return EX_OK


def _reref(args: argparse.Namespace) -> int:
    from rplang import calib
    from rplang.api import load
    from rplang.binding import reference_signal

    backend = _backend(args.backend, args.target, args.cell, args.seed)
    load(args.target, backend=backend)  # checks the program, and that its sensors exist
    with calib.open_store(args.store or args.target) as store:
        for line in calib.reref_lines(store, args.mapping, lambda spec: reference_signal(backend, spec)):
            print(line)
    return EX_OK


def _editor(args: argparse.Namespace) -> int:
    """rp fmt and rp lsp (docs/editor.md)."""
    if args.command == "lsp":
        from rplang.lsp import serve

        return serve()
    from rplang.fmt import format_files

    return format_files(args.files, args.check, print)


def _whole(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None


def _positive(text: str) -> int:
    value = _whole(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a number of at least 1, got {value}")
    return value


def _path(text: str) -> str:
    """A file or folder option's value: given empty (``--store ''``, ``--stor=``, ``-o ''``) it would read as not
    given (the default store written quietly) or as the folder '.'. An operand of that name (``rp plot ''``) is the
    input reader's to refuse: no such file."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path; give the file's name")
    return text


def _seed(text: str) -> int:
    from rplang.backends.base import valid_seed

    try:
        return valid_seed(_whole(text))
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None


def _report(error: RpError, sources: dict[str, str]) -> None:
    print(format_error(error, sources, limit=MAX_PRINTED_ERRORS), file=sys.stderr)
    count = len(error.diagnostics())
    if count > 1:
        print(f"{count} errors", file=sys.stderr)


def _backend(name: str | None, program: str, cell: str | None, seed: int | None = None, **extra: Any) -> Backend:
    """The backend to use: ``--backend`` on ``--cell``, else on ``<program>.cell.toml`` if it exists."""
    from rplang import backends

    return backends.for_program(program, name, cell=cell, seed=seed, **extra)


def _note_cell(error: RpError, program: str, backend: Backend | None, cell: str | None) -> None:
    """Under each name not found, which cell the program was checked against, if the user did not choose it."""
    from rplang.backends import checked_against

    note = checked_against(program, backend, cell) if backend is not None else None
    if note is not None:  # the name may be one that the cell the user meant has
        for missing in (e for e in error.diagnostics() if isinstance(e, NameNotFound)):
            missing.notes = (note,)


def _check(args: argparse.Namespace) -> int:
    from rplang.api import load_source, read_source

    worst = EX_OK
    for file in args.files:
        sources: dict[str, str] = {}
        backend = None
        try:
            sources[file] = read_source(file)
            try:
                backend = _backend(args.backend, file, args.cell)
            except ConfigError as broken:  # a cell (or robot) file that does not read: the program's own errors too
                raise _beside_broken_cell(broken, sources[file], file) from None
            loaded = load_source(sources[file], file, backend=backend)
        except RpError as error:
            if isinstance(error, ErrorList) and any(isinstance(e, NoProgram) for e in error.errors):
                wrong = [e for e in error.errors if not isinstance(e, NoProgram)]
                if not wrong:  # a library, checked alone
                    print(f"{file}: ok (a library: no PROGRAM to run)")
                    continue
                error = ErrorList(wrong)
            _note_cell(error, file, backend, args.cell)
            _report(error, sources)
            worst = max(worst, error.exit_code)
        else:
            print(f"{file}: ok")
            _blind(file, args, loaded)
    return worst


def _beside_broken_cell(broken: ConfigError, source: str, file: str) -> ErrorList:
    """The errors of the cell file that does not read, and those of the program that no cell changes: its syntax
    and its IMPORTs' (a file missing, a cycle). The rest of the check (names, types, units) rests on the cell's
    sensors, actions and taught poses; checked against another cell it would call names undefined that the
    user's cell has, so it waits for the cell. ``rp check`` and ``rp run`` say the same. Exit 65, as either alone
    (a syntax error and a cell that does not read are both a file to mend before anything can run)."""
    from rplang.errors import too_deep
    from rplang.modules import link
    from rplang.parser import parse

    try:
        link(parse(source, file))
        own: Sequence[RpError] = ()
    except RpError as error:
        own = error.diagnostics()
    except RecursionError:
        own = (too_deep(file),)
    checked = f"of {file} only the syntax and IMPORTs were checked" if own else f"{file} parses, IMPORTs included"
    last = broken.diagnostics()[-1]
    last.notes = (*last.notes, f"{checked}; its names, types and units are checked once the cell reads")
    return ErrorList([*broken.diagnostics(), *own])


def _blind(file: str, args: argparse.Namespace, loaded: Loaded) -> None:
    """A sensor the simulator's cell leaves blind at the reference: a warning pointing to rp view."""
    if args.backend in (None, "sim"):
        from rplang.view import blind_sensors

        for line in blind_sensors(file, args.cell, loaded):
            _warn(line)


def _run(args: argparse.Namespace) -> int:
    from rplang.api import load_source, read_source, run
    from rplang.session import Interrupted

    sources: dict[str, str] = {}
    backend = None
    quit_debugger = False
    try:
        sources[args.file] = read_source(args.file)
        if (args.robot or args.dry_run or args.yes) and args.backend != "ur":
            raise UsageError("--robot, --dry-run and --yes are for --backend ur")
        _writable_outputs(args)
        ur = {"robot": args.robot, "dry_run": args.dry_run, "yes": args.yes, "out": _out(args)}
        try:
            backend = _backend(args.backend, args.file, args.cell, args.seed, **ur)
        except ConfigError as broken:  # as rp check says it: the program's own errors too
            raise _beside_broken_cell(broken, sources[args.file], args.file) from None
        loaded = load_source(sources[args.file], args.file, backend=backend, entry=args.entry)
        kwargs = {"max_steps": args.max_steps} if args.max_steps else {}
        coverage, listeners = _listeners(args, loaded)
        with (
            _open_store(args, loaded.program) as store,
            _progress(args) as (out, tick),
            _tracer(args, sources) as tracer,
        ):
            before = store.last_execution() if store is not None else 0
            try:
                report = run(
                    loaded, args.executions, stop_on_error=args.stop_on_error, store=store, warn=_warn,
                    out=out, on_execution=tick, tracer=tracer, keep=_keep(args), listeners=listeners, **kwargs,
                )  # fmt: skip
            except Interrupted as interrupted:  # Ctrl-C: what finished is still summarised, written and plotted
                report = interrupted.report
                quit_debugger = args.command == "debug" and _quit(interrupted.cause)
            where = _store_line(store, before) if store is not None else _no_store_line(args, loaded.program)
        try:
            # The JSON form samples the true curves and copies S: made once, for all that need it.
            data = report.to_json() if (args.report or args.plot or args.json) else None
            if args.report:
                _write_report(data, args.report)
            if args.plot:
                plotted = _plot(data, args.plot)
            if coverage is not None:
                from rplang.coverage import write

                write(coverage, args.coverage)
        except RpError as error:  # the executions ran: say so, and where their calibration is
            kept = (
                f"; {'its' if report.count == 1 else 'their'} calibration is in {store.path}"
                if store is not None
                else ""
            )
            error.notes = (*error.notes, f"the {counted(report.count, 'execution')} ran{kept}")
            raise
    except RpError as error:
        _note_cell(error, args.file, backend, args.cell)
        _report(error, sources)
        return error.exit_code
    if args.json:
        from rplang.report import dumps

        assert data is not None
        print(dumps(data))  # made whole before anything is printed: never half a document
    elif not args.quiet:
        plots = [f"  plots: {counted(len(plotted), 'PNG')} in {args.plot}"] if args.plot else []
        _print_summary(args, report, backend, [where, *plots], quit_debugger)
    if coverage is not None:
        for line in ["coverage of the program's statements and branches:", *coverage.table()]:
            print(line, file=sys.stderr if args.json else sys.stdout)
    if report.interrupted and quit_debugger:
        print(f"rp: quit the debugger after {counted(report.count, 'finished execution')}", file=sys.stderr)
        return EX_OK
    if report.interrupted:
        print(f"rp: interrupted after {counted(report.count, 'finished execution')}", file=sys.stderr)
        return EX_INTERRUPTED
    if report.failed:
        first = report.failed[0]
        if first.failure is not None:
            which = f"{first.number} of {report.count}"  # numbered on from a store: which of this run's, too
            which = f"{first.number} (this run's {first.number - before} of {report.count})" if before else which
            print(f"rp: execution {which} failed:", file=sys.stderr)
            _report(first.failure, sources)
        return EX_SOFTWARE
    return EX_OK


def _writable_outputs(args: argparse.Namespace) -> None:
    """--report, --plot and --coverage are written after the executions: one that cannot be written is refused
    before anything runs (else the robot moves, and the file is missing at the end)."""
    if args.coverage:
        from rplang.coverage import format_of

        try:
            format_of(args.coverage)
        except UsageError as error:
            raise UsageError(f"{error.message} (nothing was run)") from None
    for path, what, folder in ((args.report, "report", False), (args.coverage, "coverage report", False),
                               (args.plot, "plots", True)):  # fmt: skip
        if path is None:
            continue
        target = Path(path)
        if target.is_dir() != folder and target.exists():
            kind = "a folder" if target.is_dir() else "a file"
            raise UsageError(f"cannot write the {what} to '{path}': it is {kind} (nothing was run)")
        above = target.parent if not folder else next((p for p in (target, *target.parents) if p.exists()), Path("."))
        if not above.is_dir() or not os.access(above, os.W_OK | os.X_OK):
            why = f"no folder '{above}'" if not above.is_dir() else f"the folder '{above}' is not writable"
            raise UsageError(f"cannot write the {what} to '{path}': {why} (nothing was run)")


def _listeners(args: argparse.Namespace, loaded: Loaded) -> tuple[Coverage | None, list[Listener]]:
    """--coverage's listener, and rp debug's debugger on the terminal."""
    listeners: list[Listener] = []
    coverage = None
    if args.coverage:
        from rplang.coverage import Coverage

        coverage = Coverage()
        listeners.append(coverage)
    if args.command == "debug":
        from rplang.debug.engine import Debugger
        from rplang.debug.terminal import Terminal

        terminal = Terminal(sys.stdin, sys.stdout, echo=not sys.stdin.isatty())
        listeners.append(Debugger(terminal, loaded.builtins))
    return coverage, listeners


def _debug(args: argparse.Namespace) -> int:
    if args.dap:
        from rplang.debug.dap import serve

        return serve()
    if args.file is None:
        raise UsageError("rp debug needs the program FILE (or --dap, for an editor)")
    if args.json:
        raise UsageError("rp debug holds its session on standard output: --json is for rp run (or use --report)")
    return _run(args)


def _quit(cause: KeyboardInterrupt | None) -> bool:
    """Whether the debugger's quit (not a Ctrl-C) stopped the run."""
    from rplang.debug.engine import Quit

    return isinstance(cause, Quit)


def _print_summary(
    args: argparse.Namespace, report: Report, backend: Backend, tail: list[str], quit_debugger: bool = False
) -> None:
    from rplang.backends import default_cell
    from rplang.summary import format_summary

    for line in format_summary(report, Path(args.file).name, quit_debugger):
        print(line)
    fallback = default_cell(args.file, backend, args.cell)
    if fallback is not None:  # the header names the cell's file only; say it was not the user's
        print(f"  ran on {fallback}")
    for line in tail:
        print(line)


def _out(args: argparse.Namespace) -> Callable[[str], None]:
    """Where PRINT (and a dry run's commands) go: standard output, or standard error when it is --json's."""
    return (lambda line: print(line, file=sys.stderr)) if args.json else print


@contextlib.contextmanager
def _progress(args: argparse.Namespace) -> Iterator[tuple[Callable[[str], None], Callable[[ExecutionRecord], None]]]:
    """Where PRINT goes, and what follows each execution: a progress bar on a terminal, nothing in a pipe.

    With --json, standard output is the report's, so PRINT goes to standard error.
    """
    out = _out(args)
    if (
        args.quiet
        or args.json
        or args.trace
        or args.command == "debug"
        or args.executions < 2
        or not sys.stdout.isatty()
    ):
        yield out, lambda record: None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, transient=True) as bar:
        task = bar.add_task(Path(args.file).name, total=args.executions)

        def tick(record: ExecutionRecord) -> None:
            bar.advance(task)

        yield (lambda line: bar.console.print(line, markup=False, highlight=False)), tick


@contextlib.contextmanager
def _tracer(args: argparse.Namespace, sources: dict[str, str]) -> Iterator[Tracer | None]:
    """--trace (text on stderr, beside the program's output) and --trace-file (JSON lines)."""
    if not args.trace and not args.trace_file:
        yield None
        return
    from rplang.trace import Tracer

    with contextlib.ExitStack() as files:
        jsonl = None
        if args.trace_file:
            try:
                jsonl = files.enter_context(open(args.trace_file, "w", encoding="utf-8"))
            except OSError as error:
                raise UsageError(f"cannot write the trace to '{args.trace_file}': {error.strerror or error}") from None
        yield Tracer(sys.stderr if args.trace else None, jsonl, sources)


def _plot(data: dict[str, Any] | None, folder: str) -> list[Path]:
    from rplang.plot import plot_report

    assert data is not None
    try:
        return plot_report(data, folder)
    except OSError as error:
        raise UsageError(f"cannot write the plots into '{folder}': {error.strerror or error}") from None


def _plot_command(args: argparse.Namespace) -> int:
    import json

    from rplang.report import SCHEMA
    from rplang.source import read_text

    text = read_text(args.report, "report")  # missing, a directory, unreadable, not UTF-8: as any input file
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{args.report}: not a JSON report ({error})") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA or "calibrations" not in data:
        raise ConfigError(f"{args.report}: not an rp run report (schema {SCHEMA}); write one with rp run --report")
    for path in _plot(data, args.output):
        print(path)
    return EX_OK


def _keep(args: argparse.Namespace) -> int | None:
    """Every execution's record when a report, plots or JSON need them; else only the newest (flat memory)."""
    return None if (args.report or args.plot or args.json) else 100


def _warn(message: str) -> None:
    print(f"rp: warning: {message}", file=sys.stderr)


def _open_store(args: argparse.Namespace, program: Program) -> contextlib.AbstractContextManager[Store | None]:
    """The run's store; none with --no-store or --dry-run, and none for a program without a MAPPING."""
    if not program.mappings:  # nothing to keep: no file is made
        return contextlib.nullcontext(None)
    if args.no_store or args.dry_run or _fake_in_memory(args):  # simulated or scripted readings never reach an S
        if args.fresh:
            raise UsageError(f"--fresh needs a store (it archives the stored calibration); {_why_no_store(args)}")
        return contextlib.nullcontext(None)
    from rplang.paths import store_path_for
    from rplang.store import Store

    store = Store(args.store or store_path_for(args.file))
    if args.fresh:
        count = store.archive()
        if count:
            _warn(f"--fresh: {counted(count, 'stored mapping')} archived in {store.path}")
    return store


def _fake_in_memory(args: argparse.Namespace) -> bool:
    """The fake's scripted readings learn in memory unless a --store is named: never into the program's own S."""
    return bool(args.backend == "fake" and not args.store)


def _why_no_store(args: argparse.Namespace) -> str:
    if args.dry_run:
        return "a --dry-run learns in memory only"
    if args.no_store:
        return "drop --no-store"
    return "--backend fake learns in memory unless you name a --store"


def _no_store_line(args: argparse.Namespace, program: Program) -> str:
    if not program.mappings:
        return "  calibration: none to keep (the program has no MAPPING; no store was made)"
    why = "--dry-run" if args.dry_run else "--no-store" if args.no_store else "--backend fake; --store FILE keeps it"
    return f"  calibration: in memory only ({why})"


def _store_line(store: Store, before: int) -> str:
    where = f"  calibration store: {store.path}"
    return f"{where} (continued after execution {before})" if before else f"{where} (new calibration)"


def _write_report(data: dict[str, Any] | None, path: str) -> None:
    from rplang.report import write_json

    assert data is not None
    try:
        write_json(data, path)
    except OSError as error:
        raise UsageError(f"cannot write the report to '{path}': {error.strerror or error}") from None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``rp`` and ``python -m rplang``; returns the exit code.

    A reader that goes away (``rp check bad.rp | head -1``) loses the rest of the output, but the exit
    status stays the command's own (:mod:`rplang.streams`).
    """
    with reader_may_go():
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    try:
        words = sys.argv[1:] if argv is None else argv
        args, extra = _parser(_command_of(words)).parse_known_args(words)
        if extra:  # argparse's own message sends to 'rp --help', which does not list a subcommand's options
            raise UsageError(f"unrecognized arguments: {' '.join(extra)} (see '{_help_of(args)} --help')")
        if args.command in _SUBCOMMANDS:
            return _SUBCOMMANDS[args.command].run(args)
        _parser().print_help()
        return EX_OK
    except RpError as error:
        _report(error, {})
        return error.exit_code
    except KeyboardInterrupt:
        print("rp: interrupted", file=sys.stderr)
        return EX_INTERRUPTED
    except Exception:  # a bug in rp itself, not in the user's program
        import traceback

        traceback.print_exc()
        print("rp: internal error (a bug in rp, not in your program): please report it", file=sys.stderr)
        return EX_SOFTWARE


def _sweep(args: argparse.Namespace) -> int:
    from rplang.sweep.command import command

    return command(args)


def _view(args: argparse.Namespace) -> int:
    from rplang.view import scene_for, write

    print(write(scene_for(args.file, args.cell, args.execution, args.seed), args.output, args.zoom))
    return EX_OK


#: The subcommands, in the order ``rp --help`` lists them.
_SUBCOMMANDS: dict[str, _Subcommand] = {
    "check": _Subcommand(
        "check programs without running them",
        "Parse and check programs; report every error at once. Exit 0 if all are fine, 65 otherwise.",
        _check_arguments,
        _check,
    ),
    "run": _Subcommand(
        "run a program", "Run a program's entry PROGRAM N times (executions) on a backend.", _run_arguments, _run
    ),
    "debug": _Subcommand(
        "run a program under the debugger (docs/debugging.md)",
        "Run a program as rp run does, stopping at breakpoints to step and look at variables, poses and mappings; "
        "--dap serves VS Code's Debug Adapter Protocol on stdio instead.",
        _debug_arguments,
        _debug,
    ),
    "plot": _Subcommand(
        "plot a report",
        "Write PNG plots of a run's report (rp run --report FILE.json): estimates, hits, cycle times.",
        _plot_arguments,
        _plot_command,
    ),
    "calib": _Subcommand(
        "look at and manage a calibration store",
        "TARGET is a program (its store <program>.calib.sqlite beside it) or a store file.",
        _calib_arguments,
        _calib,
    ),
    "fmt": _Subcommand("format programs in place (docs/editor.md)", None, _fmt_arguments, _editor),
    "lsp": _Subcommand("the language server for editors, on stdio (docs/editor.md)", None, _no_arguments, _editor),
    "sweep": _Subcommand(
        "run a program over seeds and parameters, on all cores or a Dask cluster",
        "Run a program's N executions for every (seed, point) of a grid (docs/sweeps.md).",
        _sweep_arguments,
        _sweep,
    ),
    "view": _Subcommand(
        "draw the cell: solids, beams, frames, the tool's path (docs/cell.md)", None, _view_arguments, _view
    ),
}
#: Their names.
COMMANDS = tuple(_SUBCOMMANDS)


def entry() -> NoReturn:
    sys.exit(main())
