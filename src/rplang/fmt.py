"""``rp fmt``: lay out ``.rp`` text the one way, keeping every comment and the blank lines.

The formatter keeps the author's line breaks and re-does everything within
and in front of them:

* indentation: two spaces per block, per braceless IF/ELSE/DO body that
  starts on its own line, and per continuation line of a statement;
* keywords in upper case, units in lower case (both are case-insensitive);
* one space between words and around binary operators and ``=``, none
  inside ``( )``, ``[ ]`` and pose literals, none before ``, ; .``, a
  call's ``(`` or an index's ``[`` (which must touch its list);
* ``ON ERROR`` on a line of its own at its TRY's indentation, as an ELSE;
* the values of MAPPING rows aligned, and the ``=`` of consecutive one-line
  CONST (or POSE) declarations;
* trailing comments of consecutive lines aligned (a comment line continuing
  a trailing comment stays under it), at least two spaces after the code;
* runs of blank lines kept as one, none at the start and end of the file.

It works on the tokens of :mod:`rplang.lexis` (the parser drops comments),
with the structure taken from the AST: which ``{`` opens a pose, which
``-`` is binary, where statements start. Only whitespace and the case of
keywords change, and the result is parsed again and compared with the
original's AST before anything is written, so formatting cannot change what
a program means.
"""

from __future__ import annotations

import difflib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

from rplang import ast
from rplang.errors import EX_OK, RpError, Span, UsageError
from rplang.lexis import Token, tokenize
from rplang.mapping_checks import signed_after_name
from rplang.messages import counted
from rplang.parser import parse
from rplang.walk import shape, walk

INDENT = "  "
#: Exit code of ``rp fmt --check`` when a file would change (as black and ruff do).
EX_WOULD_CHANGE = 1

_OPENERS = {"(": ")", "[": "]", "{": "}"}
_CLOSERS = set(_OPENERS.values())
_NO_SPACE_BEFORE = {",", ";", ")", "]", ".", ":"}


class FormatterBug(RpError):
    """The formatted text would mean something else: a bug in the formatter; nothing is written."""


def format_source(text: str, file: str = "<string>") -> str:
    """``text`` formatted. Raises :class:`~rplang.errors.RpSyntaxError` if it does not parse."""
    module = parse(text, file)
    formatted = _Layout(module, tokenize(text)).render()
    if shape(parse(formatted, file)) != shape(module):
        raise FormatterBug(f"{file}: formatting would change the program's meaning; left as it is (please report)")
    return formatted


# ---- what the AST tells about the tokens -----------------------------------------------


@dataclass
class _Structure:
    """Facts about token indices, read off the AST."""

    pose_braces: set[int] = field(default_factory=set)  # '{' opening a pose literal
    binary: set[int] = field(default_factory=set)  # operators of binary expressions
    heads: set[int] = field(default_factory=set)  # first tokens of declarations, statements, mapping rows
    loop_ends: set[int] = field(default_factory=set)  # ELSE and the WHILE closing a DO
    owner: list[int] = field(default_factory=list)  # innermost declaration/statement/row of each token (-1: none)
    braceless: list[int] = field(default_factory=list)  # braceless bodies on lines of their own holding each token
    row_keys: dict[int, int] = field(default_factory=dict)  # mapping row key -> its mapping's number
    upper: set[int] = field(default_factory=set)  # names written in upper case (mapping row keys, error kinds)
    one_line_consts: dict[int, str] = field(default_factory=dict)  # name of a one-line CONST/POSE -> its kind
    index_brackets: set[int] = field(default_factory=set)  # '[' of an index (items[i]): it touches its list


class _Layout:
    """One module's tokens laid out: indentation per line, spacing per pair of tokens, alignment per run of lines."""

    def __init__(self, module: ast.Module, tokens: list[Token]) -> None:
        self.tokens = tokens
        self.at = {t.position: i for i, t in enumerate(tokens) if t.kind != "comment"}
        self.ending = {(t.end_line, t.end_column): i for i, t in enumerate(tokens) if t.kind != "comment"}
        self.depth = self._bracket_depths()
        self.s = self._structure(module)

    # -- facts
    def _bracket_depths(self) -> list[int]:
        """Open brackets before each token; a closer counts as already closed."""
        depths, open_ = [], 0
        for t in self.tokens:
            if t.text in _CLOSERS and t.kind == "punctuation":
                open_ -= 1
            depths.append(open_)
            if t.text in _OPENERS and t.kind == "punctuation":
                open_ += 1
        return depths

    def _range(self, span: Span) -> tuple[int, int]:
        """The first and last token of ``span``."""
        return self.at[(span.line, span.column)], self.ending[(span.end_line, span.end_column)]

    def _next_code(self, i: int, text: str) -> int:
        """The first code token at or after ``i`` whose text (upper-cased) is ``text``."""
        while self.tokens[i].kind == "comment" or self.tokens[i].text.upper() != text:
            i += 1
        return i

    def _after(self, i: int) -> int:
        i += 1
        while self.tokens[i].kind == "comment":
            i += 1
        return i

    def _structure(self, module: ast.Module) -> _Structure:
        s = _Structure(owner=[-1] * len(self.tokens), braceless=[0] * len(self.tokens))
        mapping_number = 0
        signs: set[int] = set()  # mapping rows' "NAME -x": a sign, written without a space after it
        for node in walk(module):
            if isinstance(node, ast.PoseLiteral):
                s.pose_braces.add(self.at[(node.span.line, node.span.column)])
            elif isinstance(node, ast.Binary):
                s.binary.add(self.at[(node.op_span.line, node.op_span.column)])
            elif isinstance(node, ast.Index):
                s.index_brackets.add(self._after(self.ending[(node.target.span.end_line, node.target.span.end_column)]))
            elif isinstance(node, ast.Mapping):
                mapping_number += 1
                for row in node.rows:
                    key = self.at[(row.key_span.line, row.key_span.column)]
                    s.row_keys[key] = mapping_number
                    s.upper.add(key)
                    signs.update(self._signs(row))
            if isinstance(node, ast.Const) and node.span.line == node.span.end_line:
                s.one_line_consts[self.at[(node.name_span.line, node.name_span.column)]] = node.kind
            if isinstance(node, _OWNERS):
                first, last = self._range(node.span)
                s.heads.add(first)
                s.owner[first : last + 1] = [first] * (last + 1 - first)
            if isinstance(node, ast.If):
                self._if(node, s)
            elif isinstance(node, ast.DoWhile):
                self._do(node, s)
            elif isinstance(node, ast.Try):
                s.loop_ends.add(self._on_error(node))
                if node.kind_span is not None:  # error kinds are case-insensitive: written as ERROR_KINDS spells them
                    s.upper.add(self.at[(node.kind_span.line, node.kind_span.column)])
        s.binary -= signs
        return s

    def _signs(self, row: ast.MappingRow) -> Iterable[int]:
        """The operators of a row's ``NAME -x`` values (``INITIAL SLOPE -10``): signs, not subtractions."""
        for value in row.values:
            while isinstance(value, ast.Binary) and signed_after_name(row.key, value):
                yield self.at[(value.op_span.line, value.op_span.column)]
                value = value.right

    def _body(self, keyword: int, body: tuple[ast.Stmt, ...], s: _Structure) -> None:
        """A body after THEN/ELSE/DO: braceless and on a line of its own, it is indented one more."""
        if not body or self.tokens[self._after(keyword)].text == "{":
            return
        first, last = self._range(body[0].span)[0], self._range(body[-1].span)[1]
        if self.tokens[first].line != self.tokens[keyword].line:
            for i in range(first, last + 1):
                s.braceless[i] += 1

    def _if(self, node: ast.If, s: _Structure) -> None:
        then = self._next_code(self.ending[(node.condition.span.end_line, node.condition.span.end_column)], "THEN")
        self._body(then, node.then, s)
        if node.otherwise is not None:
            end = node.then[-1].span if node.then else node.condition.span
            other = self._next_code(self.ending[(end.end_line, end.end_column)], "ELSE")
            s.loop_ends.add(other)
            self._body(other, node.otherwise, s)

    def _do(self, node: ast.DoWhile, s: _Structure) -> None:
        do = self.at[(node.span.line, node.span.column)]
        self._body(do, node.body, s)
        if node.body:
            last = node.body[-1].span
            start = self._after(self.ending[(last.end_line, last.end_column)])
        else:
            start = self._after(do)
        s.loop_ends.add(self._next_code(start, "WHILE"))

    def _on_error(self, node: ast.Try) -> int:
        """The ON of ``TRY { … } ON ERROR``: at the TRY's own depth, like an ELSE."""
        start = self.at[(node.span.line, node.span.column)]
        i = start + 1
        while not (self.tokens[i].text.upper() == "ON" and self.depth[i] == self.depth[start]):
            i += 1
        return i

    # -- lines
    def _lines(self) -> list[list[int]]:
        """Token indices grouped by the line each token starts on."""
        lines: list[list[int]] = []
        for i, t in enumerate(self.tokens):
            if lines and self.tokens[lines[-1][-1]].line == t.line and self.tokens[lines[-1][-1]].end_line == t.line:
                lines[-1].append(i)
            else:
                lines.append([i])
        return lines

    def _indent(self, i: int) -> int:
        """Indentation (in steps) of a line whose first token is ``i`` (a code token)."""
        t, s = self.tokens[i], self.s
        depth = self.depth[i] + s.braceless[i]
        block_brace = t.text == "{" and i not in s.pose_braces
        if i in s.heads or i in s.loop_ends or t.text in _CLOSERS or block_brace:
            return depth
        owner = s.owner[i]
        return depth + (1 if owner >= 0 and self.depth[owner] == self.depth[i] else 0)

    def render(self) -> str:
        lines = self._lines()
        if not lines:
            return ""
        indents = self._indents(lines)
        texts = [self._join(line) for line in lines]
        self._align_rows(lines, texts)
        self._align_consts(lines, texts, indents)
        out = _with_comments_aligned(self.tokens, lines, texts, indents)
        result: list[str] = []
        for n, line in enumerate(lines):
            if n and self.tokens[line[0]].line - self.tokens[lines[n - 1][-1]].end_line > 1:
                result.append("")
            result.append(out[n].rstrip())
        return "\n".join(result) + "\n"

    def _indents(self, lines: list[list[int]]) -> list[int]:
        indents = [0] * len(lines)
        following = 0  # the indentation of the next code line, for comment lines before it
        for n in range(len(lines) - 1, -1, -1):
            first = lines[n][0]
            if self.tokens[first].kind == "comment":
                indents[n] = following
            else:
                indents[n] = self._indent(first)
                following = indents[n] + (1 if self.tokens[first].text in _CLOSERS else 0)
        return indents

    # -- within a line
    def _join(self, line: list[int]) -> list[str]:
        """The line's pieces: each token's text preceded by its separator ('' for the first)."""
        pieces = []
        for n, i in enumerate(line):
            text = self._text(i)
            pieces.append(text if n == 0 else self._space(line[n - 1], i) + text)
        return pieces

    def _text(self, i: int) -> str:
        t = self.tokens[i]
        if t.kind == "keyword" or i in self.s.upper:
            return t.text.upper()
        if t.kind == "unit":
            return t.text.lower()
        return t.text

    def _space(self, a_index: int, b_index: int) -> str:
        a, b, s = self.tokens[a_index], self.tokens[b_index], self.s
        if b.kind == "comment":
            return "  " if a.kind != "comment" else " "
        if a.kind == "comment":
            return " "
        unary_a = a.text == "-" and a_index not in s.binary
        if b.text in _NO_SPACE_BEFORE or a.text in ("(", "[", ".") or unary_a:
            return ""
        if (b.text == "(" and a.kind == "name") or b_index in s.index_brackets:
            return ""
        if a.text == "{" and a_index in s.pose_braces:
            return ""
        if b.text == "}" and self._opener(b_index) in s.pose_braces:
            return ""
        return " "

    def _opener(self, closer: int) -> int:
        depth = 0
        for i in range(closer, -1, -1):
            text = self.tokens[i].text if self.tokens[i].kind == "punctuation" else ""
            depth += 1 if text in _CLOSERS else -1 if text in _OPENERS else 0
            if depth == 0:
                return i
        return -1

    # -- alignment
    def _align_rows(self, lines: list[list[int]], texts: list[list[str]]) -> None:
        """Pad each mapping row's key so that the values of a mapping's rows start in one column."""
        keyed = [(n, line[0]) for n, line in enumerate(lines) if line[0] in self.s.row_keys and len(line) > 2]
        widths: dict[int, int] = {}
        for _n, key in keyed:
            mapping = self.s.row_keys[key]
            widths[mapping] = max(widths.get(mapping, 0), len(self.tokens[key].text))
        for n, key in keyed:
            if texts[n][1].startswith(" "):
                texts[n][1] = " " * (widths[self.s.row_keys[key]] - len(self.tokens[key].text)) + texts[n][1]

    def _align_consts(self, lines: list[list[int]], texts: list[list[str]], indents: list[int]) -> None:
        """Pad the names of consecutive one-line CONST (or POSE) declarations so that their '=' line up."""
        run: list[int] = []
        kind = None
        for n, line in enumerate([*lines, []]):
            name = line[1] if len(line) > 2 else -1
            this = self.s.one_line_consts.get(name) if line and line[0] + 1 == name else None
            adjacent = run and line and self.tokens[line[0]].line == self.tokens[lines[run[-1]][-1]].end_line + 1
            if this is not None and this == kind and adjacent:
                run.append(n)
                continue
            if len(run) > 1:
                width = max(len(self.tokens[lines[m][1]].text) for m in run)
                for m in run:
                    texts[m][2] = " " * (width - len(self.tokens[lines[m][1]].text)) + texts[m][2]
            run, kind = ([n], this) if this is not None else ([], None)


#: The nodes a line can start: declarations, mapping rows, statements.
_OWNERS = (
    ast.Routine, ast.Const, ast.Mapping, ast.MappingRow,
    ast.Assign, ast.Move, ast.If, ast.DoWhile, ast.While, ast.For, ast.CallStmt, ast.Return, ast.Wait, ast.Print,
    ast.Halt, ast.ForIn, ast.Try, ast.Retry, ast.Raise, ast.Import,
)  # fmt: skip


def _with_comments_aligned(
    tokens: list[Token], lines: list[list[int]], texts: list[list[str]], indents: list[int]
) -> list[str]:
    """Each line's text; trailing comments of consecutive lines in one column, continuation comments under them."""
    out = [INDENT * indents[n] + "".join(texts[n]) for n in range(len(lines))]
    n = 0
    while n < len(lines):
        run = _comment_run(tokens, lines, n)
        if not run:
            n += 1
            continue
        code = {m: INDENT * indents[m] + "".join(texts[m][:-1]) for m in run if len(lines[m]) > 1}
        column = max(len(c) for c in code.values()) + 2
        for m in run:
            comment = tokens[lines[m][-1]].text
            out[m] = code[m].ljust(column) + comment if m in code else " " * column + comment
        n = run[-1] + 1
    return out


def _trailing(tokens: list[Token], line: list[int]) -> bool:
    last = tokens[line[-1]]
    return len(line) > 1 and last.kind == "comment" and last.line == last.end_line


def _comment_run(tokens: list[Token], lines: list[list[int]], n: int) -> list[int]:
    """Lines n, n+1, ... that have a trailing comment, or continue the one above in its column."""
    if not _trailing(tokens, lines[n]):
        return []
    run = [n]
    column = tokens[lines[n][-1]].column
    for m in range(n + 1, len(lines)):
        line, above = lines[m], tokens[lines[m - 1][-1]]
        if tokens[line[0]].line != above.end_line + 1:
            break
        if _trailing(tokens, line):
            column = tokens[line[-1]].column
        elif len(line) == 1 and tokens[line[0]].kind == "comment" and tokens[line[0]].column == column:
            pass  # a comment line under the trailing comment above: it continues it
        else:
            break
        run.append(m)
    return run


# ---- the command ---------------------------------------------------------------------------


def format_files(files: Iterable[str], check: bool, out: Callable[[str], None]) -> int:
    """``rp fmt``: rewrite the files in place, or with ``check`` say which would change (a diff each).

    What to print goes to ``out``; returns the exit code (1 if ``check`` found a file to change).
    """
    from rplang.api import read_source

    changed = 0
    for file in files:
        original = read_source(file)
        formatted = format_source(original, file)
        if formatted == original:
            continue
        changed += 1
        if check:
            diff = difflib.unified_diff(
                original.splitlines(keepends=True), formatted.splitlines(keepends=True), file, f"{file} (formatted)"
            )
            out("".join(diff).rstrip("\n"))
        else:
            try:
                Path(file).write_text(formatted, encoding="utf-8")
            except OSError as error:
                raise UsageError(f"cannot write '{file}': {error.strerror or error}") from None
            out(f"{file}: formatted")
    if check and changed:
        out(f"rp fmt: {counted(changed, 'file')} would be reformatted")
        return EX_WOULD_CHANGE
    return EX_OK
