"""Parse ``.rp`` text into the AST; the only module that imports lark.

Design:

* The grammar is ``grammar/rp.lark`` at the top of the checkout, shipped into
  the wheel as ``rplang/grammar/rp.lark``. An editable install imports the
  package from ``src/`` where no grammar lies, so :func:`grammar_path` falls
  back to the checkout's copy: both install modes read the live grammar.
* One LALR parser per process, built lazily; lark caches its tables on disk
  (``cache=True``), so start-up does not pay for the table construction.
* The AST is built inside lark's LALR loop (an inline transformer with every
  token kept): no intermediate parse tree, no recursion, so deep nesting
  cannot exhaust Python's stack, and a node's span runs from its first token
  to its last.
* Syntax errors become one :class:`~rplang.errors.RpSyntaxError` worded for a
  person: what was expected and after what ("expected ';' after the MOVE
  statement"), read off the parser's state at the failure, never a token dump.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from rplang import ast
from rplang.errors import RpSyntaxError, Span
from rplang.resources import data_path

#: Units a number may carry, and the factor to the project's base units:
#: lengths in mm, angles in degrees, durations in seconds.
UNITS: dict[str, tuple[float, str]] = {
    "mm": (1.0, "mm"),
    "cm": (10.0, "mm"),
    "m": (1000.0, "mm"),
    "deg": (1.0, "deg"),
    "rad": (180.0 / math.pi, "deg"),
    "ms": (0.001, "s"),
    "s": (1.0, "s"),
}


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
        return Token.new_borrow_pos(keyword, token.value, token) if keyword else token


_lock = threading.Lock()


@cache
def _lark() -> tuple[Lark, _ToAst]:
    reserved = _ReservedWords()
    builder = _ToAst()
    parser = Lark(
        grammar_path().read_text(encoding="utf-8"),
        parser="lalr",
        keep_all_tokens=True,
        maybe_placeholders=True,
        transformer=builder,
        lexer_callbacks={"NAME": reserved},
        cache=True,
    )
    words = [t for t in parser.terminals if t.pattern.type == "str" and t.pattern.value.isalpha()]
    reserved.keywords = {t.pattern.value.upper(): t.name for t in words}
    _SYNTAX.update(reserved.keywords.values())
    return parser, builder


def parse(text: str, file: str = "<string>") -> ast.Module:
    """Parse a whole ``.rp`` file. Raises :class:`RpSyntaxError`."""
    parser, builder = _lark()
    with _lock:  # the builder knows the file name while it runs
        builder.file = file
        try:
            module = parser.parse(text)
        except UnexpectedInput as error:
            raise _syntax_error(error, text, file) from None
    assert isinstance(module, ast.Module)
    return module


# ---- building the AST while parsing ---------------------------------------------------
#
# The AST is built by lark's LALR loop itself (an inline transformer): no
# parse tree, no recursion, and no per-node position bookkeeping by lark.
# Every token is kept (keep_all_tokens), so a node's span runs from its
# first token to its last; punctuation and keywords are then dropped.

#: Token types that carry no value: punctuation here, keywords added when the parser is built.
_SYNTAX: set[str] = {
    "SEMICOLON", "LBRACE", "RBRACE", "LPAR", "RPAR", "LSQB", "RSQB", "COMMA", "COLON", "DOT", "EQUAL",
}  # fmt: skip


@dataclass(frozen=True, slots=True)
class _Block:
    statements: tuple[ast.Stmt, ...]
    span: Span


def _token_span(file: str, token: Token) -> Span:
    return Span(
        file,
        token.line or 1,
        token.column or 1,
        token.end_line or token.line or 1,
        token.end_column or (token.column or 1) + len(token),
    )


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


def _values(children: list[Any]) -> list[Any]:
    """Children without placeholders, punctuation and keywords."""
    return [c for c in children if c is not None and not (isinstance(c, Token) and c.type in _SYNTAX)]


def _body(value: Any) -> tuple[ast.Stmt, ...]:
    return value.statements if isinstance(value, _Block) else (value,)


class _ToAst:
    """lark callbacks, one per rule alias, each returning an AST node."""

    def __init__(self) -> None:
        self.file = "<string>"

    def _tok(self, token: Token) -> Span:
        return _token_span(self.file, token)

    def _span(self, children: list[Any]) -> Span:
        first = next(c for c in children if c is not None)
        last = next(c for c in reversed(children) if c is not None)
        a = self._tok(first) if isinstance(first, Token) else first.span
        b = self._tok(last) if isinstance(last, Token) else last.span
        return Span(self.file, a.line, a.column, b.end_line, b.end_column)

    # -- declarations
    def start(self, children: list[Any]) -> ast.Module:
        return ast.Module(self.file, tuple(children))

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
        key, *values = _values(children)
        return ast.MappingRow(str(key).upper(), tuple(values), self._span(children), self._tok(key))

    def row_list(self, children: list[Any]) -> ast.RowList:
        return ast.RowList(tuple(_values(children)), self._span(children))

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
        kind = str(values[0]).upper() if len(values) == 2 else "PTP"
        return ast.Move(kind, values[-1], self._span(children))

    def move_kind(self, children: list[Any]) -> Token:
        token: Token = children[0]
        return Token.new_borrow_pos("MOVE_KIND", str(token), token)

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

    def pose_literal(self, children: list[Any]) -> ast.PoseLiteral:
        return ast.PoseLiteral(tuple(_values(children)), self._span(children))

    def field(self, children: list[Any]) -> ast.Field:
        name, value = _values(children)
        return ast.Field(str(name), value, self._tok(name))


# ---- syntax errors in words ---------------------------------------------------------

_PUNCTUATION = {
    "SEMICOLON": "';'",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "LPAR": "'('",
    "RPAR": "')'",
    "LSQB": "'['",
    "RSQB": "']'",
    "COMMA": "','",
    "COLON": "':'",
    "DOT": "'.'",
    "EQUAL": "'='",
    "PLUS": "'+'",
    "MINUS": "'-'",
    "STAR": "'*'",
    "SLASH": "'/'",
    "COMP_OP": "a comparison",
    "NAME": "a name",
    "NUMBER": "a number",
    "STRING": "a string",
    "UNIT": "a unit",
    "$END": "the end of the file",
}
_EXPRESSION_START = {"NAME", "NUMBER", "LPAR", "MINUS"}
_STATEMENT_START = {"MOVE", "IF", "DO", "WHILE", "FOR", "RETURN", "WAIT", "PRINT", "HALT"}
_DECLARATION_START = {"PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING"}
_STATEMENT_NAMES = {
    "MOVE": "the MOVE statement",
    "WAIT": "the WAIT statement",
    "PRINT": "the PRINT statement",
    "RETURN": "the RETURN statement",
    "HALT": "HALT",
    "CONST": "the CONST declaration",
    "POSE": "the POSE declaration",
}


def _word(terminal: str) -> str:
    return _PUNCTUATION.get(terminal, terminal)


def _describe_token(token: Token) -> str:
    if token.type == "$END":
        return "end of file"
    if token.type == "NAME":
        return f"name '{token}'"
    if token.type == "NUMBER":
        return f"number {token}"
    if token.type == "STRING":
        return f"string {token}"
    if token.type in _PUNCTUATION:
        return f"'{token}'"
    return f"keyword {str(token).upper()}"


def _expected_words(expected: set[str]) -> str:
    words: list[str] = []
    rest = set(expected)
    if rest >= _EXPRESSION_START:
        words.append("an expression")
        rest -= _EXPRESSION_START | {"STRING", "TRUE", "FALSE", "HERE", "LBRACE", "NOT"}
    if {"MOVE", "IF"} <= rest:
        words.append("a statement")
        rest -= _STATEMENT_START | {"NAME"}
    if {"PROGRAM", "PROCEDURE"} <= rest:
        words.append("a declaration (PROGRAM, PROCEDURE, FUNCTION, CONST, POSE or MAPPING)")
        rest -= _DECLARATION_START
    words.extend(sorted(_word(t) for t in rest))
    if not words or len(words) > 6:  # a merged LALR state: a long list helps nobody
        return "something else here"
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def _end_span(file: str, value: Any) -> Span | None:
    """A zero-width span just after ``value`` (a token or an AST/lark node)."""
    if isinstance(value, Token) and value.end_line is not None:
        return Span(file, value.end_line, value.end_column or 1, value.end_line, (value.end_column or 1) + 1)
    span = getattr(value, "span", None)
    if isinstance(span, Span):
        return Span(file, span.end_line, span.end_column, span.end_line, span.end_column + 1)
    return None


def _context(stack: list[Any]) -> str | None:
    """Name the construct being parsed from lark's value stack, innermost first."""
    for i in range(len(stack) - 1, -1, -1):
        value = stack[i]
        if isinstance(value, Token):
            kind = value.type
            if kind in _STATEMENT_NAMES:
                return _STATEMENT_NAMES[kind]
            if kind == "EQUAL" and i > 0 and isinstance(stack[i - 1], Token) and stack[i - 1].type == "NAME":
                before = stack[i - 2] if i > 1 else None
                if isinstance(before, Token) and before.type in ("CONST", "POSE", "FOR"):
                    continue
                return f"the assignment to '{stack[i - 1]}'"
            if kind in ("LBRACE", "SEMICOLON", "RBRACE", "THEN", "ELSE", "DO"):
                break
        elif isinstance(value, ast.Call) and i == len(stack) - 1:
            return f"the call to '{value.name}'"
    return None


def _in_braceless_do(stack: list[Any]) -> bool:
    kinds = [v.type for v in stack if isinstance(v, Token)]
    if "WHILE" not in kinds:
        return False
    before = kinds[: len(kinds) - 1 - kinds[::-1].index("WHILE")]
    return "DO" in before and "LBRACE" not in before[len(before) - 1 - before[::-1].index("DO") :]


def _rightmost(value: Any) -> Any:
    """The last leaf of an expression: where a unit written after it would attach."""
    while isinstance(value, ast.Binary | ast.Unary):
        value = value.right if isinstance(value, ast.Binary) else value.operand
    return value


def _unclosed_brace(stack: list[Any]) -> Token | None:
    for value in reversed(stack):
        if isinstance(value, Token) and value.type == "LBRACE":
            return value
    return None


def _syntax_error(error: UnexpectedInput, text: str, file: str) -> RpSyntaxError:
    if isinstance(error, UnexpectedCharacters):
        span = Span(file, error.line, error.column, error.line, error.column + 1)
        rest = text[error.pos_in_stream :]
        if rest.startswith("/*"):
            return RpSyntaxError("unterminated comment: '/*' has no closing '*/'", span)
        if rest.startswith('"'):
            return RpSyntaxError("unterminated string: '\"' has no closing '\"' on this line", span)
        return RpSyntaxError(f"unexpected character {rest[:1]!r}", span)
    if isinstance(error, UnexpectedToken):
        token = error.token
        if token.type == "SLASH" and text[token.end_pos : token.end_pos + 1] == "*":
            span = _token_span(file, token)
            return RpSyntaxError("unterminated comment: '/*' has no closing '*/'", span)
        return _unexpected_token(error, file)
    if isinstance(error, UnexpectedEOF):  # pragma: no cover - LALR reports EOF as a token
        line = text.count("\n") + 1
        return RpSyntaxError("unexpected end of file", Span(file, line, 1, line, 2))
    return RpSyntaxError(str(error), None)  # pragma: no cover


def _unexpected_token(error: UnexpectedToken, file: str) -> RpSyntaxError:
    token: Token = error.token
    stack: list[Any] = list(error.state.value_stack) if error.state is not None else []
    expected = {t for t in error.expected if not t.startswith("__")}
    at = _token_span(file, token) if token.type != "$END" else None
    previous = _end_span(file, stack[-1]) if stack else None

    if token.type == "$END":
        brace = _unclosed_brace(stack)
        if brace is not None and "RBRACE" in expected | {"RBRACE"}:
            return RpSyntaxError("unclosed '{': expected '}' before the end of the file", _token_span(file, brace))
        return RpSyntaxError(f"unexpected end of file; expected {_expected_words(expected)}", previous)

    if token.type == "LBRACE" and _in_braceless_do(stack):
        return RpSyntaxError(
            "a braceless DO body ends at its WHILE, so this '{' cannot follow; "
            "for a WHILE loop inside a DO, write DO { ... } WHILE",
            at,
        )
    last = stack[-1] if stack else None
    if (
        isinstance(last, Token)
        and last.type.isalpha()
        and last.type.isupper()
        and str(last).isalpha()
        and last.type not in ("NAME", "NUMBER", "STRING", "UNIT")
        and token.type in ("EQUAL", "LPAR")
    ):
        return RpSyntaxError(f"'{last}' is a keyword and cannot be used as a name", _token_span(file, last))
    tail = _rightmost(last)
    if isinstance(tail, ast.Number) and tail.unit is None and token.type == "NAME" and token.line == tail.span.line:
        units = ", ".join(UNITS)
        return RpSyntaxError(f"unknown unit '{token}' (units are {units})", at)
    before = stack[-2] if len(stack) > 1 else None
    if token.type == "COMP_OP" and isinstance(before, Token) and before.type == "COMP_OP":
        return RpSyntaxError("comparisons cannot be chained: write a < b AND b < c", at)
    if token.type == "EQUAL" and isinstance(last, Token) and last.type == "EQUAL":
        return RpSyntaxError("a comparison ('==') is not a statement; to assign, write a single '='", at)
    if "SEMICOLON" in expected:
        context = _context(stack) or "the statement"
        if previous is not None and token.line is not None and token.line > previous.line:
            return RpSyntaxError(f"expected ';' after {context}", previous)
        return RpSyntaxError(
            f"unexpected {_describe_token(token)} in {context}; expected {_expected_words(expected)}", at
        )
    if "THEN" in expected:
        return RpSyntaxError(f"expected THEN after the IF condition, found {_describe_token(token)}", at)
    if expected == {"LPAR"} and stack and isinstance(stack[-1], Token) and stack[-1].type == "NAME":
        return RpSyntaxError(f"expected '(' after '{stack[-1]}', found {_describe_token(token)}", at)
    if token.type in _DECLARATION_START and "RBRACE" in expected:
        brace = _unclosed_brace(stack)
        where = f" (the '{{' at {brace.line}:{brace.column} is not closed)" if brace is not None else ""
        return RpSyntaxError(f"unexpected keyword {str(token).upper()} inside a block{where}", at)
    if token.type == "WHILE" and "WHILE" not in expected:
        return RpSyntaxError("a WHILE loop cannot stand in a braceless DO body; use DO { ... } WHILE", at)
    return RpSyntaxError(f"unexpected {_describe_token(token)}; expected {_expected_words(expected)}", at)
