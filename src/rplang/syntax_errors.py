"""Syntax errors in words: a failure of lark's parser, named as the mistake a person made.

:data:`MISTAKES` is a table of labelled examples, of the kind lark's
``match_examples`` takes: each entry names one mistake, lists malformed
programs that make it, says how to recognise it in the parser's situation at
the failure (the token, what the parser expected there, the values on its
stack) and how to word it: what was expected and after what ("expected ';'
after the MOVE statement"), never a token dump. The first entry that
recognises the situation words the error; the last recognises every one.
``tests/test_syntax_errors.py`` parses every example and checks that its own
entry words it, so the table and its examples cannot drift apart.

Why not ``match_examples`` itself: it matches an example only at the same
LALR state *and the same stack depth*, so "missing ';'" alone would need an
example for every kind of expression end at every nesting depth, and any
state without one would fall back to a token dump. The recognisers
generalise where the states do not; the examples keep them honest.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from lark import Token
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken

from rplang import ast
from rplang.errors import RpSyntaxError, Span
from rplang.lalr import token_span as token_span  # where a token lies, lark's or the runtime's
from rplang.suggestions import suggest
from rplang.units import UNITS

_PUNCTUATION = {
    "SEMICOLON": "';'", "LBRACE": "'{'", "RBRACE": "'}'", "LPAR": "'('", "RPAR": "')'", "LSQB": "'['",
    "INDEX_LSQB": "'['", "RSQB": "']'", "COMMA": "','", "COLON": "':'", "DOT": "'.'", "EQUAL": "'='",
    "PLUS": "'+'", "MINUS": "'-'", "STAR": "'*'", "SLASH": "'/'", "COMP_OP": "a comparison", "NAME": "a name",
    "NUMBER": "a number", "STRING": "a string", "UNIT": "a unit", "$END": "the end of the file",
}  # fmt: skip
_EXPRESSION_START = {"NAME", "NUMBER", "LPAR", "MINUS"}
_STATEMENT_START = {"MOVE", "IF", "DO", "WHILE", "FOR", "RETURN", "WAIT", "PRINT", "HALT", "TRY", "RETRY", "RAISE"}
_DECLARATION_START = {"PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING"}
_STATEMENT_NAMES = {
    "MOVE": "the MOVE statement",
    "WAIT": "the WAIT statement",
    "PRINT": "the PRINT statement",
    "RETURN": "the RETURN statement",
    "RETRY": "the RETRY statement",
    "RAISE": "the RAISE statement",
    "IMPORT": "the IMPORT",
    "HALT": "HALT",
    "CONST": "the CONST declaration",
    "POSE": "the POSE declaration",
}


@dataclass(frozen=True, slots=True)
class Situation:
    """The parser's state at a failure, as the recognisers see it.

    ``token`` is ``None`` when the lexer failed (no token matches at
    ``text[pos]``); ``line`` and ``column`` are where the failure is.
    """

    text: str
    file: str
    pos: int
    line: int
    column: int
    token: Token | None = None
    expected: frozenset[str] = frozenset()
    stack: Sequence[Any] = ()

    @property
    def kind(self) -> str:
        """The failing token's type, or ``""`` for a lexer failure."""
        return self.token.type if self.token is not None else ""

    @property
    def last(self) -> Any:
        return self.stack[-1] if self.stack else None

    @property
    def before(self) -> Any:
        return self.stack[-2] if len(self.stack) > 1 else None

    @property
    def at(self) -> Span | None:
        """The failing token's span (none at the end of the file)."""
        if self.token is None:
            return Span(self.file, self.line, self.column, self.line, self.column + 1)
        return token_span(self.file, self.token) if self.token.type != "$END" else None

    @property
    def previous(self) -> Span | None:
        """A zero-width span just after the last value the parser took."""
        return _end_span(self.file, self.last) if self.stack else None


@dataclass(frozen=True, slots=True)
class Mistake:
    """One entry of the table: a labelled mistake, its examples, how to see it and how to word it."""

    label: str
    examples: tuple[str, ...]
    applies: Callable[[Situation], bool]
    word: Callable[[Situation], tuple[str, Span | None]]


def syntax_error(error: UnexpectedInput, text: str, file: str) -> RpSyntaxError:
    """The worded :class:`RpSyntaxError` for a lark failure on ``text``."""
    return explain(error, text, file)[1]


def explain(error: UnexpectedInput, text: str, file: str) -> tuple[Mistake, RpSyntaxError]:
    """Which mistake of :data:`MISTAKES` ``error`` is, and its error."""
    situation = _situation(error, text, file)
    mistake = next(m for m in MISTAKES if m.applies(situation))
    message, span = mistake.word(situation)
    return mistake, RpSyntaxError(message, span)


def _situation(error: UnexpectedInput, text: str, file: str) -> Situation:
    if isinstance(error, UnexpectedCharacters):
        return Situation(text, file, error.pos_in_stream or 0, error.line, error.column)
    if isinstance(error, UnexpectedToken):
        token: Token = error.token
        stack: list[Any] = list(error.state.value_stack) if error.state is not None else []
        expected = frozenset(t for t in error.expected if not t.startswith("__"))
        return Situation(text, file, token.start_pos or 0, token.line or 1, token.column or 1, token, expected, stack)
    # LALR reports the end of the file as a token; an UnexpectedEOF is worded as the end all the same.
    line = text.count("\n") + 1  # pragma: no cover
    return Situation(text, file, len(text), line, 1, Token("$END", ""))  # pragma: no cover


# ---- words ----------------------------------------------------------------------------


def _word(terminal: str) -> str:
    return _PUNCTUATION.get(terminal, terminal)


#: The longest token text quoted in a message; a longer one is cut with "…".
MAX_QUOTED = 40


def _cut(text: str) -> str:
    """Program text quoted in a message, cut at :data:`MAX_QUOTED` characters."""
    return str(text) if len(text) <= MAX_QUOTED else str(text)[:MAX_QUOTED] + "…"


def _describe_token(token: Token) -> str:
    if token.type == "$END":
        return "end of file"
    text = _cut(token)
    if token.type == "NAME":
        return f"name '{text}'"
    if token.type == "NUMBER":
        return f"number {text}"
    if token.type == "STRING":
        return f"string {text}"
    if token.type in _PUNCTUATION:
        return f"'{token}'"
    return f"keyword {str(token).upper()}"


def _expected_words(expected: frozenset[str]) -> str:
    words: list[str] = []
    rest = set(expected)
    if rest >= _EXPRESSION_START:
        words.append("an expression")
        rest -= _EXPRESSION_START | {"STRING", "TRUE", "FALSE", "HERE", "LBRACE", "LSQB", "NOT"}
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
    """A zero-width span just after ``value`` (a token or an AST node)."""
    if isinstance(value, Token) and value.end_line is not None:
        return Span(file, value.end_line, value.end_column or 1, value.end_line, (value.end_column or 1) + 1)
    span = getattr(value, "span", None)
    if isinstance(span, Span):
        return Span(file, span.end_line, span.end_column, span.end_line, span.end_column + 1)
    return None


def _context(stack: Sequence[Any]) -> str | None:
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
                return f"the assignment to '{_cut(stack[i - 1])}'"
            if kind in ("LBRACE", "SEMICOLON", "RBRACE", "THEN", "ELSE", "DO"):
                break
        elif isinstance(value, ast.Call) and i == len(stack) - 1:
            return f"the call to '{_cut(value.name)}'"
    return None


def _in_braceless_do(stack: Sequence[Any]) -> bool:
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


def _is_token(value: Any, kind: str) -> bool:
    return isinstance(value, Token) and value.type == kind


def _after_kind(stack: Sequence[Any]) -> bool:
    """The stack ends ``ON ERROR KIND``: what follows is the handler's block."""
    return len(stack) >= 2 and _is_token(stack[-1], "NAME") and _is_token(stack[-2], "ERROR")


def _after_handler(stack: Sequence[Any]) -> bool:
    """The stack ends with a TRY's handler: ``ON ERROR [KIND] { … }``."""
    if not stack or isinstance(stack[-1], Token):
        return False
    return _is_token(stack[-2] if len(stack) > 1 else None, "ERROR") or _after_kind(stack[:-1])


def _unclosed_brace(stack: Sequence[Any]) -> Token | None:
    for value in reversed(stack):
        if isinstance(value, Token) and value.type == "LBRACE":
            return value
    return None


def _is_keyword(value: Any) -> bool:
    return (
        isinstance(value, Token)
        and value.type.isalpha()
        and value.type.isupper()
        and str(value).isalpha()
        and value.type not in ("NAME", "NUMBER", "STRING", "UNIT")
    )


#: What each reserved word is for, as the message for one written as a name says it (issue 19: a user who
#: wrote ``step = 3`` needs to know why the name is taken, not which token the parser expected).
KEYWORD_ROLES = {
    "PROGRAM": "PROGRAM declarations", "PROCEDURE": "PROCEDURE declarations", "FUNCTION": "FUNCTION declarations",
    "CONST": "CONST declarations", "POSE": "POSE declarations", "MAPPING": "MAPPING declarations",
    "IMPORT": "IMPORT of a library file", "MOVE": "the MOVE statement", "LIN": "MOVE LIN", "PTP": "MOVE PTP",
    "UNTIL": "MOVE … UNTIL", "IF": "IF … THEN … ELSE", "THEN": "IF … THEN … ELSE", "ELSE": "IF … THEN … ELSE",
    "DO": "DO … WHILE loops", "WHILE": "WHILE and DO … WHILE loops", "FOR": "FOR loops", "TO": "TO in FOR loops",
    "STEP": "STEP in FOR loops", "IN": "IN in FOR … IN loops", "RETURN": "the RETURN statement",
    "WAIT": "the WAIT statement", "PRINT": "the PRINT statement", "HALT": "the HALT statement",
    "TRY": "TRY … ON ERROR", "ON": "ON ERROR after a TRY block", "ERROR": "ON ERROR after a TRY block",
    "RETRY": "RETRY in an ON ERROR handler", "RAISE": "the RAISE statement", "TRUE": "a truth value",
    "FALSE": "a truth value", "HERE": "HERE, the robot's current pose", "AND": "the operator AND",
    "OR": "the operator OR", "NOT": "the operator NOT",
}  # fmt: skip
#: What may follow a name where an expression is expected: a keyword followed by one of them was meant as a name.
_AFTER_A_NAME = re.compile(r"\s*(?:[;,)\]+\-*/<>.\[]|[=!]=)")
_ASSIGNMENT = re.compile(r"\s*=(?!=)")


def _reserved(word: str) -> str:
    """``'step' is a reserved word (STEP in FOR loops); choose another name``."""
    return f"'{_cut(word)}' is a reserved word ({KEYWORD_ROLES[word.upper()]}); choose another name"


def _keyword_as_name(s: Situation) -> Token | None:
    """The keyword written where a name belongs, if the failure is one.

    Either the parser took the keyword and failed at the ``=`` or ``(`` after it (``while = 1``), or it failed
    at the keyword itself in a slot only a name fills (``PROCEDURE step(``, ``FOR to = …``), at the start of a
    statement that assigns to it (``step = 3``), or in an expression, followed by what follows a name
    (``x = step + 1``).
    """
    if _is_keyword(s.last) and s.kind in ("EQUAL", "LPAR") and str(s.last).upper() in KEYWORD_ROLES:
        return s.last  # type: ignore[no-any-return]
    token = s.token
    if token is None or token.type not in KEYWORD_ROLES or token.end_pos is None:
        return None
    after = s.text[token.end_pos :]
    name_slot = "NAME" in s.expected and not s.expected & {"NUMBER", "LBRACE", "MOVE", "PROGRAM"}  # not a statement
    assigned = {"MOVE", "IF"} <= s.expected and _ASSIGNMENT.match(after) is not None
    used = s.expected >= _EXPRESSION_START and _AFTER_A_NAME.match(after) is not None
    return token if name_slot or assigned or used else None


#: The keywords a statement starts with: a name near one of them, where a statement begins, is a misspelling.
STATEMENT_KEYWORDS = ("MOVE", "IF", "DO", "WHILE", "FOR", "RETURN", "WAIT", "PRINT", "HALT", "TRY", "RETRY", "RAISE")


def _statement_head(s: Situation) -> tuple[str, Span] | None:
    """The name a failed statement starts with: ``WHLIE`` of ``WHLIE x``, or of the "call" ``WHLIE (x) {`` or
    ``WHLIE (x) y = 1;`` (a call followed on its own line by more than ';': a keyword's condition)."""
    last = s.last
    if isinstance(last, Token) and last.type == "NAME" and s.kind not in ("LPAR", "EQUAL"):
        return str(last), token_span(s.file, last)
    if isinstance(last, ast.Call) and (
        s.kind == "LBRACE"
        or (s.token is not None and s.token.line == last.span.end_line and not _declared(s.text, last.name))
    ):
        return last.name, replace(last.name_span, file=s.file)  # the node's file is the parse's own
    return None


def _declared(text: str, name: str) -> bool:
    """The program declares a routine ``name``: a call of it that lacks its ';' is no misspelt keyword."""
    return re.search(rf"\b(?:FUNCTION|PROCEDURE)\s+{re.escape(name)}\s*\(", text, re.IGNORECASE) is not None


def _misspelt_keyword(s: Situation) -> str | None:
    head = _statement_head(s)
    if head is None or head[0].upper() in STATEMENT_KEYWORDS or not _starts_statement(s.text, head[1]):
        return None
    return suggest(head[0].upper(), STATEMENT_KEYWORDS) or None


def _starts_statement(text: str, span: Span) -> bool:
    """Nothing but a line break, '{', '}' or ';' before ``span`` on its line: a statement may start there."""
    lines = text.split("\n")
    before = lines[span.line - 1][: span.column - 1].rstrip() if span.line <= len(lines) else ""
    return before == "" or before[-1] in "{};"


def _misspelt_keyword_words(s: Situation) -> tuple[str, Span | None]:
    head = _statement_head(s)
    assert head is not None
    return f"'{head[0]}' is not a keyword{_misspelt_keyword(s)}", head[1]


def _after_unitless_number(s: Situation) -> bool:
    tail = _rightmost(s.last)
    return (
        isinstance(tail, ast.Number)
        and tail.unit is None
        and s.kind == "NAME"
        and s.token is not None
        and s.token.line == tail.span.line
    )


def _semicolon(s: Situation) -> tuple[str, Span | None]:
    assert s.token is not None
    context = _context(s.stack) or "the statement"
    previous = s.previous
    if previous is not None and s.token.line is not None and s.token.line > previous.line:
        return f"expected ';' after {context}", previous
    return f"unexpected {_describe_token(s.token)} in {context}; expected {_expected_words(s.expected)}", s.at


def _inside_block(s: Situation) -> tuple[str, Span | None]:
    brace = _unclosed_brace(s.stack)
    where = f" (the '{{' at {brace.line}:{brace.column} is not closed)" if brace is not None else ""
    return f"unexpected keyword {str(s.token).upper()} inside a block{where}", s.at


def _unclosed_at_end(s: Situation) -> tuple[str, Span | None]:
    brace = _unclosed_brace(s.stack)
    assert brace is not None
    return "unclosed '{': expected '}' before the end of the file", token_span(s.file, brace)


def _spaced_after_value(s: Situation) -> bool:
    """The failing token follows a name, a call, an index or a list on its line, after a space."""
    last = s.last
    if not isinstance(last, ast.Var | ast.Call | ast.Index | ast.ListLiteral | ast.Component):
        return False
    line = s.text.split("\n")[s.line - 1] if s.line <= s.text.count("\n") + 1 else ""
    gap = line[last.span.end_column - 1 : s.column - 1] if last.span.end_line == s.line else ""
    return gap != "" and gap.isspace()


def _tok(s: Situation) -> Token:
    assert s.token is not None
    return s.token


# ---- the table --------------------------------------------------------------------------

MISTAKES: tuple[Mistake, ...] = (
    Mistake(
        "unterminated comment",
        ("PROGRAM p() { }\n/* never closed", "PROGRAM p() {\n  /* never closed\n}"),
        lambda s: s.kind in ("", "SLASH") and s.text.startswith("/*", s.pos),
        lambda s: ("unterminated comment: '/*' has no closing '*/'", s.at),
    ),
    Mistake(
        "unterminated string",
        ('PROGRAM p() {\n  PRINT "no end;\n}',),
        lambda s: s.token is None and s.text.startswith('"', s.pos),
        lambda s: ("unterminated string: '\"' has no closing '\"' on this line", s.at),
    ),
    Mistake(
        "bad character",
        ("PROGRAM p() {\n  x = 1 # 2;\n}",),
        lambda s: s.token is None,
        lambda s: (f"unexpected character {s.text[s.pos : s.pos + 1]!r}", s.at),
    ),
    Mistake(
        "unclosed brace at the end",
        ("PROGRAM main() {\n  MOVE HERE;\n",),
        lambda s: s.kind == "$END" and _unclosed_brace(s.stack) is not None,
        _unclosed_at_end,
    ),
    Mistake(
        "unexpected end of file",
        ("CONST k = 2",),
        lambda s: s.kind == "$END",
        lambda s: (f"unexpected end of file; expected {_expected_words(s.expected)}", s.previous),
    ),
    Mistake(
        "brace after a braceless DO body",
        ("PROGRAM p() {\n  DO x = 1; WHILE x < 2 { }\n}",),
        lambda s: s.kind == "LBRACE" and _in_braceless_do(s.stack),
        lambda s: (
            "a braceless DO body ends at its WHILE, so this '{' cannot follow; "
            "for a WHILE loop inside a DO, write DO { ... } WHILE",
            s.at,
        ),
    ),
    Mistake(
        "keyword as a name",
        (
            "PROGRAM p() {\n  while = 1;\n}",
            "PROGRAM p() { x = 1; halt = 2; }",
            "PROGRAM p() {\n  step = 3;\n}",
            "PROGRAM p() { x = step + 1; }",
            "PROGRAM p() { PRINT in; }",
            "PROCEDURE on(x) { }",
            "PROCEDURE f(a, step) { }",
            "PROGRAM p() { FOR to = 1 TO 3 { } }",
            "CONST error = 1;",
            "PROGRAM p() { mapping = 1; }",
        ),
        lambda s: _keyword_as_name(s) is not None,
        lambda s: (_reserved(str(_keyword_as_name(s))), token_span(s.file, _keyword_as_name(s))),
    ),
    Mistake(
        "misspelt keyword",
        (
            "PROGRAM p() {\n  WHLIE (x < 3) {\n  }\n}",
            "PROGRAM p() {\n  WHLIE (TRUE) x = 1;\n}",
            "PROGRAM p() {\n  WHLIE x < 3 DO\n}",
            "PROGRAM p() { MOEV HERE; }",
        ),
        lambda s: _misspelt_keyword(s) is not None,
        lambda s: _misspelt_keyword_words(s),
    ),
    Mistake(
        "unknown unit",
        ("PROGRAM p() {\n  x = 2 km;\n}", "CONST k = 1 + 2 inch;"),
        _after_unitless_number,
        lambda s: (f"unknown unit '{_cut(_tok(s))}' (units are {', '.join(UNITS)})", s.at),
    ),
    Mistake(
        "chained comparison",
        ("PROGRAM p() {\n  IF 1 < x < 3 THEN HALT;\n}",),
        lambda s: s.kind == "COMP_OP" and isinstance(s.before, Token) and s.before.type == "COMP_OP",
        lambda s: ("comparisons cannot be chained: write a < b AND b < c", s.at),
    ),
    Mistake(
        "comparison as a statement",
        ("PROGRAM p() {\n  x == 1;\n}",),
        lambda s: s.kind == "EQUAL" and isinstance(s.last, Token) and s.last.type == "EQUAL",
        lambda s: ("a comparison ('==') is not a statement; to assign, write a single '='", s.at),
    ),
    Mistake(
        "assignment to a list's item",
        ("PROGRAM p() {\n  items[1] = 5;\n}", "PROGRAM p() { items[1][2] = 5; }"),
        lambda s: s.kind == "INDEX_LSQB" and s.expected == {"EQUAL", "LPAR"},
        lambda s: (
            "a list's item cannot be assigned: lists are immutable; build the new list (append returns one)",
            s.at,
        ),
    ),
    Mistake(
        "space before an index",
        ("PROGRAM p() {\n  PRINT items [1];\n}", "PROGRAM p() { x = f(2) [1]; }"),
        lambda s: s.kind == "LSQB" and _spaced_after_value(s),
        lambda s: ("an index's '[' touches what it indexes (items[1]): a '[' after a space starts a list", s.at),
    ),
    Mistake(
        "IMPORT after a declaration",
        ('PROGRAM p() { }\nIMPORT "lib.rp";',),
        lambda s: s.kind == "IMPORT",
        lambda s: ("IMPORT comes before the file's declarations: move it to the top of the file", s.at),
    ),
    Mistake(
        "IMPORT without a quoted path",
        ("IMPORT lib;", "IMPORT std.search;"),
        lambda s: s.expected == {"STRING"} and isinstance(s.last, Token) and s.last.type == "IMPORT",
        lambda s: ('IMPORT takes the file\'s path in quotes, relative to this file: IMPORT "lib/search.rp";', s.at),
    ),
    Mistake(
        "TRY without ON ERROR",
        ("PROGRAM p() {\n  TRY { HALT; }\n}", "PROGRAM p() { TRY { } ON { } }"),
        lambda s: bool(s.expected) and s.expected <= {"ON", "ERROR"},
        lambda s: (f"expected ON ERROR after the TRY block, found {_describe_token(_tok(s))}", s.at),
    ),
    Mistake(
        "a second handler or kind",
        (
            "PROGRAM p() {\n  TRY { HALT; } ON ERROR SENSOR { } ON ERROR USER { }\n}",
            "PROGRAM p() {\n  TRY { HALT; } ON ERROR { }\n  ON ERROR USER { }\n}",
            "PROGRAM p() { TRY { HALT; } ON ERROR USER, SENSOR { } }",
        ),
        lambda s: (s.kind == "ON" and _after_handler(s.stack)) or (s.kind == "COMMA" and _after_kind(s.stack)),
        lambda s: (
            "a TRY has one ON ERROR handler, for one kind or (without a kind) for every kind: "
            "to handle two kinds, nest one TRY in another (a kind each), or leave the kind out and test errorKind()",
            s.at,
        ),
    ),
    Mistake(
        "missing ';'",
        ("PROGRAM p() {\n  x = 1\n  y = 2;\n}", "PROGRAM p() {\n  MOVE HERE\n}", "PROGRAM p() { PRINT 1 2; }"),
        lambda s: "SEMICOLON" in s.expected,
        _semicolon,
    ),
    Mistake(
        "missing THEN",
        ("PROGRAM p() {\n  IF x > 1 HALT;\n}",),
        lambda s: "THEN" in s.expected,
        lambda s: (f"expected THEN after the IF condition, found {_describe_token(_tok(s))}", s.at),
    ),
    Mistake(
        "missing parameter list",
        ("PROGRAM main {\n}",),
        lambda s: s.expected == {"LPAR"} and isinstance(s.last, Token) and s.last.type == "NAME",
        lambda s: (f"expected '(' after '{_cut(s.last)}', found {_describe_token(_tok(s))}", s.at),
    ),
    Mistake(
        "declaration inside a block",
        ("PROGRAM p() {\n  MOVE HERE;\n\nPROGRAM q() { }",),
        lambda s: s.kind in _DECLARATION_START and "RBRACE" in s.expected,
        _inside_block,
    ),
    Mistake(
        "WHILE loop in a braceless DO body",
        ("PROGRAM p() {\n  DO FOR i = 1 TO 2 WHILE x\n}",),
        lambda s: s.kind == "WHILE" and "WHILE" not in s.expected,
        lambda s: ("a WHILE loop cannot stand in a braceless DO body; use DO { ... } WHILE", s.at),
    ),
    Mistake(
        "unexpected token",
        ("x = 1;", "PROGRAM p() { x = ; }"),
        lambda s: True,
        lambda s: (f"unexpected {_describe_token(_tok(s))}; expected {_expected_words(s.expected)}", s.at),
    ),
)
