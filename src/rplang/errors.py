"""Positions and the error tree.

Every error that a user can cause is an :class:`RpError`. It knows its exit
code and, where the mistake has a place in a file, its :class:`Span`. Errors
never hold a copy of the source: the CLI attaches the text when it formats
the message (:func:`format_diagnostic`), so the same error object serves the
command line, the pytest plugin and the Python API.

Exit codes follow the BSD ``sysexits`` convention the jlox test suite uses:
64 usage, 65 bad program or configuration, 70 runtime failure; 130 (the
shell's code for Ctrl-C) when a run was interrupted. A file the command line
names that does not exist, or is a directory, is a wrong command line
(:class:`NoSuchFile`, :class:`NotAFile`, 64), whatever it is; one a file
names (an IMPORT, a cell's base) is that file's mistake (65, at its place).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

from rplang.messages import counted
from rplang.records import record

EX_OK = 0
EX_USAGE = 64
EX_DATAERR = 65
EX_SOFTWARE = 70
EX_INTERRUPTED = 130  # 128 + SIGINT, as a shell reports a command ended by Ctrl-C


@record(slots=True)
class Span:
    """A region of a source file: 1-based lines and columns, end exclusive."""

    file: str
    line: int
    column: int
    end_line: int
    end_column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@record(slots=True)
class CallSite:
    """Where a routine was called from: the call's span and the routine the call is in."""

    span: Span
    caller: str

    def __str__(self) -> str:
        return f"called from {self.span} in {self.caller}"


#: Call sites shown under a runtime error; a deeper chain (runaway recursion) shows its ends.
MAX_SHOWN_CALLS = 12


class RpError(Exception):
    """Base of every error a user can cause; shows itself, knows its exit code.

    ``calls`` is the chain of calls that led to a runtime error inside a routine, innermost first;
    ``notes`` are lines of context the caller adds (which cell a program was checked against).
    """

    exit_code = EX_SOFTWARE
    kind = "error"
    calls: tuple[CallSite, ...] = ()
    notes: tuple[str, ...] = ()

    def __init__(self, message: str, span: Span | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.span = span

    def __str__(self) -> str:
        return f"{self.span}: {self.message}" if self.span else self.message

    def diagnostics(self) -> Sequence[RpError]:
        """The individual messages this error stands for (one, or many)."""
        return (self,)


class UsageError(RpError):
    """The command line was wrong (exit 64)."""

    exit_code = EX_USAGE


class NoSuchFile(UsageError):
    """An input file named on the command line does not exist (exit 64): a program, a cell file, a grid, a robot
    file or a report alike; ``what`` says which where the command does not make it plain (``the cell file``)."""

    why = "no such file"

    def __init__(self, path: str | Path, what: str = "") -> None:
        super().__init__(f"cannot read {f'the {what} ' if what else ''}'{path}': {self.why}")
        self.path = str(path)


class NotAFile(NoSuchFile):
    """An input file named on the command line is a directory: no file there either (exit 64)."""

    why = "a directory, not a file"


def named_file(path: str | Path, what: str = "") -> Path:
    """``path`` as a :class:`~pathlib.Path`; an empty name is no file, :class:`NoSuchFile` (pathlib reads it as
    the folder '.', which a program, a cell file or a store would then be looked for in, or beside).
    ``what`` is as :class:`NoSuchFile` takes it."""
    if not str(path):
        raise NoSuchFile(path, what)
    return Path(path)


def read_input(path: str | Path, what: str = "") -> bytes:
    """The bytes of an input file the command line names: a missing one is :class:`NoSuchFile`, a directory
    :class:`NotAFile` (both exit 64, one wording for every kind of file); any other ``OSError`` is the caller's
    to word (a file there but unreadable is the file's mistake, not the command line's). An empty name is no
    file (:func:`named_file`)."""
    file = named_file(path, what)
    try:
        return file.read_bytes()
    except FileNotFoundError:
        raise NoSuchFile(path, what) from None
    except IsADirectoryError:
        raise NotAFile(path, what) from None


class NoSuchEntry(UsageError):
    """``--entry NAME`` names no PROGRAM of the file (exit 64): a mistake of the command line, as a ``--cell``
    that does not exist is, not of the program (the file is fine; its other errors are reported beside it)."""


class ProgramIsADirectory(UsageError):
    """A directory given where a program belongs (exit 64), ``rp run .`` or ``rp view /`` alike."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(f"'{path}' is a directory; give a .rp file")


class ProgramError(RpError):
    """The program text is wrong: syntax or static check (exit 65)."""

    exit_code = EX_DATAERR


class RpSyntaxError(ProgramError):
    """The program does not parse."""


class CheckError(ProgramError):
    """A static check failed before anything moved."""


class NameNotFound(CheckError):
    """A name is neither declared nor offered by the backend (a sensor, an action, a taught pose).

    Whether it is a mistake depends on the cell checked against: the CLI adds a note saying which.
    """


class NoProgram(CheckError):
    """The file declares no PROGRAM: a library. ``rp check`` checks it and says so; only running it is wrong."""


class ConfigError(RpError):
    """A configuration (cell file, store, backend option) is wrong (exit 65)."""

    exit_code = EX_DATAERR


#: The kinds of runtime error a program can name in ``TRY … ON ERROR KIND``, and what each stands for.
ERROR_KINDS: dict[str, str] = {
    "SENSOR": "a sensor gave no valid reading (a fault)",
    "ACTION": "an action of the cell failed (a grasp that found nothing to hold)",
    "MOTION": "the cell refused a motion (outside the workspace, a collision): the robot did not move",
    "CALIBRATION": "a calibration call failed (no reference, a correction out of range): no tuple was added",
    "USER": "the program's own RAISE",
    "RUNTIME": "any other runtime error of the program (division by zero, a list index out of range)",
}


class RpRuntimeError(RpError):
    """The program failed while it ran (exit 70); the robot has been stopped.

    ``error_kind`` is one of :data:`ERROR_KINDS`: what ``TRY … ON ERROR KIND`` matches.
    """

    exit_code = EX_SOFTWARE
    error_kind = "RUNTIME"

    def __init__(self, message: str, span: Span | None = None, error_kind: str | None = None) -> None:
        super().__init__(message, span)
        if error_kind is not None:
            self.error_kind = error_kind


class LimitReached(RpRuntimeError):
    """A safety limit of the run (steps, call depth, string budget): no TRY handles it."""


def too_deep(file: str) -> ProgramError:
    """The error of a program nested too deeply to parse or check (Python's recursion limit reached): the one
    message the API, ``rp check`` and the editor give."""
    return ProgramError("the program is nested too deeply to check", Span(file, 1, 1, 1, 2))


class ErrorList(ProgramError):
    """Several errors found at once (the checker reports all of them), in the order a user reads them.

    One rule: the files in the order their errors are given, each file's errors by line and column; an error
    with no place (the command line's, ``--entry``) first. The files come in the order they were read, so
    ``errors`` lists them so: a cell file that does not read before the program checked against it, a library
    before the program that IMPORTs it (the checker orders them so). Within a file the order found
    would follow the checker's passes (declarations, then constants, then routines), not the text.
    """

    def __init__(self, errors: Iterable[RpError]) -> None:
        given = list(errors)
        files: dict[str, int] = {}
        for error in given:
            if error.span is not None:
                files.setdefault(error.span.file, len(files))
        self.errors = sorted(
            given, key=lambda e: (files[e.span.file], e.span.line, e.span.column) if e.span else (-1, 0, 0)
        )
        super().__init__(f"{counted(len(self.errors), 'error')} found")
        if any(e.exit_code != EX_DATAERR for e in self.errors):
            self.exit_code = max(e.exit_code for e in self.errors)

    def __str__(self) -> str:  # each error on its own line, so that str() and a test failure show them all
        return "\n".join([self.message + ":", *(f"  {e}" for e in self.errors)])

    def diagnostics(self) -> Sequence[RpError]:
        return self.errors


#: A shown source line longer than this is cut to a window around the caret.
MAX_SHOWN_LINE = 160
#: A shown line keeps one character per column, and none that a terminal obeys: a tab is a space, any other
#: control character (a binary file's NUL, an escape sequence) the replacement character U+FFFD.
_SHOWN = {c: "\ufffd" for c in (*range(0x20), *range(0x7F, 0xA0))} | {0x09: " "}


class SourceLines:
    """A source split into lines once, so that formatting many errors costs one pass."""

    def __init__(self, source: str) -> None:
        # Lines end at "\n" only, as lark counts them: str.splitlines would also end one at a form feed
        # (whitespace in a program) or a U+2028 in a comment, and show the wrong line under a caret.
        self.lines = source.split("\n")
        if self.lines[-1] == "":
            self.lines.pop()

    def line(self, number: int) -> str | None:
        """Line ``number`` (1-based, without its line break), or ``None`` outside the file."""
        return self.lines[number - 1].removesuffix("\r") if 1 <= number <= len(self.lines) else None


def format_diagnostic(error: RpError, source: str | SourceLines | None = None) -> str:
    """Format one error like a compiler: location, message, line and caret.

    ``source`` is the whole text of ``error.span.file`` (or its
    :class:`SourceLines`, when many errors of one file are formatted); without
    it only the first line is produced. A line longer than
    :data:`MAX_SHOWN_LINE` is shown as a window around the caret. A runtime
    error inside a routine ends with its call chain, one ``called from
    FILE:LINE:COL in NAME`` line per call, innermost first.
    """
    tail = [*_call_lines(error.calls), *(f"note: {note}" for note in error.notes)]
    return _diagnostic(error, source) + "".join(f"\n  {line}" for line in tail)


def _call_lines(calls: Sequence[CallSite]) -> list[str]:
    if len(calls) <= MAX_SHOWN_CALLS:
        return [str(c) for c in calls]
    half = MAX_SHOWN_CALLS // 2
    hidden = len(calls) - 2 * half
    return [*map(str, calls[:half]), f"… {counted(hidden, 'more call')}", *map(str, calls[-half:])]


def _diagnostic(error: RpError, source: str | SourceLines | None) -> str:
    span = error.span
    head = f"{span}: {error.kind}: {error.message}" if span else f"rp: {error.kind}: {error.message}"
    if span is None or source is None:
        return head
    lines = SourceLines(source) if isinstance(source, str) else source
    found = lines.line(span.line)
    if found is None:
        return head
    text = found.translate(_SHOWN)
    number = str(span.line)
    gutter = " " * len(number)
    if span.end_line == span.line and span.end_column > span.column:
        width = span.end_column - span.column
    else:
        width = max(1, len(text) - span.column + 1) if span.end_line > span.line else 1
    width = max(1, min(width, max(1, len(text) - span.column + 1)))
    text, column, width = _window(text, span.column, width)
    caret = " " * (column - 1) + "^" * width
    return f"{head}\n {number} | {text}\n {gutter} | {caret}"


def _window(text: str, column: int, width: int) -> tuple[str, int, int]:
    """A long line cut around the caret, with "…" where it was cut; the caret's new column and width."""
    if len(text) <= MAX_SHOWN_LINE:
        return text, column, width
    width = min(width, MAX_SHOWN_LINE // 2)
    start = max(0, min(column - 1 - MAX_SHOWN_LINE // 3, len(text) - MAX_SHOWN_LINE))
    end = start + MAX_SHOWN_LINE
    head, tail = ("…" if start > 0 else ""), ("…" if end < len(text) else "")
    return head + text[start:end] + tail, column - start + len(head), width


def format_error(error: RpError, sources: dict[str, str] | None = None, limit: int | None = None) -> str:
    """Every diagnostic of ``error`` (the first ``limit`` of them), formatted with its line and caret.

    ``sources`` maps file names to their text; a file not in it (a cell file,
    a routine in another file) is read now, and remembered there. Each file
    is split into lines once. Past ``limit`` diagnostics, one line says how
    many more there are.
    """
    known = sources if sources is not None else {}
    indexed: dict[str, SourceLines | None] = {}
    items = error.diagnostics()
    shown = items if limit is None else items[:limit]
    parts = []
    for item in shown:
        lines = None
        if item.span is not None:
            file = item.span.file
            if file not in indexed:
                text = _source(file, known)
                indexed[file] = SourceLines(text) if text is not None else None
            lines = indexed[file]
        parts.append(format_diagnostic(item, lines))
    if len(items) > len(shown):
        parts.append(f"… and {len(items) - len(shown):,} more")
    return "\n".join(parts)


def _source(file: str, sources: dict[str, str]) -> str | None:
    if file not in sources:
        try:
            # A file that is not UTF-8 is shown all the same, its bad bytes as U+FFFD: one stands under the caret
            # of rplang.source's error, at the column it counts.
            sources[file] = Path(file).read_text(encoding="utf-8", errors="replace")
        except OSError:
            return None
    return sources[file]
