"""The one hook point per statement that the tracer, the debugger and coverage share.

Design: the interpreter calls its ``on_statement`` hook (if one is attached)
just before each statement runs, with a :class:`Step` — one small read-only
view of where the run stands: the statement, the current routine's scope,
the globals, the call stack and a side-effect-free expression evaluator.
Nothing else of the interpreter's internals is visible: it compiles routines
to closures over slots, and a ``Step``'s scope is those slots seen as a
read-only mapping of names to values, so every tool reads variables by name.
With no hook attached the interpreter pays one ``is not None`` test per
statement (``benchmarks/overhead.py``).

Above the interpreter, a :class:`~rplang.session.Session` runs any number of
:class:`Listener` objects: it tells each one the program, the start of every
execution, every statement (through the one hook, fanned out) and, for those
that ask for them (``decisions = True``), the engine's decisions — the
events ``rp run --trace`` prints.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    from rplang import ast
    from rplang.backends.base import Backend
    from rplang.calibrations import Calibrations
    from rplang.checker import Program
    from rplang.errors import CallSite
    from rplang.values import Value


class Running(Protocol):
    """What a :class:`Step` reads of the interpreter (read-only)."""

    backend: Backend
    calibrations: Calibrations
    globals: dict[str, Value]
    calls: list[CallSite]  # the call sites below the entry program, outermost first
    routines: list[str]  # the routines being run, the entry program first

    def eval(self, node: ast.Expr, scope: Mapping[str, Value]) -> Value: ...


class Step:
    """Where the run stands just before ``stmt`` runs: what a statement hook receives.

    ``scope`` is the running routine's locals (parameters and assigned
    variables, a read-only mapping of names to values), ``globals`` the constants, poses and mappings; ``calls`` the
    call sites below the entry program (outermost first; ``calls[i]`` is in
    ``routines[i]`` and calls ``routines[i + 1]``); ``depth`` is
    ``len(routines)``. All of it is live: read it, never change it.
    """

    __slots__ = ("_running", "scope", "stmt")

    def __init__(self, running: Running, stmt: ast.Stmt, scope: Mapping[str, Value]) -> None:
        self._running, self.stmt, self.scope = running, stmt, scope

    @property
    def globals(self) -> Mapping[str, Value]:
        return self._running.globals

    @property
    def calls(self) -> Sequence[CallSite]:
        return self._running.calls

    @property
    def routines(self) -> Sequence[str]:
        return self._running.routines

    @property
    def depth(self) -> int:
        return len(self._running.routines)

    @property
    def backend(self) -> Backend:
        return self._running.backend

    @property
    def calibrations(self) -> Calibrations:
        return self._running.calibrations

    def evaluate(self, expr: ast.Expr, scope: Mapping[str, Value] | None = None) -> Value:
        """The value of ``expr`` in ``scope`` (default: this statement's).

        The caller makes sure ``expr`` has no side effects (the debugger allows
        only the pure built-ins); an error is an :class:`~rplang.errors.RpRuntimeError`.
        """
        return self._running.eval(expr, self.scope if scope is None else scope)


class Listener:
    """Something a session tells about its run; every method does nothing unless overridden."""

    #: Set to True to receive the engine's decisions in :meth:`decision` (they cost a little to make).
    decisions = False

    def begin(self, program: Program) -> None:
        """The program about to run (before its constants are computed)."""

    def start_execution(self, number: int) -> None:
        """Execution ``number`` is about to start."""

    def statement(self, step: Step) -> None:
        """A statement is about to run."""

    def decision(self, event: dict[str, Any]) -> None:
        """An engine decision (``{"event": "engine", "mapping": ..., "decision": ...}``), if ``decisions``."""


def statement_hook(listeners: Sequence[Listener]) -> Callable[[Step], None] | None:
    """The interpreter's hook for ``listeners``: none for none, the one's own method for one, else a fan-out."""
    methods = [listener.statement for listener in listeners]
    if not methods:
        return None
    if len(methods) == 1:
        return methods[0]

    def fan_out(step: Step) -> None:
        for method in methods:
            method(step)

    return fan_out
