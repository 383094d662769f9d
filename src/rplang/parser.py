"""Parse ``.rp`` text into the AST; with :mod:`rplang.syntax_errors` and :mod:`rplang.lalr`, the only modules
that use lark.

Design:

* The grammar is ``grammar/rp.lark`` at the top of the checkout, shipped into
  the wheel as ``rplang/grammar/rp.lark``. An editable install imports the
  package from ``src/`` where no grammar lies, so :func:`grammar_path` falls
  back to the checkout's copy: both install modes read the live grammar.
* A correct program is parsed by :mod:`rplang.lalr`, a small runtime that
  replays lark's contextual lexer and LALR loop on lark's own tables (kept
  in a cache file, made by lark the first time): lark is not imported, and
  no scanner is compiled per parser state. Where that runtime would fail,
  the text is parsed again by lark itself (one LALR parser per process,
  built lazily, its tables cached on disk by lark with ``cache=True``),
  whose exception words the syntax error: errors are lark's, as before.
* The AST is built inside lark's LALR loop (an inline transformer with every
  token kept): no intermediate parse tree, no recursion, so deep nesting
  cannot exhaust Python's stack, and a node's span runs from its first token
  to its last.
* Syntax errors are worded for a person in :mod:`rplang.syntax_errors`, from
  the parser's state at the failure; this module only hands the failure over.
* The builder is stateless: the file name its spans carry is a context
  variable set for the one parse, so parses in parallel threads need no lock.
"""

from __future__ import annotations

from contextvars import ContextVar
from functools import cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rplang import ast, lalr
from rplang.errors import Span
from rplang.lalr import Fallback, Runtime, Token, cached_tables, keep_tables, tables_of, token_span
from rplang.records import record
from rplang.resources import data_path
from rplang.source import MAX_SOURCE_BYTES, too_large
from rplang.units import UNITS as UNITS  # the parser's units, as the tests and tools know them

if TYPE_CHECKING:
    from lark import Lark


def grammar_path() -> Path:
    """Where the grammar is: packaged in the wheel, else in the checkout."""
    return data_path("grammar/rp.lark", "grammar/rp.lark")


class _ReservedWords:
    """Keywords are reserved everywhere, not only where the grammar expects them.

    lark's contextual lexer would read ``PROCEDURE`` as a plain name inside a
    block, where no declaration may start; retyping such a name as its
    keyword gives the parser (and so the user) the real mistake. The lexer
    stays contextual so that units (``2 s``) do not reserve ``s`` or ``m``.
    """

    def __init__(self) -> None:
        self.keywords: dict[str, str] = {}

    def __call__(self, token: Token) -> Token:
        keyword = self.keywords.get(token.upper())
        return type(token).new_borrow_pos(keyword, token.value, token) if keyword else token  # lark's or ours


#: The file being parsed, for the spans the builder makes. A context variable, not an attribute of the
#: shared builder: parses in different threads (a language server) each see their own file, without a lock.
_FILE: ContextVar[str] = ContextVar("rplang_parse_file", default="<string>")


@cache
def _grammar() -> str:
    return grammar_path().read_text(encoding="utf-8")


@cache
def _lark() -> Lark:
    from lark import Lark

    reserved = _ReservedWords()
    parser = Lark(
        _grammar(),
        parser="lalr",
        keep_all_tokens=True,
        maybe_placeholders=True,
        transformer=_BUILDER,
        lexer_callbacks={"NAME": reserved},
        cache=True,
    )
    reserved.keywords = _keywords(parser)
    _SYNTAX.update(reserved.keywords.values())
    return parser


def _keywords(parser: Lark) -> dict[str, str]:
    """The grammar's keywords (its alphabetic strings), upper case, and their token types."""
    words = [t for t in parser.terminals if t.pattern.type == "str" and t.pattern.value.isalpha()]
    return {t.pattern.value.upper(): t.name for t in words}


@cache
def _runtime_tables() -> dict[str, Any]:
    """lark's tables for the runtime: from the cache file, else made by lark once and kept."""
    grammar = _grammar()
    tables = cached_tables(grammar)
    if tables is None:
        parser = _lark()
        tables = tables_of(parser, grammar, _keywords(parser))
        keep_tables(tables)
    return tables


@cache
def _runtime() -> Runtime:
    """The lark-free runtime on lark's tables."""
    tables = _runtime_tables()
    reserved = _ReservedWords()
    reserved.keywords = dict(tables["keywords"])
    _SYNTAX.update(reserved.keywords.values())
    return Runtime(tables, _BUILDER, {"NAME": reserved})


def parse(text: str, file: str = "<string>") -> ast.Module:
    """Parse a whole ``.rp`` file. Raises :class:`~rplang.errors.RpSyntaxError`.

    A text longer than :data:`~rplang.source.MAX_SOURCE_BYTES` characters is
    refused (a :class:`~rplang.errors.ProgramError`) before it is lexed.
    """
    if len(text) > MAX_SOURCE_BYTES:
        raise too_large(len(text.encode("utf-8", "surrogatepass")), file)
    runtime = _runtime()
    context = _FILE.set(file)
    try:
        try:
            module = runtime.parse(text)
        except Fallback:  # lark parses it again: its exception is the one to word
            module = _lark_parse(text, file)
    finally:
        _FILE.reset(context)
    assert isinstance(module, ast.Module)
    return module


def lark_parse(text: str, file: str = "<string>") -> ast.Module:
    """Parse with lark itself, as :func:`parse` does where its runtime cannot (tests compare the two)."""
    context = _FILE.set(file)
    try:
        module = _lark_parse(text, file)
    finally:
        _FILE.reset(context)
    assert isinstance(module, ast.Module)
    return module


def _lark_parse(text: str, file: str) -> Any:
    from lark.exceptions import UnexpectedInput

    from rplang.syntax_errors import syntax_error

    try:
        return _lark().parse(text)
    except UnexpectedInput as error:
        raise syntax_error(error, text, file) from None


# ---- building the AST while parsing ---------------------------------------------------
#
# The AST is built by lark's LALR loop itself (an inline transformer): no
# parse tree, no recursion, and no per-node position bookkeeping by lark.
# Every token is kept (keep_all_tokens), so a node's span runs from its
# first token to its last; punctuation and keywords are then dropped.

#: Token types that carry no value: punctuation here, keywords added when the parser is built.
_SYNTAX: set[str] = {
    "SEMICOLON", "LBRACE", "RBRACE", "LPAR", "RPAR", "LSQB", "INDEX_LSQB", "RSQB", "COMMA", "COLON", "DOT", "EQUAL",
}  # fmt: skip


@record(slots=True)
class _Block:
    statements: tuple[ast.Stmt, ...]
    span: Span


@record(slots=True)
class _Until:
    """A MOVE's ``UNTIL condition``, until its statement takes it."""

    condition: ast.Expr
    span: Span


def _unescape(body: str) -> str:
    escapes = {"n": "\n", "t": "\t", '"': '"', "\\": "\\"}
    out: list[str] = []
    chars = iter(body)
    for char in chars:
        if char == "\\":
            nxt = next(chars, "")
            out.append(escapes.get(nxt, "\\" + nxt))
        else:
            out.append(char)
    return "".join(out)


#: The comma between a mapping row's value groups (an n-D mapping's DIMENSION TRANSLATION X, ROTATION Z).
_ROW_COMMA = object()


def _values(children: list[Any]) -> list[Any]:
    """Children without placeholders, punctuation and keywords."""
    return [c for c in children if c is not None and not (isinstance(c, str) and c.type in _SYNTAX)]  # type: ignore[attr-defined]


def _row(value: Any) -> Any:
    """A mapping row's value: its list literals, at any depth, as row lists."""
    if isinstance(value, ast.ListLiteral):
        return ast.RowList(tuple(map(_row, value.items)), value.span)
    if isinstance(value, ast.RowTuple):
        return ast.RowTuple(tuple(map(_row, value.items)), value.span)
    return value


def _body(value: Any) -> tuple[ast.Stmt, ...]:
    return value.statements if isinstance(value, _Block) else (value,)


class _ToAst:
    """lark callbacks, one per rule alias, each returning an AST node."""

    def _tok(self, token: Any) -> Span:  # a token: lark's or the runtime's (both str)
        return token_span(_FILE.get(), token)

    def _span(self, children: list[Any]) -> Span:
        """From the first child's start to the last's end (placeholders skipped): a token's (lark's or ours, str
        both) as :func:`~rplang.lalr.token_span` has it, a node's as its span; one Span made, not three."""
        for first in children:
            if first is not None:
                break
        for last in reversed(children):
            if last is not None:
                break
        if isinstance(first, str):
            line, column = lalr.token_start(first)
        else:
            line, column = first.span.line, first.span.column
        if isinstance(last, str):
            end_line, end_column = lalr.token_end(last)
        else:
            end_line, end_column = last.span.end_line, last.span.end_column
        return Span(_FILE.get(), line, column, end_line, end_column)

    # -- declarations
    def start(self, children: list[Any]) -> ast.Module:
        imports = tuple(c for c in children if isinstance(c, ast.Import))
        return ast.Module(_FILE.get(), tuple(c for c in children if not isinstance(c, ast.Import)), imports)

    def import_decl(self, children: list[Any]) -> ast.Import:
        path = next(c for c in children if isinstance(c, str) and c.type == "STRING")  # type: ignore[attr-defined]
        return ast.Import(_unescape(str(path)[1:-1]), self._span(children), self._tok(path))

    def _routine(self, kind: str, children: list[Any]) -> ast.Routine:
        name, *rest = _values(children)
        params: tuple[ast.Param, ...] = rest[0] if len(rest) == 2 else ()
        return ast.Routine(kind, str(name), params, rest[-1].statements, self._span(children), self._tok(name))

    def program_decl(self, children: list[Any]) -> ast.Routine:
        return self._routine("PROGRAM", children)

    def procedure_decl(self, children: list[Any]) -> ast.Routine:
        return self._routine("PROCEDURE", children)

    def function_decl(self, children: list[Any]) -> ast.Routine:
        return self._routine("FUNCTION", children)

    def params(self, children: list[Any]) -> tuple[ast.Param, ...]:
        return tuple(ast.Param(str(t), self._tok(t)) for t in _values(children))

    def _const(self, kind: str, children: list[Any]) -> ast.Const:
        name, value = _values(children)
        return ast.Const(kind, str(name), value, self._span(children), self._tok(name))

    def const_decl(self, children: list[Any]) -> ast.Const:
        return self._const("CONST", children)

    def pose_decl(self, children: list[Any]) -> ast.Const:
        return self._const("POSE", children)

    def mapping_decl(self, children: list[Any]) -> ast.Mapping:
        name, *rows = _values(children)
        return ast.Mapping(str(name), tuple(rows), self._span(children), self._tok(name))

    def mapping_row(self, children: list[Any]) -> ast.MappingRow:
        key, *items = _values(children)
        values = [_row(v) for v in items if v is not _ROW_COMMA]
        groups = tuple(i - n for n, i in enumerate(j for j, v in enumerate(items) if v is _ROW_COMMA))
        return ast.MappingRow(str(key).upper(), tuple(values), self._span(children), self._tok(key), groups)

    def row_comma(self, children: list[Any]) -> object:
        return _ROW_COMMA

    def row_tuple(self, children: list[Any]) -> ast.RowTuple:
        return ast.RowTuple(tuple(_values(children)), self._span(children))

    # -- statements
    def block(self, children: list[Any]) -> _Block:
        return _Block(tuple(_values(children)), self._span(children))

    def assign_stmt(self, children: list[Any]) -> ast.Assign:
        name, value = _values(children)
        return ast.Assign(str(name), value, self._span(children), self._tok(name))

    def move_stmt(self, children: list[Any]) -> ast.Move:
        values = _values(children)
        until = values.pop().condition if isinstance(values[-1], _Until) else None
        kind = str(values[0]).upper() if len(values) == 2 else "PTP"
        return ast.Move(kind, values[-1], self._span(children), until)

    def move_until(self, children: list[Any]) -> _Until:
        return _Until(_values(children)[0], self._span(children))

    def move_kind(self, children: list[Any]) -> Token:
        token: Token = children[0]
        return type(token).new_borrow_pos("MOVE_KIND", str(token), token)

    def if_stmt(self, children: list[Any]) -> ast.If:
        condition, then, *otherwise = _values(children)
        other = _body(otherwise[0]) if otherwise else None
        return ast.If(condition, _body(then), other, self._span(children))

    def do_block(self, children: list[Any]) -> ast.DoWhile:
        body, condition = _values(children)
        return ast.DoWhile(body.statements, condition, self._span(children))

    def do_braceless(self, children: list[Any]) -> ast.DoWhile:
        *body, condition = _values(children)
        return ast.DoWhile(tuple(body), condition, self._span(children))

    def while_stmt(self, children: list[Any]) -> ast.While:
        condition, body = _values(children)
        return ast.While(condition, body.statements, self._span(children))

    def for_in(self, children: list[Any]) -> ast.ForIn:
        var, items, body = _values(children)
        return ast.ForIn(str(var), items, body.statements, self._span(children), self._tok(var))

    def try_stmt(self, children: list[Any]) -> ast.Try:
        values = _values(children)
        body, handler = values[0], values[-1]
        kind = values[1] if len(values) == 3 else None
        return ast.Try(
            body.statements,
            None if kind is None else str(kind).upper(),
            handler.statements,
            self._span(children),
            None if kind is None else self._tok(kind),
        )

    def retry_stmt(self, children: list[Any]) -> ast.Retry:
        values = _values(children)
        return ast.Retry(values[0] if values else None, self._span(children))

    def raise_stmt(self, children: list[Any]) -> ast.Raise:
        values = _values(children)
        return ast.Raise(values[0] if values else None, self._span(children))

    def for_stmt(self, children: list[Any]) -> ast.For:
        values = _values(children)
        var, start, stop = values[:3]
        step = values[3] if len(values) == 5 else None
        return ast.For(str(var), start, stop, step, values[-1].statements, self._span(children), self._tok(var))

    def call_stmt(self, children: list[Any]) -> ast.CallStmt:
        return ast.CallStmt(_values(children)[0], self._span(children))

    def return_stmt(self, children: list[Any]) -> ast.Return:
        values = _values(children)
        return ast.Return(values[0] if values else None, self._span(children))

    def wait_stmt(self, children: list[Any]) -> ast.Wait:
        return ast.Wait(_values(children)[0], self._span(children))

    def print_stmt(self, children: list[Any]) -> ast.Print:
        return ast.Print(tuple(_values(children)), self._span(children))

    def halt_stmt(self, children: list[Any]) -> ast.Halt:
        return ast.Halt(self._span(children))

    # -- expressions
    def _binary(self, op: str, children: list[Any]) -> ast.Binary:
        left, token, right = children
        return ast.Binary(op, left, right, self._span(children), self._tok(token))

    def or_op(self, children: list[Any]) -> ast.Binary:
        return self._binary("OR", children)

    def and_op(self, children: list[Any]) -> ast.Binary:
        return self._binary("AND", children)

    def not_op(self, children: list[Any]) -> ast.Unary:
        return ast.Unary("NOT", children[1], self._span(children))

    def compare(self, children: list[Any]) -> ast.Binary:
        return self._binary(str(children[1]), children)

    def add(self, children: list[Any]) -> ast.Binary:
        return self._binary("+", children)

    def sub(self, children: list[Any]) -> ast.Binary:
        return self._binary("-", children)

    def mul(self, children: list[Any]) -> ast.Binary:
        return self._binary("*", children)

    def div(self, children: list[Any]) -> ast.Binary:
        return self._binary("/", children)

    def neg(self, children: list[Any]) -> ast.Expr:
        operand = children[1]
        span = self._span(children)
        if isinstance(operand, ast.Number):  # fold "-10" so mapping rows see a constant
            return ast.Number(-operand.value, operand.unit, span)
        return ast.Unary("-", operand, span)

    def atom(self, children: list[Any]) -> ast.Expr:  # "(" expr ")"
        inner: ast.Expr = children[1]
        return inner

    def component(self, children: list[Any]) -> ast.Component:
        target, name = _values(children)
        return ast.Component(target, str(name), self._span(children), self._tok(name))

    def quantity(self, children: list[Any]) -> ast.Number:
        number, unit = children
        value = float(number)
        unit_name = None
        if unit is not None:
            factor, unit_name = UNITS[str(unit).lower()]
            value *= factor
        return ast.Number(value, unit_name, self._span(children))

    def string(self, children: list[Any]) -> ast.String:
        return ast.String(_unescape(str(children[0])[1:-1]), self._span(children))

    def true(self, children: list[Any]) -> ast.Bool:
        return ast.Bool(True, self._span(children))

    def false(self, children: list[Any]) -> ast.Bool:
        return ast.Bool(False, self._span(children))

    def here(self, children: list[Any]) -> ast.Here:
        return ast.Here(self._span(children))

    def var(self, children: list[Any]) -> ast.Var:
        return ast.Var(str(children[0]), self._span(children))

    def call(self, children: list[Any]) -> ast.Call:
        name, *args = _values(children)
        return ast.Call(str(name), tuple(args), self._span(children), self._tok(name))

    def list_literal(self, children: list[Any]) -> ast.ListLiteral:
        return ast.ListLiteral(tuple(_values(children)), self._span(children))

    def index(self, children: list[Any]) -> ast.Index:
        target, position = _values(children)
        return ast.Index(target, position, self._span(children))

    def pose_literal(self, children: list[Any]) -> ast.PoseLiteral:
        return ast.PoseLiteral(tuple(_values(children)), self._span(children))

    def field(self, children: list[Any]) -> ast.Field:
        name, value = _values(children)
        return ast.Field(str(name), value, self._tok(name))


#: The one builder: stateless (the file is :data:`_FILE`'s), shared by lark's parser and the runtime.
_BUILDER = _ToAst()
