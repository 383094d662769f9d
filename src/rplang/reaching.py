"""Which value of a parameter each read of it may see: the caller's, or one the routine assigned to it.

The checker gives a parameter the dimension of its first use (:mod:`rplang.units`). A use after the
routine reassigns the parameter (``d = 3 deg; x = d + 1 mm;``) is not a use of the caller's value: it
judges the assigned value, and it must neither give the parameter its dimension (the call would be
refused for what the body overwrote) nor hide the body's own mistake (``3 deg + 1 mm``).

So, for each parameter the routine assigns, a forward walk over its statements tracks which values
may be live: :data:`OWN` (the argument) and :data:`SET` (an assignment's). The statements are
structured, so every join is an IF's two branches, a loop's head (walked until it stops growing: at
most a few passes, the sets are small), or a TRY's end. RETURN, HALT, RAISE and RETRY leave nothing
live after them. Where the exact answer would need more (an ON ERROR handler entered from any point of
its TRY block; RETRY re-entering it; a FOR that may run no times), the walk over-approximates: a read
may be said to see a value it cannot. That never misjudges the body (a read said to see one kind of
value alone sees only that kind; where both may reach, the run checks units), but it can make a call's
check stricter than it need be: a read said to see :data:`OWN` gives the parameter its dimension even
where only an assigned value reaches it (never a call the rule "every use counts" would accept).
A read no path reaches (after RETURN ...) sees nothing: it neither gives nor is given a dimension.

Parameters the routine never assigns are left out: every read of them sees :data:`OWN`.
:func:`assignments` lists the statements of a block that assign a name: the checker declares its locals
and infers their types from them, and the walk widens a TRY's state by the names they assign
(:func:`assigned_names`), so one walk serves all three.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import Any

from rplang import ast
from rplang.errors import Span
from rplang.walk import walk

OWN = "own"  # the value the caller passed
SET = "set"  # a value the routine assigned
ONLY_OWN = frozenset({OWN})

#: Per tracked parameter, the values that may be live; None where no path reaches (after RETURN ...).
State = dict[str, frozenset[str]] | None


def reaching(routine: ast.Routine, assigned: Iterable[str]) -> dict[int, frozenset[str]]:
    """id(read) -> the values (:data:`OWN`, :data:`SET`) it may see, for each read of a parameter of
    ``routine`` named in ``assigned`` (the names its body assigns); a read not listed sees :data:`OWN`."""
    tracked = {p.name for p in routine.params} & set(assigned)
    if not tracked:
        return {}
    flow = _Flow(tracked)
    flow.block(routine.body, {p: ONLY_OWN for p in tracked})
    return flow.seen


#: A statement that assigns a name: an assignment, a FOR (its counter), a FOR … IN (its variable).
Assigning = ast.Assign | ast.For | ast.ForIn


def assignments(body: Iterable[ast.Stmt]) -> Iterator[Assigning]:
    """Every statement of a block that assigns a name, nested blocks included, in source order."""
    for stmt in body:
        if isinstance(stmt, Assigning):
            yield stmt
        yield from assignments(nested(stmt))


def assigned(stmt: Assigning) -> tuple[str, Span]:
    """The name ``stmt`` assigns, and where it is written."""
    return (stmt.name, stmt.name_span) if isinstance(stmt, ast.Assign) else (stmt.var, stmt.var_span)


def assigned_names(body: Iterable[ast.Stmt]) -> Iterator[tuple[str, Span]]:
    """Every name a block assigns (assignments and FOR variables), nested blocks included, with where."""
    return map(assigned, assignments(body))


def nested(stmt: ast.Stmt) -> tuple[ast.Stmt, ...]:
    """The statements directly nested in ``stmt`` (a block's, a branch's, a handler's), none for the others."""
    return _NESTED.get(type(stmt), _no_blocks)(stmt)


def _no_blocks(stmt: Any) -> tuple[ast.Stmt, ...]:
    return ()


#: The statements nested in a statement, by its type.
_NESTED: dict[type, Callable[[Any], tuple[ast.Stmt, ...]]] = {
    ast.If: lambda s: s.then + (s.otherwise or ()),
    ast.DoWhile: lambda s: s.body,
    ast.While: lambda s: s.body,
    ast.For: lambda s: s.body,
    ast.ForIn: lambda s: s.body,
    ast.Try: lambda s: s.body + s.handler,
}


def _below(nodes: Iterable[ast.Node | None]) -> Iterator[Any]:
    """Every node in and below ``nodes``."""
    for node in nodes:
        if node is not None:
            yield from walk(node)


def _join(a: State, b: State) -> State:
    if a is None or b is None:
        return b if a is None else a
    return {p: a[p] | b[p] for p in a}


class _Flow:
    def __init__(self, tracked: set[str]) -> None:
        self.tracked = tracked
        self.seen: dict[int, frozenset[str]] = {}
        self._stmts: dict[type, Callable[[Any, State], State]] = {
            ast.Assign: self._assign,
            ast.If: self._if,
            ast.While: self._while,
            ast.DoWhile: self._do_while,
            ast.For: self._for,
            ast.ForIn: self._for,
            ast.Try: self._try,
            ast.Return: self._end,
            ast.Halt: self._end,
            ast.Raise: self._end,
            ast.Retry: self._end,
        }

    def read(self, state: State, *nodes: ast.Node | None) -> None:
        """Every read of a tracked parameter in ``nodes`` sees what ``state`` says is live (in one pass or another)."""
        for n in _below(nodes):
            if isinstance(n, ast.Var) and n.name in self.tracked:
                live = frozenset() if state is None else state[n.name]  # None: no path reaches it
                self.seen[id(n)] = self.seen.get(id(n), frozenset()) | live

    def assign(self, name: str, state: State) -> State:
        return {**state, name: frozenset({SET})} if state is not None and name in self.tracked else state

    def widen(self, state: State, body: tuple[ast.Stmt, ...]) -> State:
        """``state`` where any assignment of ``body`` may already have run."""
        if state is None:
            return None
        names = {name for name, _ in assigned_names(body)}
        return {p: s | {SET} if p in names else s for p, s in state.items()}

    def block(self, body: tuple[ast.Stmt, ...], state: State) -> State:
        for stmt in body:
            state = self._stmts.get(type(stmt), self._plain)(stmt, state)
        return state

    def _plain(self, stmt: ast.Stmt, state: State) -> State:  # MOVE, WAIT, PRINT, a call: reads only
        self.read(state, stmt)
        return state

    def _end(self, stmt: ast.Return | ast.Halt | ast.Raise | ast.Retry, state: State) -> State:
        self.read(state, stmt)
        return None

    def _assign(self, stmt: ast.Assign, state: State) -> State:
        self.read(state, stmt.value)
        return self.assign(stmt.name, state)

    def _if(self, stmt: ast.If, state: State) -> State:
        self.read(state, stmt.condition)
        return _join(self.block(stmt.then, state), self.block(stmt.otherwise or (), state))

    def _while(self, stmt: ast.While, state: State) -> State:
        head = state
        while True:
            self.read(head, stmt.condition)
            grown = _join(head, self.block(stmt.body, head))
            if grown == head:
                return head
            head = grown

    def _do_while(self, stmt: ast.DoWhile, state: State) -> State:
        head = state
        while True:
            end = self.block(stmt.body, head)
            self.read(end, stmt.condition)
            grown = _join(head, end)
            if grown == head:
                return end
            head = grown

    def _for(self, stmt: ast.For | ast.ForIn, state: State) -> State:
        self.read(state, *((stmt.items,) if isinstance(stmt, ast.ForIn) else (stmt.start, stmt.stop, stmt.step)))
        head = self.assign(stmt.var, state)
        while True:
            grown = _join(head, self.assign(stmt.var, self.block(stmt.body, head)))
            if grown == head:
                return _join(state, head)  # it may run no times
            head = grown

    def _try(self, stmt: ast.Try, state: State) -> State:
        retried = any(isinstance(n, ast.Retry) for n in _below(stmt.handler))
        start = self.widen(state, stmt.body + stmt.handler) if retried else state
        end = self.block(stmt.body, start)
        return _join(end, self.block(stmt.handler, self.widen(start, stmt.body)))
