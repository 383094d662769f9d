"""The words of ``.rp`` text, comments included, for the formatter and the editor.

The parser (lark) drops comments and stops at the first bad character; the
formatter must keep every comment, and an editor colours text that is half
typed. So this is a small hand-written tokeniser of its own: it never fails
(a character the language does not know becomes an ``error`` token and
tokenising goes on), and it follows ``grammar/rp.lark`` exactly in what it
splits where — ``tests/test_lexis.py`` checks its keywords and units against
the grammar and the parser, so the two cannot drift apart unnoticed.

Positions are 1-based lines and columns counted in characters, end
exclusive, as in :class:`~rplang.errors.Span`.
"""

from __future__ import annotations

import re

from rplang.records import record

#: The reserved words (case-insensitive), as the grammar spells them.
KEYWORDS = frozenset(
    ("PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING", "MOVE", "LIN", "PTP", "IF", "THEN", "ELSE", "DO",
     "WHILE", "FOR", "TO", "STEP", "RETURN", "WAIT", "PRINT", "HALT", "NOT", "TRUE", "FALSE", "HERE", "AND", "OR",
     "UNTIL", "IMPORT", "TRY", "ON", "ERROR", "RETRY", "RAISE", "IN")
)  # fmt: skip
#: Units a number may carry (lower case; written in any case).
UNITS = frozenset({"mm", "cm", "m", "deg", "rad", "ms", "s"})

_PATTERN = re.compile(
    r"""
    (?P<space>[ \t\r\n\f]+)
  | (?P<comment>//[^\n]*|/\*(?:.|\n)*?\*/)
  | (?P<open_comment>/\*(?:.|\n)*)
  | (?P<string>"(?:[^"\\\n]|\\.)*")
  | (?P<open_string>"[^\n]*)
  | (?P<number>(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?)
  | (?P<word>[A-Za-z_][A-Za-z0-9_]*)
  | (?P<operator><=|>=|==|!=|<|>|\+|-|\*|/)
  | (?P<punctuation>[(){}\[\],;:.=])
  | (?P<error>.)
    """,
    re.VERBOSE,
)


@record(slots=True)
class Token:
    """One token. ``kind`` is keyword, name, unit, number, string, comment, operator, punctuation or error."""

    kind: str
    text: str
    offset: int  # index of the first character in the text
    line: int
    column: int
    end_line: int
    end_column: int

    @property
    def end(self) -> int:
        """Index just after the last character."""
        return self.offset + len(self.text)

    @property
    def position(self) -> tuple[int, int]:
        return (self.line, self.column)


def tokenize(text: str) -> list[Token]:
    """Every token of ``text`` in order, comments included; whitespace is left out. Never raises."""
    tokens: list[Token] = []
    line, line_start = 1, 0
    previous = ""
    for match in _PATTERN.finditer(text):
        kind = match.lastgroup or "error"
        value = match.group()
        start = match.start()
        newlines = value.count("\n")
        end_line = line + newlines
        end_line_start = start + value.rindex("\n") + 1 if newlines else line_start
        if kind != "space":
            kind = _classify(kind, value, previous)
            column, end_column = start - line_start + 1, match.end() - end_line_start + 1
            tokens.append(Token(kind, value, start, line, column, end_line, end_column))
            if kind != "comment":
                previous = kind
        line, line_start = end_line, end_line_start
    return tokens


def _classify(kind: str, value: str, previous: str) -> str:
    if kind == "word":
        if value.upper() in KEYWORDS:
            return "keyword"
        # As lark's contextual lexer: a unit only right after a number ("2 s"), else a name ("s = 1").
        return "unit" if previous == "number" and value.lower() in UNITS else "name"
    if kind in ("open_comment", "open_string"):
        return "error"
    return kind
