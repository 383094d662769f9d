"""Typed reading of the project's TOML files (cell files, robot files), and the workspace both declare.

:class:`Reader` gives typed access to parsed TOML with every failure one
:class:`~rplang.errors.ConfigError` naming the file, the key path and what
was expected; unknown keys are errors, not ignored. :func:`read_text` and
:func:`parse_toml` read a file and parse it with positions on syntax
errors. :class:`Workspace` is where the tool may go: the simulator and a
real robot check every target against it the same way.
"""

from __future__ import annotations

import math
import re
import tomllib
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from rplang.backends.base import BackendError
from rplang.backends.tomlplaces import Places, locate
from rplang.errors import ConfigError, Span, UsageError
from rplang.geometry import MAX_ANGLE_DEG, AngleError, Pose
from rplang.source import read_text as read_input_text

T = TypeVar("T")
Interval = tuple[float, float]
Vector = tuple[float, float, float]

#: No number in a cell or robot file is larger than this in magnitude, and no positive one (a speed, a time constant)
#: smaller: within these bounds the simulator's clock, voltages and counts stay finite.
LARGEST = 1e9
SMALLEST_POSITIVE = 1e-9


class FileKeyError(ConfigError):
    """A key or value of a TOML file is wrong: ``key`` is its path, ``detail`` what is wrong.

    With a span (where the file writes it) it reads ``FILE:LINE:COL: error: KEY: DETAIL`` under the CLI;
    without one (tables made in code, a file gone, a value a sweep set) ``FILE: KEY: DETAIL``.
    """

    def __init__(self, key: str, detail: str, file: str, span: Span | None = None) -> None:
        super().__init__(f"{key}: {detail}" if span else f"{file}: {key}: {detail}", span)
        self.key, self.detail = key, detail


class UnknownKeyError(FileKeyError):
    """A key the file's schema does not have (a sweep tells it apart from a wrong value)."""


class MissingTablesError(FileKeyError):
    """Top-level tables a file lacks. They have no header to point at: the message says what to add (an
    example of each), and its span is the end of the file, where they go. ``key`` is the first of them."""

    def __init__(self, tables: Sequence[str], examples: Mapping[str, str], file: str, span: Span | None) -> None:
        shown = [f"[{t}]" for t in tables]
        named = shown[0] if len(shown) == 1 else f"{', '.join(shown[:-1])} and {shown[-1]}"
        them = "one" if len(shown) == 1 else "them"
        lines = [f"no {named} table{'s' if len(shown) > 1 else ''}: add {them} to the file, e.g.:"]
        for table in tables:
            example = examples[table]
            lines += [f"  [{table}]" if not example.startswith("[") else "", *(f"  {x}" for x in example.split("\n"))]
        message = "\n".join(line for line in lines if line)
        ConfigError.__init__(self, message if span else f"{file}: {message}", span)
        self.key, self.detail = tables[0], message


class Reader:
    """Typed access to TOML values; every failure names the file and key path, at its place in the file.

    ``text`` is the file's text when it was not read from ``file`` (:func:`parse_cell`); ``unplaced`` are key
    paths whose values did not come from the file (a sweep's settings): a message about one, or about a key
    inside one, is not pointed at the file's line for it.
    """

    def __init__(self, file: str, text: str | None = None, *, unplaced: Collection[str] = ()) -> None:
        self.file = file
        self.text = text
        self.unplaced = tuple(unplaced)

    def error(
        self, path: str, detail: str, *, at: str = "value", kind: type[FileKeyError] = FileKeyError
    ) -> FileKeyError:
        """The error about ``path``; ``at`` is where it points (see :func:`~rplang.backends.tomlplaces.locate`)."""
        placed = not any(path == p or path.startswith((f"{p}.", f"{p}[")) for p in self.unplaced)
        return kind(path, detail, self.file, locate(self.file, path, at, self.text) if placed else None)

    def missing(self, path: str, why: str = "required") -> FileKeyError:
        """``path`` is missing: the error points at the header of the table it is missing from."""
        return self.error(path, f"missing ({why})", at="table")

    def fail(self, path: str, expected: str, got: object = None, *, show: bool = True) -> FileKeyError:
        tail = f", got {show_value(got)}" if show else ""
        return self.error(path, f"expected {expected}{tail}")

    def table(
        self,
        node: object,
        path: str,
        required: tuple[str, ...],
        optional: tuple[str, ...] = (),
        examples: Mapping[str, str] | None = None,
    ) -> dict[str, Any]:
        """``node`` as a table of these keys. ``examples``: per required top-level table, a few TOML lines of it
        that a message about its absence shows (after its header; one that starts with a header has its own)."""
        if not isinstance(node, dict):
            raise self.fail(path or "the file", "a table", node)
        unknown = [k for k in node if k not in required and k not in optional]
        if unknown:
            known = ", ".join((*required, *optional))
            detail = f"unknown key (known here: {known}){other_file(unknown[0]) if not path else ''}"
            raise self.error(join_path(path, unknown[0]), detail, at="key", kind=UnknownKeyError)
        missing = [k for k in required if k not in node]
        if missing and not path and examples is not None:  # all at once: an empty file learns what it needs
            raise MissingTablesError(missing, examples, self.file, self._end())
        if missing:
            raise self.missing(join_path(path, missing[0]))
        return node

    def _end(self) -> Span | None:
        """The line after the file's last (where a table is added); None if the file cannot be read."""
        try:
            text = self.text if self.text is not None else Path(self.file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            return None
        line = text.count("\n") + (1 if text and not text.endswith("\n") else 0) + 1
        return Span(self.file, line, 1, line, 2)

    def number(
        self, node: object, path: str, unit: str, *, positive: bool = False, minimum: float | None = None
    ) -> float:
        what = f"a {'positive ' if positive else ''}number in {unit}" if unit else "a number"
        if isinstance(node, bool) or not isinstance(node, int | float):
            raise self.fail(path, what, node)
        if not abs(node) <= LARGEST:  # NaN, inf, and an int of 400 digits (which float() could not convert)
            raise self.fail(path, f"{what} of at most {LARGEST:g} in magnitude", node)
        if positive and node <= 0:  # "a positive number of at least 1e-09, got -250" said the bound first
            raise self.fail(path, what, node)
        if positive and node < SMALLEST_POSITIVE:
            raise self.fail(path, f"{what} of at least {SMALLEST_POSITIVE:g}", node)
        if minimum is not None and node < minimum:
            raise self.fail(path, f"{what} of at least {minimum:g}", node)
        return float(node)

    def integer(self, node: object, path: str, low: int, high: int) -> int:
        if isinstance(node, bool) or not isinstance(node, int) or not low <= node <= high:
            raise self.fail(path, f"a whole number from {low} to {high}", node)
        return node

    def string(self, node: object, path: str, choices: tuple[str, ...] | None = None) -> str:
        if not isinstance(node, str) or (choices is not None and node not in choices):
            raise self.fail(path, "one of " + ", ".join(f'"{c}"' for c in choices) if choices else "a string", node)
        return node

    def interval(self, node: object, path: str, unit: str, *, ordered: bool = True) -> Interval:
        what = f"[low, high] in {unit}" if ordered else f"[a, b] in {unit}"
        if not isinstance(node, list) or len(node) != 2:
            raise self.fail(path, what, node)
        low, high = (self.number(v, f"{path}[{i}]", unit) for i, v in enumerate(node))
        if ordered and not low < high:
            raise self.fail(path, f"{what} with low < high", node)
        return (low, high)

    def vector(self, node: object, path: str, unit: str) -> Vector:
        if not isinstance(node, list) or len(node) != 3:
            raise self.fail(path, f"[x, y, z] in {unit}", node)
        x, y, z = (self.number(v, f"{path}[{i}]", unit) for i, v in enumerate(node))
        return (x, y, z)

    def pose(self, node: object, path: str) -> Pose:
        t = self.table(node, path, (), ("x", "y", "z", "a", "b", "c"))
        values = {k: self.number(v, join_path(path, k), "mm" if k in "xyz" else "degrees") for k, v in t.items()}
        try:
            return Pose(**values)
        except AngleError as error:  # the pose normalises its angles, and refuses one beyond the bound
            key = join_path(path, error.component)
            raise self.fail(key, f"an angle within ±{MAX_ANGLE_DEG:,.0f} degrees", values[error.component]) from None

    def each(self, node: object, path: str, read: Callable[[str, Any, str], T]) -> dict[str, T]:
        t = self.table(node, path, (), tuple(node) if isinstance(node, dict) else ())
        return {name: read(name, value, join_path(path, name)) for name, value in t.items()}


_CELL = "; it is a cell file's table: is this a cell file? (--cell takes one)"
_ROBOT = "; it is a robot file's table: is this a robot file? (--robot takes one, with --backend ur)"
_GRID = "; it is a sweep grid's: is this a grid file? (rp sweep --grid takes one)"
#: A sweep grid file's top-level keys and tables (rplang.sweep.grid reads them).
GRID_KEYS = ("executions", "seeds", "seed", "block", "grid", "sample", "configurations")
#: Top-level tables and keys of one kind of the project's files only: given to another, the message says which.
_ONLY_IN = {
    **dict.fromkeys(("cell", "motion", "objects", "conveyor", "supports"), _CELL),
    "limits": _ROBOT,
    **dict.fromkeys(GRID_KEYS, _GRID),
}


def other_file(key: str) -> str:
    """For an unknown top-level ``key``: the kind of file it belongs to, as a message's tail (else "")."""
    return _ONLY_IN.get(key, "")


def join_path(path: str, key: str) -> str:
    """``path.key`` (or ``key`` at the top)."""
    return f"{path}.{key}" if path else key


def show_value(value: object) -> str:
    """A TOML value as a message shows it: strings quoted, tables and lists by their shape."""
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list) and len(value) <= 4 and all(_plain_number(v) for v in value):
        return f"[{', '.join(show_value(v) for v in value)}]"  # [0, 0] where [low, high] needs low < high
    if isinstance(value, list):
        return f"a list of {len(value)}"
    if isinstance(value, int) and abs(value) > LARGEST:
        return f"a whole number of {len(str(abs(value)))} digits"
    return str(value)


def _plain_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and abs(value) <= LARGEST


TOML_POSITION = re.compile(r"\(at line (\d+), column (\d+)\)")


def key_span(file: str, table: str, key: str) -> Span | None:
    """Where ``key`` of ``[table]`` is set in ``file`` or a file it is based on (else the table's header), for a
    message; None if the files cannot be read or hold neither (the tables were made, not read)."""
    return locate(file, join_path(table, key), ("key", "table"))


def read_text(path: str | Path, what: str) -> str:
    """The text of ``path``; a missing file or a directory is a usage error (:class:`NoSuchFile`, :class:`NotAFile`:
    the command line named it), an unreadable file a :class:`ConfigError` naming ``what`` it is, and one that is
    not UTF-8 a ConfigError at its first bad byte (as a program's is)."""
    if str(path).endswith(".rp"):  # "not valid TOML: Invalid statement" under its first comment
        raise UsageError(f"'{path}' is a program, not a {what}: give the {what} (a .toml file)")
    return read_input_text(path, what)


def parse_toml(text: str, file: str) -> dict[str, Any]:
    """The TOML document ``text``; a syntax error is a :class:`ConfigError` at its line and column in ``file``, and
    so is a document nested too deeply for ``tomllib`` (Python's recursion limit: a list of lists 1,000 deep)."""
    try:
        return tomllib.loads(text)
    except RecursionError:
        raise ConfigError("the file is nested too deeply to read", Span(file, 1, 1, 1, 2)) from None
    except tomllib.TOMLDecodeError as error:
        message = str(error)
        where = TOML_POSITION.search(message)
        if where:
            line, column = int(where.group(1)), int(where.group(2))
            message = message[: where.start()].strip()
        else:  # "(at end of document)": a truncated file, or a mistake on a last line without a newline
            lines = text.split("\n")
            line, column = len(lines), len(lines[-1]) + 1
            message = message.replace("(at end of document)", "").strip()
        if message == "Cannot overwrite a value" or message.startswith(_SET_TWICE):
            raise _set_twice(text, line, column, file) from None
        if not where:
            message += " at the end of the file"
        raise ConfigError(f"not valid TOML: {message}", Span(file, line, column, line, column + 1)) from None


#: tomllib's words for a key or table set again (a key after its inline table, a table after a key into it, a key
#: twice in one inline table).
_SET_TWICE = (
    "Cannot declare",
    "Cannot mutate immutable namespace",
    "Cannot redefine namespace",
    "Duplicate inline table key",
)


def _set_twice(text: str, line: int, column: int, file: str) -> ConfigError:
    """A key or table set twice, at the key or the ``[header]`` that sets it again (tomllib points past its value or
    header): inside an inline table (``foo = { a = 1, a.b = 2 }``) at the inner key, not at ``foo``."""
    statement = _statement_span(text, line, file)
    if text.split("\n")[statement.line - 1][statement.column - 1] == "[":
        message = "this table is declared twice in the file (an earlier [header] or key names it too); merge them"
        return ConfigError(f"not valid TOML: {message}", statement)
    message = "this key is set twice in the file (TOML takes one value per key); keep one"
    return ConfigError(f"not valid TOML: {message}", _last_key(text, line, column, file) or statement)


def _last_key(text: str, line: int, column: int, file: str) -> Span | None:
    """The whole key of the last key/value pair before ``line:column``, where tomllib stopped: right after that
    pair's value, so the text before it is TOML as far as a scan of positions needs (:class:`Places`, which
    scans any text); None if it has no key."""
    lines = text.split("\n")
    stop = sum(len(each) + 1 for each in lines[: line - 1]) + column - 1
    keys = Places(text[:stop], file, {}).whole_keys.values()
    return max(keys, key=lambda span: (span.line, span.column), default=None)


def _statement_span(text: str, line: int, file: str) -> Span:
    """Where the key or ``[table]`` header of the statement tomllib stopped in at ``line`` is written: the
    statement starts on the last line before which the file parses (a value may run over several lines, and
    tomllib reports where it ends). Error path only: it parses the lines before, once per line back."""
    lines = text.split("\n")
    start = line
    while start > 1 and not _parses("\n".join(lines[: start - 1]) + "\n"):  # "\n": a CRLF line's "\r" ends
        start -= 1
    written = lines[start - 1]
    column = len(written) - len(written.lstrip()) + 1
    return Span(file, start, column, start, max(_key_end(written, column - 1) + 1, column + 1))


def _parses(text: str) -> bool:
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return False
    return True


def _key_end(line: str, at: int) -> int:
    """The index just past the key (before its ``=``, quoted parts skipped) or the ``[table]`` header that
    starts at ``line[at]``; the line's end if neither ends on it."""
    quote = ""
    for i in range(at, len(line)):
        char = line[i]
        if quote:
            if char == quote and not (quote == '"' and _escaped(line, i)):
                quote = ""
        elif char in "\"'":
            quote = char
        elif char == "=" and line[at] != "[":
            return len(line[:i].rstrip())
        elif char == "]" and line[at] == "[":
            return i + 2 if line[i + 1 : i + 2] == "]" and line[at + 1 : at + 2] == "[" else i + 1
    return len(line.rstrip())


def _escaped(line: str, i: int) -> bool:
    """True if the quote at ``line[i]`` follows an odd number of backslashes."""
    slashes = len(line[:i]) - len(line[:i].rstrip("\\"))
    return slashes % 2 == 1


@dataclass(frozen=True)  # a dataclass, not a record: its _limits is a field(init=False, compare=False)
class Workspace:
    """Where the tool may go: a box in mm, and A/B/C intervals in degrees (an interval may wrap past 180)."""

    x: Interval
    y: Interval
    z: Interval
    a: Interval = (-180.0, 180.0)
    b: Interval = (-180.0, 180.0)
    c: Interval = (-180.0, 180.0)

    def refuse(self, target: Pose, kind: str, robot: str) -> None:
        """Refuse a ``kind`` motion to a ``target`` that is not finite or lies outside: a BackendError whose
        message ends with what the ``robot`` did ("the robot has not moved"). The simulator and the UR
        backend check every target so, before it moves anything."""
        if self.holds(target):  # the plain comparisons first
            return
        if not all(math.isfinite(v) for v in target.values()):
            raise BackendError(f"the target pose {target} is not finite")
        why = self.violation(target)
        if why:
            raise BackendError(f"{kind} motion refused: {why}; {robot}")

    #: x0, x1, y0, y1, z0, z1 (mm), unbounded?, and per angle: whole turn?, start, span with its tolerance
    _limits: tuple[Any, ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # What holds compares, once (a plain attribute: a cached_property's is looked up the slow way): the
        # box, and each angle's start and span with its tolerance.
        # A box with finite bounds holds no infinite or NaN coordinate (the comparisons refuse them), so only
        # an unbounded one asks math.isfinite.
        # An angle whose interval is the whole turn holds every angle (the remainder is below 360°, at most 360.0
        # rounded up): asked first, so that a full turn (A's default) skips the remainder.
        turns = [(low, (high - low) + 1e-9) for low, high in (self.a, self.b, self.c)]
        unbounded = not all(math.isfinite(v) for v in (*self.x, *self.y, *self.z))
        angles = [v for low, span in turns for v in (span >= 360.0, low, span)]
        limits = (*self.x, *self.y, *self.z, unbounded, *angles)
        object.__setattr__(self, "_limits", limits)

    def holds(self, pose: Pose) -> bool:
        """True only if ``pose`` is finite and :meth:`violation` finds nothing (False: :meth:`refuse` says why).
        Every motion asks: a caller on the hot path asks this first and :meth:`refuse` only when it is False."""
        x0, x1, y0, y1, z0, z1, unbounded, a_all, a0, a_span, b_all, b0, b_span, c_all, c0, c_span = self._limits
        if not (x0 <= pose.x <= x1 and y0 <= pose.y <= y1 and z0 <= pose.z <= z1):
            return False
        if unbounded and not math.isfinite(pose.x + pose.y + pose.z):  # a pose's angles are finite
            return False
        held: bool = (
            (a_all or (pose.a - a0) % 360.0 <= a_span)
            and (b_all or (pose.b - b0) % 360.0 <= b_span)
            and (c_all or (pose.c - c0) % 360.0 <= c_span)
        )
        return held

    def violation(self, pose: Pose) -> str | None:
        """Why ``pose`` is outside, or None."""
        for name in ("x", "y", "z"):
            low, high = getattr(self, name)
            value = pose.component(name)
            if not low <= value <= high:
                return f"{name} = {value:.1f} mm is outside the workspace [{low:g}, {high:g}] mm"
        for name in ("a", "b", "c"):
            low, high = getattr(self, name)
            value = pose.component(name)
            if (value - low) % 360.0 > (high - low) + 1e-9:
                return f"{name} = {value:.1f}° is outside the workspace [{low:g}, {high:g}]°"
        return None


#: The ``[workspace]`` table a message shows when it is missing (a cell file's, a robot file's).
WORKSPACE_EXAMPLE = "x = [-100, 1200]   # mm\ny = [-800, 900]\nz = [120, 1000]"


def read_workspace(r: Reader, node: object) -> Workspace:
    """The ``[workspace]`` table: x, y, z intervals in mm (required), a, b, c in degrees (optional)."""
    t = r.table(node, "workspace", ("x", "y", "z"), ("a", "b", "c"))
    box = {k: r.interval(t[k], f"workspace.{k}", "mm") for k in ("x", "y", "z")}
    angles = {k: r.interval(t[k], f"workspace.{k}", "degrees") for k in ("a", "b", "c") if k in t}
    return Workspace(**box, **angles)
