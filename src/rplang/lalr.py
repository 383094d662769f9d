"""A small LALR(1) runtime over lark's own tables: parses a correct program without importing lark.

Design:

* lark builds the tables once (:func:`tables_of`, on a lark parser made as
  :mod:`rplang.parser` makes it): the parse table, every rule's shape (the
  callback's name, ``?rule`` inlining, where ``[optional]`` placeholders go,
  which ``__rule_star`` helpers are spliced into their parent), and the
  contextual lexer: for every parser state the terminals its scanner tries,
  in lark's order, and their keyword callbacks. They are plain dicts, lists
  and strings, kept with :mod:`marshal` in a cache file beside lark's own
  (:func:`cached_tables`), checked against the grammar's whole text.
* :class:`Runtime` replays lark's contextual lexer and LALR loop on them,
  step for step: the same regular expressions in the same order, the same
  line and column counting, the same reductions and callbacks in the same
  order, so the builder makes the same AST. One regular expression of every
  terminal (lark's own order) answers most tokens: where its first match is
  a terminal the state's scanner also tries, the state's scanner (tried in
  the same order, with fewer alternatives) would find the same; otherwise
  that state's own expression is compiled and asked, as lark does.
* Anything it cannot do as lark would — a character no terminal matches, a
  token the state does not expect — raises :class:`Fallback`: the caller
  then parses with lark itself, whose exception words the syntax error. So
  errors, and their wording, are lark's; this module only makes the right
  programs cheap (no lark import, no scanner per state, a tighter loop).
"""

from __future__ import annotations

import contextlib
import marshal
import os
import re
import sys
from collections.abc import Callable
from typing import Any

from rplang.errors import Span

#: Bump when the tables' layout changes: an old cache file is then rebuilt.
FORMAT = 1


class Fallback(Exception):
    """This runtime cannot go on as lark would: parse with lark (it raises the error to word)."""


class Token(str):
    """A token as lark's (``type``, the text, its start and end positions); lark's own have the same fields."""

    type: str
    value: str
    start_pos: int | None
    line: int | None
    column: int | None
    end_line: int | None
    end_column: int | None
    end_pos: int | None

    def __new__(
        cls,
        type: str,
        value: str,
        start_pos: int | None = None,
        line: int | None = None,
        column: int | None = None,
        end_line: int | None = None,
        end_column: int | None = None,
        end_pos: int | None = None,
    ) -> Token:
        token = super().__new__(cls, value)
        token.type, token.value, token.start_pos, token.line, token.column = type, value, start_pos, line, column
        token.end_line, token.end_column, token.end_pos = end_line, end_column, end_pos
        return token

    @classmethod
    def new_borrow_pos(cls, type_: str, value: str, borrow: Any) -> Token:
        """A token of another type and text where ``borrow`` is (lark's constructor of the same name)."""
        return cls(
            type_, value, borrow.start_pos, borrow.line, borrow.column, borrow.end_line, borrow.end_column,
            borrow.end_pos,
        )  # fmt: skip


def token_span(file: str, token: Any) -> Span:
    """Where a token (this module's or lark's) lies."""
    return Span(file, *token_start(token), *token_end(token))


def token_start(token: Any) -> tuple[int, int]:
    """A token's line and column (1, 1 where lark gave none)."""
    return token.line or 1, token.column or 1


def token_end(token: Any) -> tuple[int, int]:
    """A token's end line and column (from its start and length where lark gave none)."""
    return token.end_line or token.line or 1, token.end_column or (token.column or 1) + len(token)


# ---- the tables, from lark ------------------------------------------------------------


def tables_of(parser: Any, grammar: str, keywords: dict[str, str]) -> dict[str, Any]:
    """The tables of a lark LALR parser with a contextual lexer, as plain data (lark's internals, read once)."""
    frontend = parser.parser
    table = frontend.parser.parser.parse_table
    rules = list(parser.rules)
    index = {rule: i for i, rule in enumerate(rules)}
    actions = {
        state: {symbol: (action.name == "Shift", arg if isinstance(arg, int) else index[arg])
                for symbol, (action, arg) in row.items()}
        for state, row in table.states.items()
    }  # fmt: skip
    shapes = []
    for rule in rules:
        expansion, empty = rule.expansion, rule.options.empty_indices
        # lark's maybe_create_child_filter, for keep_all_tokens and maybe_placeholders: how many Nones go before
        # each child and after the last, and which children (``_rule`` helpers) are spliced into the parent
        nones = [len(ones) for ones in "".join(str(int(b)) for b in empty).split("0")] if empty else []
        nones = nones or [0] * (len(expansion) + 1)
        include = [(i, not sym.is_term and sym.name.startswith("_"), nones[i]) for i, sym in enumerate(expansion)]
        filtered = bool(empty) or any(expand for _, expand, _ in include)
        # str(): a grammar lark built from its text (no cache of lark's yet) names rules by its Tokens, which
        # marshal cannot keep; from lark's cache they are plain strings
        name = str(rule.alias or rule.options.template_source or rule.origin.name)
        shapes.append(
            (str(rule.origin.name), len(expansion), name, bool(rule.options.expand1 and not rule.alias), filtered,
             include, nones[len(expansion)])
        )  # fmt: skip
    lexer = frontend.lexer
    root = lexer.root_lexer
    root.scanner  # noqa: B018 -- builds the scanner, its terminal order and callbacks
    root_order = [t.name for t in root.scanner.terminals]
    lexers: list[dict[str, Any]] = []
    of_state: dict[int, int] = {}
    built: dict[int, int] = {}
    for state, basic in lexer.lexers.items():
        if id(basic) not in built:
            basic.scanner  # noqa: B018
            order = [t.name for t in basic.scanner.terminals]
            unless = {}
            for kind, callback in basic.callback.items():
                first = getattr(callback, "callback1", callback)  # a CallChain: lark's keyword check, then ours
                if type(first).__name__ == "UnlessCallback":
                    unless[kind] = [(t.name, t.pattern.value, sorted(t.pattern.flags), t.pattern.type,
                                     t.pattern.to_regexp()) for t in first.scanner.terminals]  # fmt: skip
            positions = [root_order.index(n) if n in root_order else -1 for n in order]
            lexers.append({
                "order": order, "regexps": [t.pattern.to_regexp() for t in basic.scanner.terminals],
                "newline": sorted(basic.newline_types), "ignore": sorted(basic.ignore_types), "unless": unless,
                # its order is the root's (a subsequence): where the root's first match is one it tries, it is its own
                "root": -1 not in positions and positions == sorted(positions),
            })  # fmt: skip
            built[id(basic)] = len(lexers) - 1
        of_state[state] = built[id(basic)]
    return {
        "format": FORMAT, "grammar": grammar, "lark": lark_stamp(), "keywords": keywords, "actions": actions,
        "rules": shapes,
        "start": table.start_states["start"], "end": table.end_states["start"], "lexers": lexers,
        "of_state": of_state, "root": [(t.name, t.pattern.to_regexp()) for t in root.scanner.terminals],
        "flags": frontend.lexer_conf.g_regex_flags, "user_callbacks": sorted(frontend.lexer_conf.callbacks),
    }  # fmt: skip


def cache_file(grammar: str) -> str:
    """Where the tables of ``grammar`` are kept (beside lark's own cache, one file per user, Python and lark).

    The lark installation is part of the name, so environments with their own lark (two virtual environments
    of one user) keep their own files rather than overwrite each other's.
    """
    import zlib

    folder = os.environ.get("TMPDIR") or "/tmp"
    if not os.path.isdir(folder):
        import tempfile

        folder = tempfile.gettempdir()
    user = str(os.getuid()) if sys.platform != "win32" else ""
    crc = zlib.crc32(grammar.encode("utf-8"))
    crc = zlib.crc32(repr(lark_stamp()).encode("utf-8"), crc)
    return os.path.join(folder, f".rplang_lalr_{user}_{crc:08x}_{FORMAT}_{sys.version_info[0]}{sys.version_info[1]}")


def lark_stamp() -> list[Any] | None:
    """Which lark made the tables, without importing it: its package file's path, size and mtime.

    An upgraded (or reinstalled) lark may order terminals or number states differently: its tables are then
    made again rather than replayed. None when lark cannot be found (the caller then asks lark and fails there).
    """
    import importlib.util

    spec = importlib.util.find_spec("lark")
    if spec is None or spec.origin is None:
        return None
    try:
        status = os.stat(spec.origin)
    except OSError:
        return None
    return [spec.origin, status.st_size, status.st_mtime_ns]


def cached_tables(grammar: str) -> dict[str, Any] | None:
    """The kept tables of exactly ``grammar`` and this lark (None: none kept, or another grammar, lark, layout).

    A file not owned by this user is not read (the folder is a shared temporary one).
    """
    try:
        with open(cache_file(grammar), "rb") as file:
            if hasattr(os, "getuid") and os.fstat(file.fileno()).st_uid != os.getuid():
                return None
            tables = marshal.loads(file.read())  # marshal.load(file) reads object by object: 10x slower
    except (OSError, EOFError, ValueError, TypeError):
        return None
    if not isinstance(tables, dict) or tables.get("format") != FORMAT or tables.get("grammar") != grammar:
        return None
    stamp = lark_stamp()
    if stamp is None or tables.get("lark") != stamp:
        return None
    return tables


def keep_tables(tables: dict[str, Any]) -> None:
    """Keep ``tables`` for the next process (written whole, then renamed; a failure only costs the next start)."""
    path = cache_file(tables["grammar"])
    partial = f"{path}.{os.getpid()}.partial"
    try:
        data = marshal.dumps(tables)
    except ValueError:  # an object marshal cannot keep: a bug of tables_of, which costs only the next start
        return
    try:
        with open(partial, "wb") as file:
            file.write(data)
        os.replace(partial, path)
    except OSError:
        with contextlib.suppress(OSError):
            os.unlink(partial)


# ---- the runtime ----------------------------------------------------------------------


class _Tree:
    """What lark makes for a rule without a callback (its ``__x_star_n`` helpers): the children, to splice."""

    __slots__ = ("children", "data")

    def __init__(self, data: str, children: list[Any]) -> None:
        self.data, self.children = data, children


class _Lexer:
    """One of lark's contextual scanners: the terminals tried in a state, in order, and their callbacks."""

    def __init__(self, data: dict[str, Any], flags: int, callbacks: dict[str, Callable[[Token], Token]]) -> None:
        self.data = data
        self.flags = flags
        self.allowed = frozenset(data["order"])
        self.newline = frozenset(data["newline"])
        self.ignore = frozenset(data["ignore"])
        self.root = data["root"]
        self.callbacks: dict[str, Callable[[Token], Token]] = {}
        for kind, terminals in data["unless"].items():
            self.callbacks[kind] = _unless(terminals, flags)
        for kind, callback in callbacks.items():
            if kind in self.callbacks:  # lark's CallChain: ours only if lark's keyword check left the type
                self.callbacks[kind] = _chain(self.callbacks[kind], callback, kind)
            else:
                self.callbacks[kind] = callback
        self._scanner: re.Pattern[str] | None = None

    def scanner(self) -> re.Pattern[str]:
        """The state's own expression (lark's), compiled at its first use."""
        if self._scanner is None:
            groups = "|".join(f"(?P<{n}>{r})" for n, r in zip(self.data["order"], self.data["regexps"], strict=True))
            self._scanner = re.compile(groups, self.flags)
        return self._scanner


def _unless(terminals: list[tuple[str, str, list[str], str, str]], flags: int) -> Callable[[Token], Token]:
    """lark's UnlessCallback: a token whose whole text is one of these strings takes that string's type."""
    plain = all(kind == "str" and set(f) <= {"i"} for _, _, f, kind, _ in terminals)
    exact: dict[str, str] = {}
    folded: dict[str, str] = {}
    for name, value, f, _, _ in terminals:
        (folded if "i" in f else exact).setdefault(value.lower() if "i" in f else value, name)
    mixed = bool(exact) and bool(folded)
    pattern: list[re.Pattern[str]] = []

    def retype(token: Token) -> Token:
        text = token.value
        if plain and not mixed and text.isascii():  # a dictionary answers as the expression would
            found = folded.get(text.lower()) if folded else exact.get(text)
        else:
            if not pattern:
                joined = "|".join(f"(?P<{n}>{regexp})" for n, _, _, _, regexp in terminals)
                pattern.append(re.compile(joined, flags))
            match = pattern[0].fullmatch(text)
            found = match.lastgroup if match else None
        if found is not None:
            token.type = found
        return token

    return retype


def _chain(first: Callable[[Token], Token], then: Callable[[Token], Token], kind: str) -> Callable[[Token], Token]:
    def call(token: Token) -> Token:
        result = first(token)
        return then(token) if result.type == kind else result

    return call


class Runtime:
    """Parses with ``tables`` and a builder (lark's inline transformer: a method per rule alias)."""

    def __init__(self, tables: dict[str, Any], builder: Any, callbacks: dict[str, Callable[[Token], Token]]) -> None:
        self.actions: dict[int, dict[str, tuple[bool, int]]] = tables["actions"]
        self.start, self.end = tables["start"], tables["end"]
        self.of_state: dict[int, int] = tables["of_state"]
        flags = tables["flags"]
        if sorted(callbacks) != tables["user_callbacks"]:
            raise ValueError("the lexer callbacks differ from those the tables were made with")
        self.lexers = [_Lexer(data, flags, callbacks) for data in tables["lexers"]]
        self.root = re.compile("|".join(f"(?P<{n}>{r})" for n, r in tables["root"]), flags)
        # a ?rule of one child that lark inlines (no placeholders, no helper) keeps that child as its value: its
        # reduction only moves the state (build None), no call and no list: 77 % of the reductions of a program
        self.rules = [(shape[0], shape[1], None if _passes_through(shape) else _callback(builder, shape))
                      for shape in tables["rules"]]  # fmt: skip

    def parse(self, text: str) -> Any:
        """The builder's value for ``text``; :class:`Fallback` where lark would fail (or might differ)."""
        actions, rules, lexers, of_state = self.actions, self.rules, self.lexers, self.of_state
        root = self.root.match
        new_str = str.__new__
        states: list[int] = [self.start]
        values: list[Any] = []
        pos, line, line_start, end = 0, 1, 0, len(text)
        while True:
            if pos < end:  # lark's contextual lexer: the next token, in the scanner of the parser's state
                lexer = lexers[of_state[states[-1]]]
                match = root(text, pos) if lexer.root else None
                if match is None or match.lastgroup not in lexer.allowed:
                    match = lexer.scanner().match(text, pos)
                    if match is None:
                        raise Fallback
                kind = match.lastgroup
                assert kind is not None
                value = match.group(0)
                ignored = kind in lexer.ignore
                start, start_line, column = pos, line, pos - line_start + 1
                if kind in lexer.newline:  # lark's LineCounter.feed
                    newlines = value.count("\n")
                    if newlines:
                        line += newlines
                        line_start = pos + value.rindex("\n") + 1
                pos += len(value)
                if ignored and kind not in lexer.callbacks:
                    continue
                token = new_str(Token, value)  # Token(…) written out: a call less for every token
                token.type, token.value, token.start_pos, token.line, token.column = (
                    kind,
                    value,
                    start,
                    start_line,
                    column,
                )
                token.end_line, token.end_column, token.end_pos = line, pos - line_start + 1, pos
                callback = lexer.callbacks.get(kind)
                if callback is not None:
                    token = callback(token)
                if ignored:
                    continue
                kind = token.type
            else:  # the end of the text: reduce until the start rule is done
                token, kind = None, "$END"
            while True:  # lark's ParserState.feed_token
                action = actions[states[-1]].get(kind)
                if action is None:
                    raise Fallback
                shift, arg = action
                if shift:
                    if token is None:
                        raise Fallback
                    states.append(arg)
                    values.append(token)
                    break
                origin, size, build = rules[arg]
                if build is None:  # the one child is the value: only the state changes
                    del states[-1]
                elif size:
                    children = values[-size:]
                    del states[-size:]
                    del values[-size:]
                    values.append(build(children))
                else:
                    values.append(build([]))
                states.append(actions[states[-1]][origin][1])
                if token is None and states[-1] == self.end:
                    return values[-1]


def _passes_through(shape: Any) -> bool:
    """A rule whose value is its one child, as lark's callback would return it (``?rule`` of one symbol)."""
    _, size, _, expand1, filtered, _, _ = shape
    return bool(expand1 and size == 1 and not filtered)


def _callback(builder: Any, shape: Any) -> Callable[[list[Any]], Any]:
    """lark's callback for one rule: the builder's method (a tree of children for a helper), shaped as lark's."""
    _, _, name, expand1, filtered, include, append = shape
    method = getattr(builder, name, None)
    if method is None:  # lark makes a Tree: a helper's is spliced into its parent; any other, lark's to make
        method = _helper(name) if name.startswith("_") else _lark_tree
    if expand1:
        method = _expand_single(method)
    if filtered:
        method = _filter(method, [tuple(i) for i in include], append)
    return method


def _lark_tree(children: list[Any]) -> Any:
    """A rule the builder has no method for (a ``?rule`` of one child never gets here): lark's Tree is lark's."""
    raise Fallback


def _helper(name: str) -> Callable[[list[Any]], _Tree]:
    return lambda children: _Tree(name, children)


def _expand_single(build: Callable[[list[Any]], Any]) -> Callable[[list[Any]], Any]:
    def call(children: list[Any]) -> Any:
        return children[0] if len(children) == 1 else build(children)

    return call


def _filter(
    build: Callable[[list[Any]], Any], include: list[tuple[int, bool, int]], append: int
) -> Callable[[list[Any]], Any]:
    """lark's ChildFilterLALR: placeholders (None) where an optional part is missing, helpers spliced in."""

    def call(children: list[Any]) -> Any:
        filtered: list[Any] = []
        for i, expand, nones in include:
            if nones:
                filtered += [None] * nones
            if expand:
                if filtered:
                    filtered += children[i].children
                else:
                    filtered = children[i].children
            else:
                filtered.append(children[i])
        if append:
            filtered += [None] * append
        return build(filtered)

    return call
