"""What one ``.rp`` document defines and uses, for the editor's features.

:func:`analyse` runs exactly what ``rp check`` runs — the parser, the cell
beside the program, the checker — and keeps what the editor asks about: the
errors (all of them, as ``rp check`` words them), every definition and use
of a name with its span, and the cell's sensors, actions and taught poses.
It knows nothing of LSP (that is :mod:`rplang.lsp.server`'s), so it is
tested without a client.

A name resolves as the checker resolves it: a routine's parameters and the
names it assigns are its locals; then the file's CONST, POSE, MAPPING and
routines; then the built-ins and the cell's sensors, actions and taught poses.
"""

from __future__ import annotations

import contextlib
import re
import tomllib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from rplang import ast
from rplang.backends.base import Backend
from rplang.builtins import Builtin, registry
from rplang.checker import Program, check
from rplang.errors import ConfigError, ProgramError, RpError, Span, too_deep
from rplang.lexis import Token, tokenize
from rplang.modules import link
from rplang.parser import parse
from rplang.source import read_source
from rplang.walk import walk

#: Kinds of names the user declares (rename works on these only).
USER_KINDS = frozenset({"PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING", "PARAMETER", "VARIABLE"})


@dataclass(frozen=True, slots=True)
class Symbol:
    """A name and what it is.

    ``kind`` is a declaration keyword, PARAMETER, VARIABLE, BUILTIN, SENSOR, ACTION or TAUGHT (a pose of the cell).
    """

    name: str
    kind: str
    span: Span | None  # where it is defined (in the cell file for a taught pose, sensor or action); None: built-in
    scope: str | None = None  # the routine of a parameter or variable


@dataclass(frozen=True, slots=True)
class Occurrence:
    """One place a name is written, and the symbol it means."""

    span: Span
    symbol: Symbol


@dataclass
class Cell:
    """The backend the program is checked against, and the text of its cell file and of those it is based on."""

    backend: Backend
    texts: dict[str, str]  # file -> text: the cell file first, then its cell.base, and so on

    @property
    def file(self) -> str:
        return next(iter(self.texts))


@dataclass
class Index:
    """One version of a document, analysed."""

    file: str
    text: str
    tokens: list[Token]
    module: ast.Module | None = None
    linked: ast.Module | None = None  # the module with the declarations it imports (rplang.modules)
    sources: dict[str, str] = field(default_factory=dict)  # file -> text of each imported file (and a wrong cell)
    origins: dict[str, ast.Import] = field(default_factory=dict)  # imported file -> this file's IMPORT leading to it
    program: Program | None = None
    errors: list[RpError] = field(default_factory=list)
    cell_error: ConfigError | None = None
    cell: Cell | None = None
    builtins: dict[str, Builtin] = field(default_factory=dict)
    globals: dict[str, Symbol] = field(default_factory=dict)
    locals: dict[str, dict[str, Symbol]] = field(default_factory=dict)
    occurrences: list[Occurrence] = field(default_factory=list)

    def at(self, line: int, column: int) -> Occurrence | None:
        """The occurrence under a 1-based position (a cursor just after a name counts)."""
        for occurrence in self.occurrences:
            s = occurrence.span
            if s.line == line and s.column <= column <= s.end_column:
                return occurrence
        return None

    def references(self, symbol: Symbol) -> list[Span]:
        """Every span where ``symbol`` is written, its definition included, in order."""
        return [o.span for o in self.occurrences if o.symbol == symbol]

    def routine_at(self, line: int) -> ast.Routine | None:
        if self.module is None:
            return None
        for decl in self.module.decls:
            if isinstance(decl, ast.Routine) and decl.span.line <= line <= decl.span.end_line:
                return decl
        return None

    def visible(self, line: int) -> dict[str, Symbol]:
        """The names usable on ``line``: the routine's locals over the globals."""
        routine = self.routine_at(line)
        names = dict(self.globals)
        if routine is not None:
            names.update(self.locals.get(routine.name, {}))
        return names


def analyse(text: str, file: str, cell: Cell | None = None) -> Index:
    """Parse, check and index ``text``; never raises for anything in the text or the cell."""
    index = Index(file, text, tokenize(text))
    if cell is None:
        try:
            cell = load_cell_beside(file)
        except ConfigError as error:
            index.cell_error = error
            if error.span is not None:  # the editor underlines the key in the cell file: its text gives the range
                with contextlib.suppress(OSError, UnicodeDecodeError):
                    index.sources[error.span.file] = Path(error.span.file).read_text(encoding="utf-8")
    index.cell = cell
    try:
        index.module = parse(text, file)
    except ProgramError as error:
        index.errors = list(error.diagnostics())
    except RecursionError:
        index.errors = [too_deep(file)]
    if cell is not None:
        index.builtins = registry(cell.backend)
    if index.module is not None:
        index.linked = _link(index, index.module)
    if index.linked is not None and cell is not None:
        try:
            index.program = check(index.linked, index.builtins, cell.backend.poses())
        except ProgramError as error:
            index.errors = list(error.diagnostics())
        except RecursionError:
            index.errors = [too_deep(file)]
    _Resolver(index).run()
    return index


def _link(index: Index, module: ast.Module) -> ast.Module | None:
    """The module with its imports (their texts kept for the editor); an import's error is the index's."""

    def read(file: str) -> str:
        index.sources[file] = read_source(file)
        return index.sources[file]

    try:
        return link(module, read, index.origins)
    except ProgramError as error:
        index.errors = list(error.diagnostics())
    except RecursionError:
        index.errors = [too_deep(index.file)]
    return None


# ---- the cell beside the program ------------------------------------------------------------


def load_cell_beside(program: str) -> Cell:
    """The backend ``rp check`` uses for ``program``: the simulator with ``<program>.cell.toml``, or its default."""
    from rplang.backends.sim.cell import default_cell_path
    from rplang.paths import cell_path_for

    found = cell_path_for(program)
    chain = _based_on(found or default_cell_path())
    return _cell(str(found) if found else None, tuple((str(f), _mtime(f)) for f in chain))


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except OSError:
        return 0.0


def _based_on(path: Path) -> list[Path]:
    """The cell file and the files its ``cell.base`` names, in turn (the backend reports any mistake in them)."""
    chain = [path]
    while True:
        try:
            base = tomllib.loads(chain[-1].read_text(encoding="utf-8")).get("cell", {}).get("base")
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError, AttributeError):
            return chain
        if not isinstance(base, str):
            return chain
        following = (chain[-1].parent / base).resolve()
        if following in chain:
            return chain
        chain.append(following)


@lru_cache(maxsize=8)
def _cell(path: str | None, versions: tuple[tuple[str, float], ...]) -> Cell:
    """A cell is read once per version of its files (their mtimes), not on every keystroke."""
    from rplang import backends

    backend = backends.create(backends.DEFAULT_BACKEND, cell=path)  # as backends.for_program chooses
    texts = {}
    for file, _mtime in versions:
        try:
            texts[file] = Path(file).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            texts[file] = ""
    return Cell(backend, texts)


def cell_table(cell: Cell, section: str, name: str) -> tuple[str, int, int, int] | None:
    """Where ``[section.name]``, ``section.name = ...`` or ``name = ...`` in ``[section]`` is: the nearest cell file
    that has it, the 1-based line and column where it starts and the last line of its table, or None.

    TOML carries no positions, so this reads the text.
    """
    for file, text in cell.texts.items():
        found = _table_in(text.split("\n"), section, name)
        if found is not None:
            return (file, *found)
    return None


def _table_in(lines: list[str], section: str, name: str) -> tuple[int, int, int] | None:
    table = re.compile(rf"\s*\[\s*{re.escape(section)}\.{re.escape(name)}\s*\]")
    dotted = re.compile(rf"\s*{re.escape(section)}\.{re.escape(name)}\s*=")
    keyed = re.compile(rf"\s*{re.escape(name)}\s*=")
    in_section = False
    for n, line in enumerate(lines):
        indent = len(line) - len(line.lstrip()) + 1
        at_name = line.find(name, line.find(section) + len(section)) + 1  # the name in a header or a dotted key
        if line.lstrip().startswith("["):
            in_section = re.match(rf"\s*\[\s*{re.escape(section)}\s*\]", line) is not None
            if table.match(line):
                end = next((m for m in range(n + 1, len(lines)) if lines[m].lstrip().startswith("[")), len(lines))
                while end > n + 1 and not lines[end - 1].strip():
                    end -= 1
                return n + 1, at_name, end
        elif dotted.match(line):
            return n + 1, at_name, n + 1
        elif in_section and keyed.match(line):
            return n + 1, indent, n + 1
    return None


# ---- names and their uses ----------------------------------------------------------------------


class _Resolver:
    """Fills the index's globals, locals and occurrences from the module."""

    def __init__(self, index: Index) -> None:
        self.index = index

    def run(self) -> None:
        index = self.index
        for name in index.builtins:
            index.globals[name] = Symbol(name, "BUILTIN", None)
        if index.cell is not None:
            backend = index.cell.backend
            for kind, section, names in (
                ("SENSOR", "sensors", backend.sensors()),
                ("ACTION", "actions", backend.actions()),
                ("TAUGHT", "poses", backend.poses()),
            ):
                for name in names:
                    index.globals[name] = Symbol(name, kind, self._cell_span(section, name))
        module = index.module
        if module is None:
            return
        for decl in (index.linked or module).decls:  # an imported declaration first, as the checker takes them
            # As in the checker, the first declaration of a name wins.
            index.globals.setdefault(decl.name, Symbol(decl.name, _kind(decl), decl.name_span))
            if decl.name_span.file == index.file:
                self._use(decl.name_span, index.globals.get(decl.name))
        for decl in module.decls:
            if isinstance(decl, ast.Routine):
                self._routine(decl)
            else:
                self._uses(decl, {})
        index.occurrences.sort(key=lambda o: (o.span.line, o.span.column))

    def _cell_span(self, section: str, name: str) -> Span | None:
        cell = self.index.cell
        where = cell_table(cell, section, name) if cell is not None else None
        if where is None:
            return None
        file, line, column, _end = where
        return Span(file, line, column, line, column + len(name))

    def _use(self, span: Span, symbol: Symbol | None) -> None:
        if symbol is not None:
            self.index.occurrences.append(Occurrence(span, symbol))

    def _routine(self, routine: ast.Routine) -> None:
        scope: dict[str, Symbol] = {}
        for param in routine.params:
            if param.name not in self.index.globals:
                scope.setdefault(param.name, Symbol(param.name, "PARAMETER", param.span, routine.name))
            self._use(param.span, scope.get(param.name))
        for node in walk(routine):
            name, span = _assigned(node)
            if name is not None and span is not None and name not in self.index.globals:
                symbol = scope.setdefault(name, Symbol(name, "VARIABLE", span, routine.name))
                self._use(span, symbol)
        self.index.locals[routine.name] = scope
        self._uses(routine, scope)

    def _uses(self, node: object, scope: dict[str, Symbol]) -> None:
        for child in walk(node):
            if isinstance(child, ast.Var):
                self._use(child.span, scope.get(child.name) or self.index.globals.get(child.name))
            elif isinstance(child, ast.Call):
                self._use(child.name_span, self.index.globals.get(child.name))


def _kind(decl: ast.Decl) -> str:
    return decl.kind if isinstance(decl, ast.Routine | ast.Const) else "MAPPING"


def _assigned(node: object) -> tuple[str | None, Span | None]:
    if isinstance(node, ast.Assign):
        return node.name, node.name_span
    if isinstance(node, ast.For | ast.ForIn):
        return node.var, node.var_span
    return None, None


def decl_of(index: Index, symbol: Symbol) -> ast.Decl | None:
    """The declaration of a symbol the file declares."""
    module = index.linked or index.module
    if module is None:
        return None
    return next((d for d in module.decls if d.name == symbol.name and d.name_span == symbol.span), None)


def comment_above(index: Index, line: int) -> list[str]:
    """The ``//`` comment lines right above ``line``: a declaration's documentation."""
    by_line = {t.line: t for t in index.tokens if t.kind == "comment" and t.text.startswith("//")}
    code_lines = {t.line for t in index.tokens if t.kind != "comment"}
    found: list[str] = []
    n = line - 1
    while n in by_line and n not in code_lines:
        found.append(by_line[n].text[2:].strip())
        n -= 1
    return found[::-1]


def source_of(index: Index, span: Span) -> str:
    """The text a span covers (in this file or one it imports)."""
    lines = (index.text if span.file == index.file else index.sources.get(span.file, "")).split("\n")
    if span.line == span.end_line:
        return lines[span.line - 1][span.column - 1 : span.end_column - 1]
    parts = [lines[span.line - 1][span.column - 1 :], *lines[span.line : span.end_line - 1]]
    return "\n".join([*parts, lines[span.end_line - 1][: span.end_column - 1]])
