"""The editor's answers, computed from an :class:`~rplang.lsp.index.Index` as lsprotocol types.

Positions inside rplang are 1-based lines and columns in characters; LSP's
are 0-based, with columns in the client's code units (UTF-16 by default).
:class:`Document` converts both ways, so a line holding "é" or an emoji
stays right.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from pathlib import Path

from lsprotocol import types as lsp

from rplang import ast
from rplang.engine.spec import ROWS
from rplang.errors import ERROR_KINDS, NoProgram, RpError, Span
from rplang.geometry import Pose
from rplang.lexis import KEYWORDS, Token
from rplang.lsp.index import USER_KINDS, Index, Occurrence, Symbol, cell_table, comment_above, decl_of, source_of
from rplang.messages import counted
from rplang.modules import import_path
from rplang.values import MAPPING
from rplang.walk import walk

_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_DECLARATION_KEYWORDS = ("PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING")
#: What may follow a mapping row's key (beyond names in scope).
_ROW_WORDS = {
    "DIMENSION": ("TRANSLATION", "ROTATION", "X", "Y", "Z"),
    "MODIFIES": ("TRUE", "FALSE"),
    "ESTIMATOR": ("linear", "isotonic", "pchip"),
    "INITIAL": ("SLOPE", "TABLE"),
    "REFERENCE": ("TRACK", "FIXED"),
}


# ---- positions -------------------------------------------------------------------------------


def utf16_units(text: str) -> int:
    """LSP's default measure of a column: UTF-16 code units."""
    return len(text) if text.isascii() else len(text.encode("utf-16-le")) // 2


Units = Callable[[str], int]
Position = tuple[int, int]  # 1-based line and column


class Document:
    """An index with the document's URI and lines, to turn spans into LSP locations and back.

    ``units`` measures text in the client's position encoding (UTF-16 unless the client chose another).
    """

    def __init__(self, uri: str, index: Index, units: Units = utf16_units) -> None:
        self.uri, self.index, self.units = uri, index, units
        self.lines = index.text.split("\n")  # as the parser counts lines: not splitlines(), which also splits at \f
        self._cell_texts = {**(index.cell.texts if index.cell is not None else {}), **index.sources}

    def position(self, lines: list[str], line: int, column: int) -> lsp.Position:
        text = lines[line - 1] if 0 < line <= len(lines) else ""
        return lsp.Position(line=max(0, line - 1), character=self.units(text[: column - 1]))

    def range(self, span: Span) -> lsp.Range:
        lines = self.lines if span.file == self.index.file else self._cell_texts.get(span.file, "").split("\n")
        start, end = self.position(lines, span.line, span.column), self.position(lines, span.end_line, span.end_column)
        return lsp.Range(start, end)

    def location(self, span: Span) -> lsp.Location:
        uri = self.uri if span.file == self.index.file else Path(span.file).resolve().as_uri()
        return lsp.Location(uri=uri, range=self.range(span))

    def from_lsp(self, position: lsp.Position) -> tuple[int, int]:
        """An LSP position as a 1-based (line, column) in characters."""
        text = self.lines[position.line] if position.line < len(self.lines) else ""
        units = 0
        for n, char in enumerate(text):
            if units >= position.character:
                return position.line + 1, n + 1
            units += self.units(char)
        return position.line + 1, len(text) + 1

    def at(self, position: lsp.Position) -> Symbol | None:
        occurrence = self.index.at(*self.from_lsp(position))
        return occurrence.symbol if occurrence is not None else None


# ---- diagnostics -----------------------------------------------------------------------------


def diagnostics(doc: Document) -> list[lsp.Diagnostic]:
    """Every error ``rp check`` reports, with its range; a bad cell file shows on the program's first line."""
    index = doc.index
    found = [_diagnostic(doc, error) for error in index.errors]
    if index.cell_error is not None:
        first = doc.lines[0] if doc.lines else ""
        related = None
        if index.cell_error.span is not None:
            where = doc.range(index.cell_error.span)
            location = lsp.Location(Path(index.cell_error.span.file).resolve().as_uri(), where)
            related = [lsp.DiagnosticRelatedInformation(location, index.cell_error.message)]
        found.append(
            lsp.Diagnostic(
                range=lsp.Range(lsp.Position(0, 0), lsp.Position(0, len(first))),
                message=f"the cell beside this program is wrong: {index.cell_error}",
                severity=lsp.DiagnosticSeverity.Error,
                source="rp",
                related_information=related,
            )
        )
    return found


def _diagnostic(doc: Document, error: RpError) -> lsp.Diagnostic:
    span = error.span
    origin = doc.index.origins.get(span.file) if span is not None else None
    if origin is not None:  # in a file this one imports: at the IMPORT that brings it
        where, message = doc.range(origin.path_span), str(error)
    elif span is None or span.file != doc.index.file:
        where = lsp.Range(lsp.Position(0, 0), lsp.Position(0, 0))
        message = str(error)
    else:
        where, message = doc.range(span), error.message
    if isinstance(error, NoProgram):  # a library being written: nothing wrong, nothing to run
        message = "a library: no PROGRAM to run (a program that IMPORTs it runs it)"
        return lsp.Diagnostic(range=where, message=message, severity=lsp.DiagnosticSeverity.Information, source="rp")
    return lsp.Diagnostic(range=where, message=message, severity=lsp.DiagnosticSeverity.Error, source="rp")


# ---- hover -----------------------------------------------------------------------------------


def hover(doc: Document, position: lsp.Position) -> lsp.Hover | None:
    symbol = doc.at(position)
    if symbol is None:
        return None
    text = _describe(doc.index, symbol)
    return lsp.Hover(contents=lsp.MarkupContent(kind=lsp.MarkupKind.Markdown, value=text))


def _describe(index: Index, symbol: Symbol) -> str:
    kind = symbol.kind
    if kind == "BUILTIN":
        builtin = index.builtins[symbol.name]
        params = ", ".join(builtin.params)
        returns = f" -> {builtin.returns}" if builtin.returns != "none" else ""
        return f"```rp\n{symbol.name}({params}){returns}\n```\nbuilt-in: {builtin.doc}"
    if kind in ("SENSOR", "ACTION", "TAUGHT"):
        return _from_cell(index, symbol)
    if kind in ("PARAMETER", "VARIABLE"):
        return f"`{symbol.name}`: {kind.lower()} of `{symbol.scope}`"
    decl = decl_of(index, symbol)
    if decl is None:
        return f"`{symbol.name}`: {kind}"
    doc = comment_above(index, decl.span.line) if decl.span.file == index.file else [f"imported from {decl.span.file}"]
    notes = ("\n\n" + "\n".join(doc)) if doc else ""
    if isinstance(decl, ast.Routine):
        params = ", ".join(p.name for p in decl.params)
        return f"```rp\n{decl.kind} {decl.name}({params})\n```{notes}"
    if isinstance(decl, ast.Const):
        return f"```rp\n{decl.kind} {decl.name} = {source_of(index, decl.value.span)}\n```{notes}"
    rows = "\n".join(f"  {source_of(index, row.span)}" for row in decl.rows)
    return f"```rp\nMAPPING {decl.name} {{\n{rows}\n}}\n```{notes}\n\n{_learned(index, decl.name)}"


def _from_cell(index: Index, symbol: Symbol) -> str:
    cell = index.cell
    what = {"SENSOR": "sensor", "ACTION": "action", "TAUGHT": "taught pose"}[symbol.kind]
    head = f"{what} `{symbol.name}` of the cell"
    if symbol.kind == "TAUGHT" and cell is not None:
        taught = cell.backend.poses()[symbol.name]
        shown = [taught] if isinstance(taught, Pose) else list(taught)
        head += (
            ": "
            + ("a list of " if not isinstance(taught, Pose) else "")
            + ", ".join(f"{{x: {p.x:g}, y: {p.y:g}, z: {p.z:g}, a: {p.a:g}, b: {p.b:g}, c: {p.c:g}}}" for p in shown)
        )
    elif symbol.kind == "SENSOR" and cell is not None:
        info = cell.backend.sensors()[symbol.name]
        head += f": reads {info.unit}" + (f" ({info.doc})" if info.doc else "")
        head += "".join(f"; {part}" for part in (info.characteristic, info.mount) if part)
    elif symbol.kind == "ACTION" and cell is not None:
        head += f": {cell.backend.actions()[symbol.name].doc}"
    section = {"SENSOR": "sensors", "ACTION": "actions", "TAUGHT": "poses"}[symbol.kind]
    where = cell_table(cell, section, symbol.name) if cell is not None else None
    if cell is None or where is None:
        return head
    file, line, _column, end = where
    table = "\n".join(cell.texts[file].split("\n")[line - 1 : end])
    return f"{head}\n\n```toml\n{table}\n```\n({Path(file).name}:{line})"


def _learned(index: Index, mapping: str) -> str:
    """What the calibration store beside the program has learnt for ``mapping``."""
    from rplang.paths import store_path_for

    path = store_path_for(index.file)
    if not path.is_file():
        return "nothing learnt yet: no calibration store beside the program"
    from rplang.calib import age, last_hit_rate
    from rplang.store import Store

    try:
        with Store(path, read_only=True) as store:  # no lock: a run may be writing it
            stored = store.find(mapping)
            hit_rate = last_hit_rate(store, stored) if stored is not None else ""
    except RpError as error:
        return f"calibration store: {error}"
    if stored is None:
        return f"nothing learnt yet in {path.name}"
    s_ref = f"{stored.s_ref:.1f}" if stored.s_ref is not None else "not measured"
    newest = max((t.execution for t in stored.tuples), default=None)
    lines = [
        f"learnt ({path.name}): {counted(len(stored.tuples), 'data tuple')}, s_ref {s_ref}, "
        f"started {age(time.time() - stored.created)} ago"
        + (f", newest from execution {newest}" if newest is not None else ""),
        "",
        hit_rate,
        "",
    ]
    lines += [f"- x = {t.x:.2f}, s = {t.s:.2f} ({t.source}, execution {t.execution})" for t in stored.tuples[-5:]]
    return "\n".join(lines)


# ---- completion ------------------------------------------------------------------------------


def completion(doc: Document, current: list[Token], position: lsp.Position) -> lsp.CompletionList:
    """Completions at ``position``: the context from the current tokens, the names from the last good index."""
    line, column = doc.from_lsp(position)
    before = tokens_before_in(current, line, column)
    if (
        before
        and before[0].kind in ("name", "keyword")
        and (before[0].end_line, before[0].end_column) == (line, column)
    ):
        before = before[1:]  # the word being typed
    index = doc.index
    items = (
        _error_kinds(before)
        or _row_items(index, before)
        or _argument_items(index, before)
        or _general_items(index, before, line)
    )
    return lsp.CompletionList(is_incomplete=False, items=items)


def tokens_before_in(tokens: list[Token], line: int, column: int) -> list[Token]:
    return [t for t in reversed(tokens) if t.kind != "comment" and (t.end_line, t.end_column) <= (line, column)]


def _enclosing(before: list[Token]) -> int | None:
    """Where in ``before`` (nearest first) the innermost bracket still open at the cursor is."""
    depth = 0
    for n, token in enumerate(before):
        if token.kind != "punctuation":
            continue
        if token.text in (")", "]", "}"):
            depth += 1
        elif token.text in ("(", "[", "{"):
            if not depth:
                return n
            depth -= 1
    return None


def _error_kinds(before: list[Token]) -> list[lsp.CompletionItem]:
    """After ``ON ERROR``: the kinds of error a handler can name."""
    if len(before) < 2 or [t.text.upper() for t in before[1::-1]] != ["ON", "ERROR"]:
        return []
    return [
        lsp.CompletionItem(label=k, kind=lsp.CompletionItemKind.EnumMember, detail=d) for k, d in ERROR_KINDS.items()
    ]


def _row_items(index: Index, before: list[Token]) -> list[lsp.CompletionItem]:
    """Inside ``MAPPING M { }``: row names at a row's start; after a key, what that row takes."""
    n = _enclosing(before)
    if n is None or before[n].text != "{" or n + 2 >= len(before) or before[n + 2].text.upper() != "MAPPING":
        return []
    row = before[:n]
    row = row[: next((k for k, t in enumerate(row) if t.text == ";"), len(row))]
    if not row:
        return [
            lsp.CompletionItem(label=key, kind=lsp.CompletionItemKind.Field, detail=schema.doc)
            for key, schema in ROWS.items()
        ]
    key = row[-1].text.upper()
    if key == "POSITION":
        return _symbols(index, ("POSE", "TAUGHT"))
    if key == "SENSORS":
        return _symbols(index, ("SENSOR",))
    return [lsp.CompletionItem(label=w, kind=lsp.CompletionItemKind.EnumMember) for w in _ROW_WORDS.get(key, ())]


def _argument_items(index: Index, before: list[Token]) -> list[lsp.CompletionItem]:
    """Inside ``getCorrection(`` and the like, where the built-in takes a mapping: the mappings only."""
    n = _enclosing(before)
    if n is None or before[n].text != "(" or n + 1 >= len(before):
        return []
    builtin = index.builtins.get(before[n + 1].text)
    argument = sum(1 for t in before[:n] if t.text == ",")  # (nested calls' commas are rare before a mapping)
    if builtin is not None and argument < len(builtin.params) and builtin.params[argument] == MAPPING:
        return _symbols(index, ("MAPPING",))
    return []


def _general_items(index: Index, before: list[Token], line: int) -> list[lsp.CompletionItem]:
    depth = sum(1 if t.text == "{" else -1 if t.text == "}" else 0 for t in before)
    if depth <= 0:
        return [lsp.CompletionItem(label=k, kind=lsp.CompletionItemKind.Keyword) for k in _DECLARATION_KEYWORDS]
    keywords = [
        lsp.CompletionItem(label=k, kind=lsp.CompletionItemKind.Keyword)
        for k in sorted(KEYWORDS - set(_DECLARATION_KEYWORDS))
    ]
    return keywords + [_item(index, s) for s in index.visible(line).values()]


_ITEM_KINDS = {
    "PROGRAM": lsp.CompletionItemKind.Function,
    "PROCEDURE": lsp.CompletionItemKind.Function,
    "FUNCTION": lsp.CompletionItemKind.Function,
    "BUILTIN": lsp.CompletionItemKind.Function,
    "SENSOR": lsp.CompletionItemKind.Function,
    "ACTION": lsp.CompletionItemKind.Function,
    "CONST": lsp.CompletionItemKind.Constant,
    "POSE": lsp.CompletionItemKind.Constant,
    "TAUGHT": lsp.CompletionItemKind.Constant,
    "MAPPING": lsp.CompletionItemKind.Struct,
    "PARAMETER": lsp.CompletionItemKind.Variable,
    "VARIABLE": lsp.CompletionItemKind.Variable,
}


def _item(index: Index, symbol: Symbol) -> lsp.CompletionItem:
    detail = symbol.kind.lower()
    if symbol.kind == "BUILTIN":
        detail = index.builtins[symbol.name].doc
    return lsp.CompletionItem(label=symbol.name, kind=_ITEM_KINDS[symbol.kind], detail=detail)


def _symbols(index: Index, kinds: tuple[str, ...]) -> list[lsp.CompletionItem]:
    return [_item(index, s) for s in index.globals.values() if s.kind in kinds]


# ---- definition, references, rename, outline ------------------------------------------------


def definition(doc: Document, position: lsp.Position) -> lsp.Location | None:
    line, column = doc.from_lsp(position)
    module = doc.index.module
    for imp in module.imports if module is not None else ():  # an IMPORT's path: the file it names
        span = imp.path_span
        if span.line == line and span.column <= column <= span.end_column:
            start = lsp.Position(0, 0)
            uri = Path(import_path(doc.index.file, imp.path)).resolve().as_uri()
            return lsp.Location(uri=uri, range=lsp.Range(start, start))
    symbol = doc.at(position)
    return doc.location(symbol.span) if symbol is not None and symbol.span is not None else None


def references(doc: Document, position: lsp.Position, include_declaration: bool) -> list[lsp.Location]:
    symbol = doc.at(position)
    if symbol is None:
        return []
    spans = doc.index.references(symbol)
    if not include_declaration:
        spans = [s for s in spans if s != symbol.span]
    return [doc.location(s) for s in spans]


def prepare_rename(doc: Document, position: lsp.Position) -> lsp.Range | None:
    occurrence = doc.index.at(*doc.from_lsp(position))
    if occurrence is None or occurrence.symbol.kind not in USER_KINDS:
        return None
    return doc.range(occurrence.span)


class RenameError(ValueError):
    """A rename that would break the program; the message says why."""


def rename(doc: Document, position: lsp.Position, new_name: str) -> lsp.WorkspaceEdit | None:
    symbol = doc.at(position)
    if symbol is None or symbol.kind not in USER_KINDS:
        return None
    index = doc.index
    if not _NAME.fullmatch(new_name) or new_name.upper() in KEYWORDS:
        raise RenameError(f"'{new_name}' is not a name (a letter or '_', then letters, digits and '_'; no keyword)")
    taken = set(index.globals)
    if symbol.scope is not None:
        taken |= set(index.locals.get(symbol.scope, {}))
    else:
        taken |= {name for scope in index.locals.values() for name in scope}
    if new_name in taken and new_name != symbol.name:
        raise RenameError(f"'{new_name}' is already a name in this program")
    edits = [lsp.TextEdit(range=doc.range(span), new_text=new_name) for span in index.references(symbol)]
    return lsp.WorkspaceEdit(changes={doc.uri: edits})


_SYMBOL_KINDS = {
    "PROGRAM": lsp.SymbolKind.Function,
    "PROCEDURE": lsp.SymbolKind.Function,
    "FUNCTION": lsp.SymbolKind.Function,
    "CONST": lsp.SymbolKind.Constant,
    "POSE": lsp.SymbolKind.Constant,
    "MAPPING": lsp.SymbolKind.Struct,
}


def document_symbols(doc: Document) -> list[lsp.DocumentSymbol]:
    """The outline: declarations, with a mapping's rows and a routine's parameters and variables."""
    module = doc.index.module
    if module is None:
        return []
    found = []
    for decl in module.decls:
        kind = decl.kind if isinstance(decl, ast.Routine | ast.Const) else "MAPPING"
        children = []
        if isinstance(decl, ast.Mapping):
            children = [_outline(doc, r.key, lsp.SymbolKind.Field, r.span, r.key_span) for r in decl.rows]
        elif isinstance(decl, ast.Routine):
            children = [
                _outline(doc, s.name, lsp.SymbolKind.Variable, s.span, s.span)
                for s in doc.index.locals.get(decl.name, {}).values()
                if s.span is not None
            ]
        found.append(_outline(doc, decl.name, _SYMBOL_KINDS[kind], decl.span, decl.name_span, kind, children))
    return found


def _outline(
    doc: Document,
    name: str,
    kind: lsp.SymbolKind,
    span: Span,
    name_span: Span,
    detail: str | None = None,
    children: list[lsp.DocumentSymbol] | None = None,
) -> lsp.DocumentSymbol:
    return lsp.DocumentSymbol(
        name=name,
        kind=kind,
        range=doc.range(span),
        selection_range=doc.range(name_span),
        detail=detail,
        children=children or None,
    )


# ---- semantic tokens -------------------------------------------------------------------------

TOKEN_TYPES = [
    "keyword", "comment", "string", "number", "operator", "function", "variable", "parameter", "type", "property",
    "enumMember", "macro",
]  # fmt: skip
TOKEN_MODIFIERS = ["declaration", "readonly", "defaultLibrary"]
LEGEND = lsp.SemanticTokensLegend(token_types=TOKEN_TYPES, token_modifiers=TOKEN_MODIFIERS)

_SYMBOL_TOKENS = {  # kind -> (type, modifier bits)
    "PROGRAM": ("function", 0),
    "PROCEDURE": ("function", 0),
    "FUNCTION": ("function", 0),
    "BUILTIN": ("function", 4),
    "SENSOR": ("function", 4),
    "ACTION": ("function", 4),
    "CONST": ("variable", 2),
    "POSE": ("variable", 2),
    "TAUGHT": ("variable", 6),
    "MAPPING": ("type", 0),
    "PARAMETER": ("parameter", 0),
    "VARIABLE": ("variable", 0),
}
_PLAIN_TOKENS = {"keyword": "keyword", "comment": "comment", "string": "string", "number": "number",
                 "operator": "operator", "unit": "macro"}  # fmt: skip


def semantic_tokens(doc: Document) -> lsp.SemanticTokens:
    """Every token classified: names by what they resolve to, row keys as properties, row words as enum members."""
    index = doc.index
    uses = {(o.span.line, o.span.column): o for o in index.occurrences}
    properties: set[Position] = set()
    row_words: set[Position] = set()
    if index.module is not None:
        for node in walk(index.module):
            if isinstance(node, ast.MappingRow):
                properties.add((node.key_span.line, node.key_span.column))
                row_words.update((v.span.line, v.span.column) for v in walk_values(node) if isinstance(v, ast.Var))
            elif isinstance(node, ast.Field):
                properties.add((node.span.line, node.span.column))
            elif isinstance(node, ast.Component):
                properties.add((node.name_span.line, node.name_span.column))
    data: list[int] = []
    last_line = last_start = 0
    for token in index.tokens:
        kind, modifiers = _classify(token, uses, properties, row_words)
        if kind is None:
            continue
        for line, start, length in _pieces(doc, token):
            delta_start = start - last_start if line == last_line else start
            data += [line - last_line, delta_start, length, TOKEN_TYPES.index(kind), modifiers]
            last_line, last_start = line, start
    return lsp.SemanticTokens(data=data)


def walk_values(row: ast.MappingRow) -> list[object]:
    return [node for value in row.values for node in walk(value)]


def _classify(
    token: Token, uses: dict[Position, Occurrence], properties: set[Position], row_words: set[Position]
) -> tuple[str | None, int]:
    if token.kind in _PLAIN_TOKENS:
        return _PLAIN_TOKENS[token.kind], 0
    if token.kind != "name":
        return None, 0
    where = token.position
    if where in properties:
        return "property", 0
    occurrence = uses.get(where)
    if occurrence is not None:
        symbol = occurrence.symbol
        kind, modifiers = _SYMBOL_TOKENS[symbol.kind]
        declared = symbol.span is not None and (symbol.span.line, symbol.span.column) == where
        return kind, modifiers | (1 if declared else 0)
    return ("enumMember", 0) if where in row_words else ("variable", 0)


def _pieces(doc: Document, token: Token) -> list[tuple[int, int, int]]:
    """(0-based line, start, length) in client units per line of a token: a block comment may span lines."""
    out = []
    for n, text in enumerate(token.text.split("\n")):
        line = token.line + n
        column = token.column if n == 0 else 1
        source = doc.lines[line - 1] if line <= len(doc.lines) else ""
        start = doc.units(source[: column - 1])
        length = doc.units(text.rstrip("\r"))
        if length:
            out.append((line - 1, start, length))
    return out


# ---- formatting ------------------------------------------------------------------------------


def formatting(doc: Document) -> list[lsp.TextEdit]:
    """The whole document formatted by ``rp fmt`` (nothing if it does not parse)."""
    from rplang.fmt import format_source

    try:
        formatted = format_source(doc.index.text, doc.index.file)
    except RpError:
        return []
    if formatted == doc.index.text:
        return []
    end = lsp.Position(line=len(doc.lines), character=0)
    return [lsp.TextEdit(range=lsp.Range(lsp.Position(0, 0), end), new_text=formatted)]
