"""Parse ``.rp`` text into the AST; the only module that imports lark.

Design:

* The grammar is ``grammar/rp.lark`` at the top of the checkout, shipped into
  the wheel as ``rplang/grammar/rp.lark``. An editable install imports the
  package from ``src/`` where no grammar lies, so :func:`grammar_path` falls
  back to the checkout's copy: both install modes read the live grammar.
* One LALR parser per process, built lazily; lark caches its tables on disk
  (``cache=True``), so start-up does not pay for the table construction.
* lark builds a tree with positions (``propagate_positions``), and a
  non-recursive transformer turns it into :mod:`rplang.ast` nodes, so deep
  nesting cannot exhaust Python's stack.
* Syntax errors become one :class:`~rplang.errors.RpSyntaxError` worded for a
  person: what was expected and after what ("expected ';' after the MOVE
  statement"), read off the parser's state at the failure, never a token dump.
"""

from __future__ import annotations

import math
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from lark import Lark, Token, Tree
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken
from lark.visitors import Transformer_NonRecursive, v_args

from rplang import ast
from rplang.errors import RpSyntaxError, Span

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
    packaged = resources.files("rplang").joinpath("grammar").joinpath("rp.lark")
    if packaged.is_file():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parents[2] / "grammar" / "rp.lark"
    if checkout.is_file():
        return checkout
    raise FileNotFoundError("rplang's grammar (rp.lark) is missing: reinstall the package (pip install .)")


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


@cache
def _lark() -> Lark:
    reserved = _ReservedWords()
    parser = Lark(
        grammar_path().read_text(encoding="utf-8"),
        parser="lalr",
        propagate_positions=True,
        maybe_placeholders=True,
        lexer_callbacks={"NAME": reserved},
        cache=True,
    )
    reserved.keywords = {
        t.pattern.value.upper(): t.name
        for t in parser.terminals
        if t.pattern.type == "str" and t.pattern.value.isalpha()
    }
    return parser


def parse(text: str, file: str = "<string>") -> ast.Module:
    """Parse a whole ``.rp`` file. Raises :class:`RpSyntaxError`."""
    try:
        tree = _lark().parse(text)
    except UnexpectedInput as error:
        raise _syntax_error(error, text, file) from None
    except RecursionError:  # pragma: no cover - lark's LALR loop does not recurse
        raise RpSyntaxError("the program is nested too deeply", Span(file, 1, 1, 1, 2)) from None
    module = _ToAst(file).transform(tree)
    assert isinstance(module, ast.Module)
    return module


# ---- tree to AST ------------------------------------------------------------------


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


def _present(children: list[Any]) -> list[Any]:
    """Children without lark's placeholders and kept punctuation."""
    return [c for c in children if c is not None and not (isinstance(c, Token) and c.type == "SEMICOLON")]


@v_args(meta=True)
class _ToAst(Transformer_NonRecursive):  # type: ignore[type-arg]
    def __init__(self, file: str) -> None:
        super().__init__()
        self.file = file

    def _span(self, meta: Any) -> Span:
        return Span(self.file, meta.line, meta.column, meta.end_line, meta.end_column)

    def _tok(self, token: Token) -> Span:
        return _token_span(self.file, token)

    # -- declarations
    def start(self, meta: Any, children: list[Any]) -> ast.Module:
        return ast.Module(self.file, tuple(children))

    def _routine(self, kind: str, meta: Any, children: list[Any]) -> ast.Routine:
        name, *rest = children
        params: tuple[ast.Param, ...] = rest[0] if len(rest) == 2 else ()
        body = rest[-1]
        return ast.Routine(kind, str(name), params, body, self._span(meta), self._tok(name))

    def program_decl(self, meta: Any, children: list[Any]) -> ast.Routine:
        return self._routine("PROGRAM", meta, children)

    def procedure_decl(self, meta: Any, children: list[Any]) -> ast.Routine:
        return self._routine("PROCEDURE", meta, children)

    def function_decl(self, meta: Any, children: list[Any]) -> ast.Routine:
        return self._routine("FUNCTION", meta, children)

    def params(self, meta: Any, children: list[Any]) -> tuple[ast.Param, ...]:
        return tuple(ast.Param(str(t), self._tok(t)) for t in children if t is not None)

    def const_decl(self, meta: Any, children: list[Any]) -> ast.Const:
        name, value = children
        return ast.Const("CONST", str(name), value, self._span(meta), self._tok(name))

    def pose_decl(self, meta: Any, children: list[Any]) -> ast.Const:
        name, value = children
        return ast.Const("POSE", str(name), value, self._span(meta), self._tok(name))

    def mapping_decl(self, meta: Any, children: list[Any]) -> ast.Mapping:
        name, *rows = children
        return ast.Mapping(str(name), tuple(rows), self._span(meta), self._tok(name))

    def mapping_row(self, meta: Any, children: list[Any]) -> ast.MappingRow:
        key, *values = _present(children)
        return ast.MappingRow(str(key).upper(), tuple(values), self._span(meta), self._tok(key))

    def row_list(self, meta: Any, children: list[Any]) -> ast.RowList:
        return ast.RowList(tuple(_present(children)), self._span(meta))

    def row_tuple(self, meta: Any, children: list[Any]) -> ast.RowTuple:
        return ast.RowTuple(tuple(children), self._span(meta))

    # -- statements
    def block(self, meta: Any, children: list[Any]) -> tuple[ast.Stmt, ...]:
        return tuple(children)

    def assign_stmt(self, meta: Any, children: list[Any]) -> ast.Assign:
        name, value = children
        return ast.Assign(str(name), value, self._span(meta), self._tok(name))

    def move_stmt(self, meta: Any, children: list[Any]) -> ast.Move:
        kind, target = children
        return ast.Move(str(kind).upper() if kind is not None else "PTP", target, self._span(meta))

    def move_kind(self, meta: Any, children: list[Any]) -> Token:
        token: Token = children[0]
        return token

    def if_stmt(self, meta: Any, children: list[Any]) -> ast.If:
        condition, then, otherwise = children
        return ast.If(condition, _as_body(then), None if otherwise is None else _as_body(otherwise), self._span(meta))

    def do_block(self, meta: Any, children: list[Any]) -> ast.DoWhile:
        body, condition = _present(children)
        return ast.DoWhile(body, condition, self._span(meta))

    def do_braceless(self, meta: Any, children: list[Any]) -> ast.DoWhile:
        *body, condition = _present(children)
        return ast.DoWhile(tuple(body), condition, self._span(meta))

    def while_stmt(self, meta: Any, children: list[Any]) -> ast.While:
        condition, body = children
        return ast.While(condition, body, self._span(meta))

    def for_stmt(self, meta: Any, children: list[Any]) -> ast.For:
        var, start, stop, step, body = children
        return ast.For(str(var), start, stop, step, body, self._span(meta), self._tok(var))

    def call_stmt(self, meta: Any, children: list[Any]) -> ast.CallStmt:
        return ast.CallStmt(children[0], self._span(meta))

    def return_stmt(self, meta: Any, children: list[Any]) -> ast.Return:
        return ast.Return(children[0] if children else None, self._span(meta))

    def wait_stmt(self, meta: Any, children: list[Any]) -> ast.Wait:
        return ast.Wait(children[0], self._span(meta))

    def print_stmt(self, meta: Any, children: list[Any]) -> ast.Print:
        return ast.Print(tuple(children), self._span(meta))

    def halt_stmt(self, meta: Any, children: list[Any]) -> ast.Halt:
        return ast.Halt(self._span(meta))

    # -- expressions
    def _binary(self, op: str, meta: Any, children: list[Any]) -> ast.Binary:
        left, token, right = children
        return ast.Binary(op, left, right, self._span(meta), self._tok(token))

    def or_op(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("OR", meta, children)

    def and_op(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("AND", meta, children)

    def not_op(self, meta: Any, children: list[Any]) -> ast.Unary:
        return ast.Unary("NOT", children[0], self._span(meta))

    def compare(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary(str(children[1]), meta, children)

    def add(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("+", meta, children)

    def sub(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("-", meta, children)

    def mul(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("*", meta, children)

    def div(self, meta: Any, children: list[Any]) -> ast.Binary:
        return self._binary("/", meta, children)

    def neg(self, meta: Any, children: list[Any]) -> ast.Expr:
        operand = children[1]
        span = self._span(meta)
        if isinstance(operand, ast.Number):  # fold "-10" so mapping rows see a constant
            return ast.Number(-operand.value, operand.unit, span)
        return ast.Unary("-", operand, span)

    def component(self, meta: Any, children: list[Any]) -> ast.Component:
        target, name = children
        return ast.Component(target, str(name), self._span(meta), self._tok(name))

    def quantity(self, meta: Any, children: list[Any]) -> ast.Number:
        number, unit = children
        value = float(number)
        unit_name = None
        if unit is not None:
            factor, unit_name = UNITS[str(unit).lower()]
            value *= factor
        return ast.Number(value, unit_name, self._span(meta))

    def string(self, meta: Any, children: list[Any]) -> ast.String:
        return ast.String(_unescape(str(children[0])[1:-1]), self._span(meta))

    def true(self, meta: Any, children: list[Any]) -> ast.Bool:
        return ast.Bool(True, self._span(meta))

    def false(self, meta: Any, children: list[Any]) -> ast.Bool:
        return ast.Bool(False, self._span(meta))

    def here(self, meta: Any, children: list[Any]) -> ast.Here:
        return ast.Here(self._span(meta))

    def var(self, meta: Any, children: list[Any]) -> ast.Var:
        return ast.Var(str(children[0]), self._span(meta))

    def call(self, meta: Any, children: list[Any]) -> ast.Call:
        name, *args = children
        return ast.Call(str(name), tuple(a for a in args if a is not None), self._span(meta), self._tok(name))

    def pose_literal(self, meta: Any, children: list[Any]) -> ast.PoseLiteral:
        return ast.PoseLiteral(tuple(c for c in children if c is not None), self._span(meta))

    def field(self, meta: Any, children: list[Any]) -> ast.Field:
        name, value = children
        return ast.Field(str(name), value, self._tok(name))


def _as_body(branch: Any) -> tuple[ast.Stmt, ...]:
    return branch if isinstance(branch, tuple) else (branch,)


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
    if not words:
        return "something else"
    return words[0] if len(words) == 1 else ", ".join(words[:-1]) + " or " + words[-1]


def _end_span(file: str, value: Any) -> Span | None:
    """A zero-width span just after ``value`` (a token or an AST/lark node)."""
    if isinstance(value, Token) and value.end_line is not None:
        return Span(file, value.end_line, value.end_column or 1, value.end_line, (value.end_column or 1) + 1)
    if isinstance(value, Tree) and not value.meta.empty:
        meta = value.meta
        return Span(file, meta.end_line, meta.end_column, meta.end_line, meta.end_column + 1)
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
        elif isinstance(value, Tree) and value.data == "call" and i == len(stack) - 1:
            return f"the call to '{value.children[0]}'"
    return None


def _in_braceless_do(stack: list[Any]) -> bool:
    kinds = [v.type for v in stack if isinstance(v, Token)]
    if "WHILE" not in kinds:
        return False
    before = kinds[: len(kinds) - 1 - kinds[::-1].index("WHILE")]
    return "DO" in before and "LBRACE" not in before[len(before) - 1 - before[::-1].index("DO") :]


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
