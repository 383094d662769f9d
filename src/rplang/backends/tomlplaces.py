"""Where each key and value of a TOML document is written: positions for the messages about them.

``tomllib`` gives values, not positions, and its values are what the loaders validate; a message about one
(``sensors.Sensor1.noise: expected a number in volts``) should point where it is written, as the program's
errors do. :class:`Places` scans a document (most often one ``tomllib`` has accepted; any text, see below) — it
checks nothing, only follows the grammar far enough to know where each key path begins and ends — and keeps, per
path (``("sensors", "Sensor1", "spike_size", 1)``: a list entry by its index):

* ``keys``: the key as written (the last part of a dotted key: ``x`` of ``offsets.x = …``), and
  ``whole_keys`` the whole dotted key (``offsets.x``: a sweep's key path, wrong in any part);
* ``values``: the value, a multi-line list or string whole;
* ``tables``: what opened a table — its ``[header]``, ``[[header]]``, the dotted key part or the inline
  table ``{…}`` — where a missing key of it is reported.

The scan ends on any text, TOML or not, and raises nothing: each step moves on by at least one character
or stops at the end of the text (which ends whatever is open: a string, a list, an inline table), and a
nesting deeper than Python's stack keeps the places found before it. A text ``tomllib`` refused is
scanned too: :func:`~rplang.backends.tomlfile._last_key` scans the text before the place ``tomllib``
stopped at. That prefix does not cut a string open (``tomllib`` reports a key or table set twice after it
has read the whole key and value), but the scan does not rest on it.

It runs only when a message is made, never on a file that loads: its cost is not on any run's path (a
sweep's plan scans its grid file once, so that a point's wrong value, found by a worker that has no grid
file, can point where it is written).
:func:`locate` follows a file's ``cell.base`` chain, so a key a cell inherits is found in the file it is
written in.
"""

from __future__ import annotations

import bisect
import contextlib
import re
import tomllib
from pathlib import Path

from rplang.errors import Span

#: A key path as the scan keeps it: table and key names, and a list entry by its index.
KeyPath = tuple[str | int, ...]

_BARE = re.compile(r"[A-Za-z0-9_-]+")
_BLANK = " \t"
_ATOM_END = ",]}#\n"
_QUOTES = ('"', "'")  # a tuple: "" (the end of the text) is in no tuple of characters, as it is in any str


def _key_name(written: str) -> str:
    """A quoted key's name: as tomllib reads it, or the text between its quotes if tomllib cannot (a key that is
    not TOML, ``"a\\q"``, or one the end of the text cut open)."""
    try:
        name = tomllib.loads(f"k = {written}")["k"]
    except tomllib.TOMLDecodeError:
        name = None
    return name if isinstance(name, str) else written.strip(written[:1])


class Places:
    """Positions of the keys, values and tables of one TOML text (any text, given ``data``: see the module's
    docstring; without it the text is read by ``tomllib`` first, which refuses one that is not TOML)."""

    def __init__(self, text: str, file: str, data: dict[str, object] | None = None) -> None:
        self.text, self.file = text, file
        self.data = data if data is not None else tomllib.loads(text)  # its values, as tomllib read them
        self.keys: dict[KeyPath, Span] = {}
        self.whole_keys: dict[KeyPath, Span] = {}
        self.values: dict[KeyPath, Span] = {}
        self.tables: dict[KeyPath, Span] = {}
        self._starts = [0] + [m.end() for m in re.finditer("\n", text)]
        self._at = 0
        self._arrays: dict[KeyPath, int] = {}
        with contextlib.suppress(RecursionError):  # lists or tables nested deeper than the stack: the places so far
            self._document()

    def where(self, dotted: str, index: int | None = None, at: str = "value") -> Span | None:
        """The value (``at`` "key": the whole key first) whose path, its names joined by dots, is ``dotted``, else the
        table it names: a key as a flattened table names it (``grid.mapping.*.ESTIMATOR`` is the quoted key
        ``"mapping.*.ESTIMATOR"`` of ``[grid]``, or that key nested); ``index`` picks an entry of a list there."""
        order = (self.whole_keys, self.values, self.tables) if at == "key" else (self.values, self.keys, self.tables)
        for found in order:
            for path, span in found.items():
                if all(isinstance(part, str) for part in path) and ".".join(path) == dotted:  # type: ignore[arg-type]
                    entry = self.values.get((*path, index)) if index is not None else None
                    return entry or span
        return None

    def span(self, start: int, end: int) -> Span:
        line = bisect.bisect_right(self._starts, start)
        end_line = bisect.bisect_right(self._starts, max(start, end - 1))
        end_column = max(start, end - 1) - self._starts[end_line - 1] + 2
        return Span(self.file, line, start - self._starts[line - 1] + 1, end_line, end_column)

    # ---- the grammar, as far as positions need it ---------------------------------------------------

    def _char(self) -> str:
        """The character the scan is at; "" at the end of the text."""
        return self.text[self._at] if self._at < len(self.text) else ""

    def _step(self, count: int = 1) -> None:
        """Step over ``count`` characters, not past the end of the text."""
        self._at = min(self._at + count, len(self.text))

    def _document(self) -> None:
        table: KeyPath = ()
        while self._skip(newlines=True) < len(self.text):
            if self.text.startswith("[[", self._at):
                table = self._header(2)
            elif self._char() == "[":
                table = self._header(1)
            else:
                self._keyval(table)

    def _header(self, brackets: int) -> KeyPath:
        start = self._at
        self._step(brackets)
        parts = self._key(())
        self._skip()
        self._step(brackets)
        path = parts[-1][0]
        header = self.span(start, self._at)
        for above, _ in parts[:-1]:  # [sensors.Sensor1] opens sensors too, if nothing did before
            self.tables.setdefault(above, header)
        if brackets == 2:  # an array of tables: each [[header]] opens its next entry
            self.tables.setdefault(path, header)
            path = (*path, self._arrays.get(path, 0))
            self._arrays[path[:-1]] = path[-1] + 1  # type: ignore[operator]
        self.tables.setdefault(path, header)
        return path

    def _key(self, prefix: KeyPath) -> list[tuple[KeyPath, Span]]:
        """A dotted key after ``prefix``: each part's full path and span (a part before the last opens a table)."""
        parts: list[tuple[KeyPath, Span]] = []
        path = prefix
        while True:
            self._skip()
            start = self._at
            if self._char() in _QUOTES:
                name = _key_name(self._string())
            else:
                match = _BARE.match(self.text, self._at)
                if match:
                    name, self._at = match.group(), match.end()
                else:
                    name = ""
                    self._step()
            path = (*path, name)
            parts.append((path, self.span(start, self._at)))
            self._skip()
            if not self.text.startswith(".", self._at):
                return parts
            self._step()

    def _keyval(self, table: KeyPath) -> None:
        parts = self._key(table)
        for path, span in parts[:-1]:
            self.tables.setdefault(path, span)
        path, span = parts[-1]
        self.keys[path] = span
        first = parts[0][1]
        self.whole_keys[path] = Span(self.file, first.line, first.column, span.end_line, span.end_column)
        self._skip()
        self._step()  # "="
        self._value(path)

    def _value(self, path: KeyPath) -> None:
        self._skip()
        start = self._at
        char = self._char()
        if char == "{":
            self._step()
            while self._skip() < len(self.text) and self._char() != "}":
                if self._char() == ",":
                    self._step()
                else:
                    self._keyval(path)
            self._step()
        elif char == "[":
            self._step()
            index = 0
            while self._skip(newlines=True) < len(self.text) and self._char() != "]":
                if self._char() == ",":
                    self._step()
                else:
                    self._value((*path, index))
                    index += 1
            self._step()
        elif char in _QUOTES:
            self._string()
        else:
            end = self._at
            while end < len(self.text) and self.text[end] not in _ATOM_END:
                end += 1
            # Not TOML (``[}``, ``a = ,``): no value is written here; step over the character, so that a list
            # goes on to its next entry rather than scan this place again.
            self._at = end
            if end == start:
                self._step()
            while self._at > start and self.text[self._at - 1] in _BLANK + "\r":
                self._at -= 1
        self.values[path] = self.span(start, self._at)
        if char == "{":
            self.tables.setdefault(path, self.values[path])

    def _string(self) -> str:
        """Step over a string of any of TOML's four kinds; its text as written."""
        start, text = self._at, self.text
        quote = text[start]
        delimiter = quote * 3 if text.startswith(quote * 3, start) else quote
        at = start + len(delimiter)
        while at < len(text) and not text.startswith(delimiter, at):  # unterminated: the text's end ends it
            at += 2 if quote == '"' and text[at] == "\\" else 1
        at = min(at + len(delimiter), len(text))
        while len(delimiter) == 3 and text.startswith(quote, at):  # """a""""": up to two quotes end the text
            at += 1
        self._at = at
        return text[start:at]

    def _skip(self, *, newlines: bool = False) -> int:
        """Step over blanks and a comment (and line breaks, if ``newlines``); the position reached."""
        text = self.text
        while self._at < len(text):
            char = text[self._at]
            if char in _BLANK or (newlines and char in "\r\n"):
                self._at += 1
            elif char == "#":
                end = text.find("\n", self._at)
                self._at = len(text) if end < 0 else end
            else:
                break
        return self._at


# ---- finding a key path in a file and the files it is based on -----------------------------------------

_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def parse_path(path: str) -> KeyPath:
    """``sensors.Sensor1.spike_size[1]`` as ``("sensors", "Sensor1", "spike_size", 1)``."""
    return tuple(int(m.group(2)) if m.group(2) is not None else m.group(1) for m in _PART.finditer(path))


def places(file: str, text: str | None = None) -> Places | None:
    """The places of ``file`` (of ``text``, if given, as ``file``'s); None if it cannot be read or parsed."""
    try:
        source = Path(file).read_text(encoding="utf-8") if text is None else text
        return Places(source, file, tomllib.loads(source))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return None


def _chain(file: str, text: str | None) -> list[Places]:
    """``file``'s places, then those of the file its ``cell.base`` names, and so on (each once)."""
    found: list[Places] = []
    seen: set[Path] = set()
    current: str | None = file
    while current is not None and Path(current).resolve() not in seen:
        seen.add(Path(current).resolve())
        place = places(current, text if not found else None)
        if place is None:
            break
        found.append(place)
        meta = place.data.get("cell")
        base = meta.get("base") if isinstance(meta, dict) else None
        current = str(Path(current).parent / base) if isinstance(base, str) else None
    return found


def locate(file: str, path: str, at: str | tuple[str, ...] = "value", text: str | None = None) -> Span | None:
    """Where the message about ``path`` of ``file`` points: ``at`` is "value" (the value, else the key or the
    table it names), "key" (the key as written) or "table" (the header of the table ``path`` is missing
    from), or several of them, tried in turn. The first file of the ``cell.base`` chain that writes it; None
    where none does. The files are read and scanned once, whatever ``at``."""
    wanted = parse_path(path)
    chain = _chain(file, text)
    for kind in (at,) if isinstance(at, str) else at:
        for place in chain:
            if kind == "table":  # the table a key is missing from (a top-level table has no header to point at)
                order, here = ([place.tables, place.values] if len(wanted) > 1 else []), wanted[:-1]
            elif kind == "key":
                order, here = [place.keys, place.values, place.tables], wanted
            else:
                order, here = [place.values, place.keys, place.tables], wanted
            for where in order:
                if here in where:
                    return where[here]
    return None
