"""Evaluation of a checked program, compiled once to closures over slots.

Design: each routine is compiled, at its first call, to nested Python
closures — one per statement and per expression node — so that running it
walks no tree, looks nothing up by node type and resolves no name: a call
knows its routine or built-in (the built-in's implementation, the kind of
error it raises and the types of its parameters), a variable knows its
*slot*. A routine call's variables are a list of slots (its parameters
first, then every name it assigns, in source order), unassigned until the
first assignment; constants, poses, mappings and routines are global (one
dictionary). A variable exists from its first assignment; reading it earlier
is a runtime error at the use.

A statement's closure returns ``None``, or the :class:`_Return` of a RETURN
that ends its routine (so a FUNCTION's result costs no exception); a block
counts each statement against the step budget and, only when a hook is
attached, hands it to ``on_statement`` as a :class:`~rplang.hooks.Step`
whose scope is the call's slots seen as a read-only mapping
(:class:`Locals`): with no hook, one ``is not None`` test per statement.
An expression given from outside (a constant, the debugger's ``print`` or
condition, :meth:`Interpreter.eval`) is compiled the same way against a
mapping of names instead of slots.

The common shapes are compiled to closures of their own, each a Python call
fewer: a built-in's call or HERE assigned to a variable stores into its
slot itself; ``MOVE v`` reads ``v``'s slot; a built-in's call with nothing
to evaluate or check (``getCorrection(Distance)``, ``ForceZ()``) calls its
implementation at once; a one-statement block without a hook runs it
without a loop; a routine's call is a closure made where it is compiled,
its callee, call site and kind bound.

Safety nets, each ending with a clear error and never a Python traceback:

* a step budget per execution (default 1,000,000 statements) names the
  innermost loop running when it is exhausted — an endless ``DO … WHILE
  TRUE`` ends at its own line;
* a call-depth limit turns runaway recursion into an error at the call;
* memory is bounded like steps: a string holds at most 1,000,000
  characters and an execution builds at most 100,000,000 by
  concatenation (strings are the only values that grow), each an error at
  the ``+``;
* numbers stay finite: an operator or built-in whose result would be
  infinite or NaN is an error at it (a literal beyond the largest double is
  the checker's), so no infinity ever reaches a motion, a WAIT or a report;
* every failure tells the backend to stop before the error leaves
  :meth:`Interpreter.execute`.

Error recovery: a runtime error carries its kind (``SENSOR``, ``ACTION``,
``MOTION``, ``CALIBRATION``, ``USER``, ``RUNTIME``; see
:data:`~rplang.errors.ERROR_KINDS`), named where the call into the backend,
the calibrations or a built-in failed (:func:`call_out`). ``TRY { body }
ON ERROR [KIND] { handler }`` runs the handler for an error of that kind
(every kind without one); the backend is not stopped, and the robot is where
the failed call left it: a refused motion did not move, a failed
calibration call added no tuple. In the handler ``errorMessage()`` and
``errorKind()`` read the error; ``RETRY [n];`` (a signal, as HALT is)
runs the body again, at most ``n`` times (default
:data:`DEFAULT_RETRIES`) per run of the TRY statement, after which the
error propagates with a note saying so. The safety limits above are
:class:`~rplang.errors.LimitReached`: no handler catches them.

Units: a program whose dimensions the checker proved (``Program.runtime_units``
false, every shipped program) runs on plain floats, compiled as above.
Otherwise its routines are compiled so that unit literals, pose components
and dimensioned built-ins make :class:`~rplang.units.Quantity` values,
``_apply`` refuses mixing two dimensions, a pose component or a WAIT one of
the wrong dimension (:func:`_as_number`), and built-ins see plain floats: a
RUNTIME error at the operand, as the checker's would be.

Lists are tuples (immutable): ``items[i]`` counts from 1 and is
bounds-checked, ``FOR item IN items`` walks one, ``append`` makes a new
one of at most :data:`~rplang.builtins.MAX_LIST_LENGTH` items.
"""

from __future__ import annotations

import contextlib
import math
import operator
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from typing import Any, TypeVar

from rplang import ast, messages, units
from rplang.backends.base import Backend, BackendError, GuardsMotions, guards_unsupported
from rplang.binding import CalibrationUseError
from rplang.builtins import Builtin, BuiltinError, Impl, Runtime
from rplang.calibrations import Calibrations
from rplang.checker import Program
from rplang.errors import CallSite, LimitReached, RpRuntimeError, Span
from rplang.geometry import COMPONENTS, AngleError, Pose
from rplang.hooks import Step
from rplang.units import Quantity
from rplang.values import (
    ANY,
    BOOL,
    LIST,
    MAPPING,
    NONE,
    NUMBER,
    POSE,
    STRING,
    MappingValue,
    Value,
    numbers_equal,
    show,
    type_name,
)
from rplang.walk import walk

DEFAULT_MAX_STEPS = 1_000_000
#: The longest string a program may build, in characters.
MAX_STRING_LENGTH = 1_000_000
#: The characters an execution may build by concatenation in all (so at most ~100 MB-400 MB live).
MAX_STRING_TOTAL = 100_000_000
MAX_CALL_DEPTH = 200
#: How often ``RETRY;`` without a limit runs a TRY block again.
DEFAULT_RETRIES = 3
_PYTHON_RECURSION_LIMIT = 20_000
_T = TypeVar("_T")


class NestedTooDeeply(RpRuntimeError):
    """Python's own recursion limit was reached: the run ends (it is not one execution's failure)."""


class _Unset:
    """The value of a slot before its variable's first assignment (None is a value: a PROCEDURE's result)."""

    __slots__ = ()

    def __repr__(self) -> str:
        return "<unassigned>"


_UNSET: Any = _Unset()

#: A routine call's variables, one slot each (see :class:`_Routine`); ``_UNSET`` until assigned.
Slots = list[Any]
#: A compiled expression: its value, given the variables (a routine's slots, or a mapping of names).
Eval = Callable[[Any], Value]


class _Return:
    """What a RETURN statement's closure gives back: the routine ends with ``value``."""

    __slots__ = ("value",)

    def __init__(self, value: Value) -> None:
        self.value = value


_RETURN_NONE = _Return(None)
#: A compiled statement: None, or the RETURN that ends the routine.
Exec = Callable[[Slots], _Return | None]


class _RetrySignal(Exception):
    def __init__(self, limit: int, span: Span) -> None:
        self.limit = limit
        self.span = span


class _HaltSignal(Exception):
    def __init__(self, span: Span) -> None:
        self.span = span


class Locals(Mapping[str, Value]):
    """A routine call's variables as a read-only, live mapping (name → value) over its slots: the assigned ones.

    What a :class:`~rplang.hooks.Step` shows as its scope; in the order the routine declares them (parameters,
    then assignments in source order).
    """

    __slots__ = ("_index", "_slots")

    def __init__(self, index: Mapping[str, int], slots: Slots) -> None:
        self._index, self._slots = index, slots

    def __getitem__(self, name: str) -> Value:
        value = self._slots[self._index[name]]
        if value is _UNSET:
            raise KeyError(name)
        result: Value = value
        return result

    def __iter__(self) -> Iterator[str]:
        return (name for name, i in self._index.items() if self._slots[i] is not _UNSET)

    def __len__(self) -> int:
        return sum(1 for value in self._slots if value is not _UNSET)

    def __repr__(self) -> str:
        return f"Locals({dict(self)!r})"


@dataclass(slots=True)
class _Routine:
    """A routine and its slots: parameters first, then every name it assigns (FOR variables too), in source order.

    ``body`` is compiled at the routine's first call (:meth:`compile`, under the run's recursion guard), so a
    routine never called costs nothing.
    """

    node: ast.Routine
    index: dict[str, int] = field(default_factory=dict)  # each variable's slot
    blank: Slots = field(default_factory=list)  # the slots after the parameters, unassigned
    body: Exec | None = None

    def compile(self, it: Interpreter) -> Exec:
        names = [p.name for p in self.node.params]
        for node in walk(self.node):
            if isinstance(node, ast.Assign):
                names.append(node.name)
            elif isinstance(node, ast.For | ast.ForIn):
                names.append(node.var)
        self.index = {name: i for i, name in enumerate(dict.fromkeys(names))}
        self.blank = [_UNSET] * (len(self.index) - len(self.node.params))
        self.body = _Compiler(it, self.index, self.node.name).block(self.node.body)
        return self.body


class Interpreter:
    """Evaluates one execution of a checked :class:`Program` at a time, on a backend.

    ``calibrations`` serves the mapping built-ins; ``on_statement`` (if given)
    sees every statement just before it runs, as a :class:`~rplang.hooks.Step`
    (the one hook the tracer, the debugger and coverage share). The run of N
    executions, the report, the store and the trace belong to
    :mod:`rplang.session`. Backend, built-ins, output, step budget and hook are
    fixed at construction: the compiled routines hold them.
    """

    def __init__(
        self,
        program: Program,
        backend: Backend,
        builtins: dict[str, Builtin],
        *,
        calibrations: Calibrations | None = None,
        out: Callable[[str], None] = print,
        max_steps: int = DEFAULT_MAX_STEPS,
        on_statement: Callable[[Step], None] | None = None,
    ) -> None:
        self.program = program
        self.backend = backend
        self.builtins = builtins
        self.out = out
        self.max_steps = max_steps
        self.globals: dict[str, Value] = dict(program.taught_poses)
        self.calibrations = calibrations if calibrations is not None else Calibrations(backend)
        self.on_statement = on_statement
        self.steps = 0
        self.moves = 0
        self.string_chars = 0  # characters built by concatenation in this execution
        self.loops: list[ast.Stmt] = []
        self.calls: list[CallSite] = []  # the call stack below the entry program, outermost first
        self.routines: list[str] = []  # the routines being run, the entry program first
        self.stopped_early: bool | None = None  # did the last guarded motion stop early? (None: none ran)
        self.warnings: list[str] = []  # this execution's, e.g. "file:line: the guarded motion reached …"
        self._unmet: str | None = None  # the last guarded motion's unmet UNTIL, until stoppedEarly() asks
        self.handling: list[RpRuntimeError] = []  # the errors the running ON ERROR handlers handle, innermost last
        self._compiled = {name: _Routine(routine) for name, routine in program.routines.items()}
        entry = program.entry
        self._entry = self._compiled.get(entry.name) or _Routine(entry)
        self._enter = self._invoker(self._entry, None)
        self.started = False  # the globals are set and do not change (the compiled routines may hold them)
        self.units = program.runtime_units  # values carry their dimension (rplang.units)

    # ---- running
    def start(self) -> None:
        """Before the first execution: the constants and mappings (s_ref is obtained at a mapping's first use)."""
        self._guarded(self._start)

    def _start(self) -> None:
        self.started = False
        for routine in (*self._compiled.values(), self._entry):  # compiled again with the globals set below
            routine.body = None
        for const in self.program.constants:
            self.globals[const.name] = self.eval(const.value, {})
        for name, spec in self.program.mappings.items():
            frame = self.globals.get(spec.position)
            self.globals[name] = MappingValue(spec, frame if isinstance(frame, Pose) else None)
        self.started = True

    def execute(self) -> Span | None:
        """One execution of the entry program; the span of the HALT that ended it, if one did.

        A runtime error stops the backend and propagates; ``steps`` and
        ``moves`` then count what the execution did before it.
        """
        self.steps = self.moves = self.string_chars = 0
        if self.loops or self.calls or self.routines or self.handling:  # (each is emptied as it was filled, but
            for stack in (self.loops, self.calls, self.routines, self.handling):  # an interrupt may land between)
                stack.clear()
        self.stopped_early = self._unmet = None
        self.warnings = []
        try:
            self._guarded(self._enter, [])
        except _HaltSignal as halt:
            return halt.span
        finally:
            if self._unmet is not None:  # (_flush_unmet's test: a call fewer an execution)
                self._flush_unmet()
        return None

    def eval(self, node: ast.Expr, scope: Mapping[str, Value]) -> Value:
        """The value of ``node`` with the variables of ``scope``, then the globals (a constant, the debugger's)."""
        return _Compiler(self, None, None).expr(node)(scope)

    def _guarded(self, run: Callable[..., _T], *args: Any) -> _T:
        """``run(*args)`` with deep recursion allowed; on any failure the backend is stopped (a HALT is none);
        Python's recursion limit is an error."""
        old_limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(old_limit, _PYTHON_RECURSION_LIMIT))
        try:
            return run(*args)
        except RecursionError:
            self.stop()
            raise NestedTooDeeply("the program is nested too deeply to run", self.program.entry.span) from None
        except _HaltSignal:
            raise
        except BaseException:
            self.stop()
            raise
        finally:
            sys.setrecursionlimit(old_limit)

    def stop(self) -> None:
        """Tell the backend to stop; a failing stop must not hide the error that led here."""
        with contextlib.suppress(BackendError):
            self.backend.stop()

    # ---- routines
    def _invoker(self, routine: _Routine, site: CallSite | None) -> Callable[..., Value]:
        """The call of ``routine`` from ``site`` (None: the entry program, which has no call site): given its
        arguments (not changed: its slots are a new list), it runs the routine; a second argument, the caller's
        variables, is not used (a call without arguments is this function's partial, called as every compiled
        expression is: a frame fewer). The interpreter's stacks are bound here: they live as long as it."""
        it, node, calls, routines = self, routine.node, self.calls, self.routines
        name, function, span = node.name, node.kind == "FUNCTION", node.span if site is None else site.span

        def invoke(args: list[Value], caller: Any = None) -> Value:
            if len(routines) >= MAX_CALL_DEPTH:
                raise LimitReached(
                    f"calls nested {MAX_CALL_DEPTH} deep when calling '{name}': "
                    "does a recursive FUNCTION or PROCEDURE lack a base case?",
                    span,
                )
            body = routine.body or routine.compile(it)
            if site is not None:
                calls.append(site)
            routines.append(name)
            try:
                returned = body(args + routine.blank)
            except RpRuntimeError as error:
                if not error.calls:  # the innermost routine the error passes names the whole chain
                    error.calls = tuple(reversed(calls))
                raise
            finally:
                routines.pop()
                if site is not None:
                    calls.pop()
            if returned is not None:
                return returned.value
            if function:
                raise RpRuntimeError(f"FUNCTION '{name}' ended without RETURN", node.name_span)
            return None

        return invoke

    # ---- what statements share
    def _out_of_steps(self, stmt: ast.Stmt) -> None:
        where = self.loops[-1] if self.loops else stmt
        what = {ast.DoWhile: "DO … WHILE loop", ast.While: "WHILE loop", ast.For: "FOR loop"}.get(
            type(where), "program"
        )
        raise LimitReached(
            f"step budget of {self.max_steps:,} statements exhausted in this {what}: "
            "does it ever end? (raise the budget with --max-steps)",
            where.span,
        )

    def _guarded_move(self, node: ast.Move, target: Pose, condition: Callable[[], bool]) -> None:
        """``MOVE … UNTIL cond``: the backend checks ``condition`` along the path; an unmet one is a warning."""
        if not isinstance(self.backend, GuardsMotions):
            raise RpRuntimeError(guards_unsupported(self.backend.name), node.span)
        self._flush_unmet()
        self.stopped_early = call_out(node.span, self.backend.move_until, target, node.kind, condition, kind="MOTION")
        if not self.stopped_early:
            where = f"{node.span.file}:{node.span.line}"
            self._unmet = f"{where}: the guarded motion reached its target without meeting its UNTIL condition"

    def guard_outcome(self) -> bool | None:
        """``stoppedEarly()``: the last guarded motion's outcome; asking for it handles an unmet condition,
        so it is no warning."""
        self._unmet = None
        return self.stopped_early

    def _flush_unmet(self) -> None:
        """An unmet UNTIL the program never asked about (stoppedEarly()) becomes the execution's warning."""
        if self._unmet is not None:
            self.warnings.append(self._unmet)
            self._unmet = None

    def handled_error(self) -> RpRuntimeError | None:
        """The error the innermost running ON ERROR handler handles (errorMessage(), errorKind())."""
        return self.handling[-1] if self.handling else None

    def _concatenate(self, left: str, right: str, node: ast.Binary) -> str:
        """``left + right``, within the string length and the execution's allocation budget."""
        length = len(left) + len(right)
        if length > MAX_STRING_LENGTH:
            raise LimitReached(
                f"the string would be {length:,} characters long: at most {MAX_STRING_LENGTH:,} are allowed",
                node.op_span,
            )
        self.string_chars += length
        if self.string_chars > MAX_STRING_TOTAL:
            raise LimitReached(
                f"this execution has built {MAX_STRING_TOTAL:,} characters of strings, all it may: "
                "does a loop grow a string without end?",
                node.op_span,
            )
        return left + right


#: The Python types a built-in parameter's static type accepts at once (any other value is checked by type_name).
_EXACT_TYPES: dict[str, tuple[type, ...]] = {
    NUMBER: (float, int), BOOL: (bool,), STRING: (str,), POSE: (Pose,), MAPPING: (MappingValue,), LIST: (tuple,),
    NONE: (type(None),),
}  # fmt: skip


class _Compiler:
    """Compiles one routine's statements (``index``: its slots) or one expression (``index`` None: read the
    variables from a mapping) to closures; see the module docstring. Dispatch tables keyed by node type, as
    the checker's."""

    def __init__(self, it: Interpreter, index: dict[str, int] | None, routine: str | None) -> None:
        self.it, self.index, self.routine = it, index, routine
        self._stmts: dict[type, Callable[[Any], Exec]] = {
            ast.Assign: self._assign,
            ast.Move: self._move,
            ast.If: self._if,
            ast.DoWhile: self._loop,
            ast.While: self._loop,
            ast.For: self._for,
            ast.CallStmt: self._call_stmt,
            ast.Return: self._return,
            ast.Wait: self._wait,
            ast.Print: self._print,
            ast.Halt: self._halt,
            ast.ForIn: self._for_in,
            ast.Try: self._try,
            ast.Retry: self._retry,
            ast.Raise: self._raise,
        }
        self._exprs: dict[type, Callable[[Any], Eval]] = {
            ast.Number: self._literal,
            ast.String: self._literal,
            ast.Bool: self._literal,
            ast.Here: self._here,
            ast.Var: self._var,
            ast.Call: self._call,
            ast.PoseLiteral: self._pose_literal,
            ast.Component: self._component,
            ast.Unary: self._unary,
            ast.Binary: self._binary,
            ast.ListLiteral: self._list,
            ast.Index: self._index,
        }

    # ---- statements
    def block(self, body: tuple[ast.Stmt, ...]) -> Exec:
        """The statements in order: each counted against the step budget and shown to the hook before it runs."""
        it, limit, hook, index = self.it, self.it.max_steps, self.it.on_statement, self.index or {}
        compiled = tuple((stmt, self._stmts[type(stmt)](stmt)) for stmt in body)
        if len(compiled) == 1 and hook is None:  # (an IF's branch, a TRY's body, a short routine: no loop)
            ((stmt, code),) = compiled

            def one(slots: Slots) -> _Return | None:
                steps = it.steps = it.steps + 1
                if steps > limit:
                    it._out_of_steps(stmt)
                returned = code(slots)
                return returned if returned.__class__ is _Return else None  # (a call's value is no RETURN)

            return one

        def run(slots: Slots) -> _Return | None:
            scope = None if hook is None else Locals(index, slots)
            for stmt, code in compiled:
                steps = it.steps = it.steps + 1
                if steps > limit:
                    it._out_of_steps(stmt)
                if scope is not None:
                    hook(Step(it, stmt, scope))  # type: ignore[misc]
                returned = code(slots)
                if returned is not None and returned.__class__ is _Return:  # (a call's value is no RETURN)
                    return returned
            return None

        return run

    def _slot(self, name: str) -> int:
        assert self.index is not None, "statements are compiled in a routine"
        return self.index[name]

    def _tick(self, loop: ast.Stmt) -> Callable[[], None]:
        """Count a loop's iteration, so an empty body still exhausts the budget."""
        it, limit = self.it, self.it.max_steps

        def tick() -> None:
            steps = it.steps = it.steps + 1
            if steps > limit:
                it._out_of_steps(loop)

        return tick

    def _assign(self, node: ast.Assign) -> Exec:
        i, call = self._slot(node.name), node.value
        if isinstance(call, ast.Call) and call.name not in self.it._compiled:  # a built-in's call stores its value
            return self._call(call, into=i)  # type: ignore[return-value]  # its value is ignored: no _Return
        if isinstance(call, ast.Here):  # at = HERE: the same
            return self._here(call, into=i)  # type: ignore[return-value]
        value = self.expr(node.value)

        def assign(slots: Slots) -> None:
            slots[i] = value(slots)

        return assign

    def _move(self, node: ast.Move) -> Exec:
        it, kind, span, target_span = self.it, node.kind, node.span, node.target.span
        move = it.backend.move
        until = None if node.until is None else self.truth(node.until, "UNTIL")
        known, held, target = self._operand(node.target)
        fixed = held if known and isinstance(held, Pose) else None  # MOVE pref or {x: 10, ...}: a pose, made once
        local = self._local(node.target)  # MOVE offsetest: its slot, read here (a call fewer)

        def refused(value: Value) -> RpRuntimeError:
            if value is _UNSET:  # only a slot read gives it (a global's read raises its own error)
                assert isinstance(node.target, ast.Var)
                return _unassigned(node.target)
            return RpRuntimeError(messages.needs("MOVE", "pose", type_name(value)), target_span)

        def run(slots: Slots) -> None:
            pose: Value
            if fixed is not None:
                pose = fixed
            else:
                pose = target(slots) if local is None else slots[local]
                if not isinstance(pose, Pose):
                    raise refused(pose)
            if until is None:
                try:
                    move(pose, kind)
                except _CALLED_OUT as error:
                    raise _failed(error, span, "MOTION") from None
            else:  # the condition is evaluated by the backend, along the path
                it._guarded_move(node, pose, lambda: until(slots))
            it.moves += 1

        return run

    def _if(self, node: ast.If) -> Exec:
        condition, then = self.truth(node.condition, "IF"), self.block(node.then)
        otherwise = None if node.otherwise is None else self.block(node.otherwise)

        def run(slots: Slots) -> _Return | None:
            if condition(slots):
                return then(slots)
            return None if otherwise is None else otherwise(slots)

        return run

    def _loop(self, node: ast.DoWhile | ast.While) -> Exec:
        """WHILE tests its condition before each run of the body, DO … WHILE after it; each iteration is a step."""
        it, body, condition, tick = (
            self.it,
            self.block(node.body),
            self.truth(node.condition, "WHILE"),
            self._tick(node),
        )
        test_first = isinstance(node, ast.While)

        def run(slots: Slots) -> _Return | None:
            it.loops.append(node)
            try:
                if test_first and not condition(slots):
                    return None
                while True:
                    returned = body(slots)
                    if returned is not None:
                        return returned
                    if test_first:
                        tick()
                    if not condition(slots):
                        return None
                    if not test_first:
                        tick()
            finally:
                it.loops.pop()

        return run

    def _for(self, node: ast.For) -> Exec:
        it, i, body, tick = self.it, self._slot(node.var), self.block(node.body), self._tick(node)
        first, last = self.number(node.start, "FOR"), self.number(node.stop, "TO")
        by = None if node.step is None else self.number(node.step, "STEP")
        step_span = node.step.span if node.step is not None else node.span

        def run(slots: Slots) -> _Return | None:
            start, stop = first(slots), last(slots)
            step = 1.0 if by is None else by(slots)
            if step == 0:
                raise RpRuntimeError(messages.STEP_ZERO, step_span)
            it.loops.append(node)
            try:
                counter = start
                while (counter <= stop) if step > 0 else (counter >= stop):
                    slots[i] = counter
                    returned = body(slots)
                    if returned is not None:
                        return returned
                    tick()
                    counter += step
                return None
            finally:
                it.loops.pop()

        return run

    def _for_in(self, node: ast.ForIn) -> Exec:
        it, i, items, body = self.it, self._slot(node.var), self.expr(node.items), self.block(node.body)
        tick, items_span = self._tick(node), node.items.span

        def run(slots: Slots) -> _Return | None:
            values = items(slots)
            if not isinstance(values, tuple):
                raise RpRuntimeError(messages.needs("FOR … IN", "list", type_name(values)), items_span)
            it.loops.append(node)
            try:
                for item in values:
                    slots[i] = item
                    returned = body(slots)
                    if returned is not None:
                        return returned
                    tick()
                return None
            finally:
                it.loops.pop()

        return run

    def _try(self, node: ast.Try) -> Exec:
        it, body, handler, kind = self.it, self.block(node.body), self.block(node.handler), node.kind

        def run(slots: Slots) -> _Return | None:
            retries = 0
            while True:
                try:
                    return body(slots)
                except LimitReached:
                    raise
                except RpRuntimeError as error:
                    if kind is not None and error.error_kind != kind:
                        raise
                    caught = error
                it.handling.append(caught)
                try:
                    return handler(slots)
                except _RetrySignal as retry:
                    if retries >= retry.limit:
                        where = f"{retry.span.line}:{retry.span.column}"
                        times = "once" if retries == 1 else f"{retries} times"
                        caught.notes = (
                            *caught.notes,
                            f"the TRY block was run again {times}, the limit of the RETRY at {where}",
                        )
                        raise caught from None
                    retries += 1
                finally:
                    it.handling.pop()

        return run

    def _retry(self, node: ast.Retry) -> Exec:
        it, span = self.it, node.span
        limit = None if node.limit is None else self.number(node.limit, "RETRY")

        def run(slots: Slots) -> None:
            times = float(DEFAULT_RETRIES) if limit is None else limit(slots)
            if times < 0 or not times.is_integer():
                raise RpRuntimeError(f"RETRY needs a whole number of times, 0 or more, got {show(times)}", span)
            raise _RetrySignal(int(min(times, it.max_steps)), span)

        return run

    def _raise(self, node: ast.Raise) -> Exec:
        it, span = self.it, node.span
        if node.message is None:  # in a handler (the checker saw to it): the error being handled, as it was

            def again(slots: Slots) -> None:
                raise it.handling[-1] from None

            return again
        message = self.expr(node.message)

        def run(slots: Slots) -> None:
            raise RpRuntimeError(show(message(slots)), span, "USER")

        return run

    def _call_stmt(self, node: ast.CallStmt) -> Exec:
        return self._call(node.call)  # type: ignore[return-value]  # its value is ignored: no _Return

    def _return(self, node: ast.Return) -> Exec:
        if node.value is None:
            return lambda slots: _RETURN_NONE
        value = self.expr(node.value)
        return lambda slots: _Return(value(slots))

    def _wait(self, node: ast.Wait) -> Exec:
        seconds, span, seconds_span, wait = (
            self.number(node.seconds, "WAIT", "WAIT"),
            node.span,
            node.seconds.span,
            self.it.backend.wait,
        )

        def run(slots: Slots) -> None:
            duration = seconds(slots)
            if duration < 0:
                raise RpRuntimeError(f"WAIT needs a duration of 0 s or more, got {show(duration)}", seconds_span)
            call_out(span, wait, duration)

        return run

    def _print(self, node: ast.Print) -> Exec:
        out, values = self.it.out, tuple(self.expr(v) for v in node.values)

        def run(slots: Slots) -> None:
            out(" ".join(show(value(slots)) for value in values))

        return run

    def _halt(self, node: ast.Halt) -> Exec:
        span = node.span

        def run(slots: Slots) -> None:
            raise _HaltSignal(span)

        return run

    # ---- expressions
    def expr(self, node: ast.Expr) -> Eval:
        return self._exprs[type(node)](node)

    def truth(self, node: ast.Expr, what: str, negated: bool = False) -> Callable[[Any], bool]:
        """``node`` where TRUE or FALSE is needed (a condition, an operand of NOT, AND, OR); ``negated``: its
        NOT, in the same call (``NOT atReference(…)`` ends every Case 2 loop's iteration)."""
        value, span = self.expr(node), node.span
        if _gives_truth(node):
            if negated:
                return lambda slots: not value(slots)
            return value  # type: ignore[return-value]

        def truth(slots: Any) -> bool:
            result = value(slots)
            if result is True or result is False:
                return result is not negated
            raise RpRuntimeError(f"{what} needs TRUE or FALSE, got a {type_name(result)}", span)

        return truth

    def number(self, node: ast.Expr, what: str, where: str | None = None) -> Callable[[Any], float]:
        """``node`` where a plain number is needed (FOR's bounds, WAIT, RETRY, a list index, a pose component);
        ``where`` (a component's name, or "WAIT") refuses a run-time quantity of another dimension."""
        value, span = self.expr(node), node.span

        def number(slots: Any) -> float:
            result = value(slots)
            return result if result.__class__ is float else _as_number(result, what, span, where)

        return number

    def _literal(self, node: ast.Number | ast.String | ast.Bool) -> Eval:
        value = self._literal_value(node)
        return lambda slots: value

    def _literal_value(self, node: ast.Number | ast.String | ast.Bool) -> Value:
        """A literal's value: a number with a unit is a :class:`~rplang.units.Quantity` where units are checked
        at run time."""
        if isinstance(node, ast.Number) and node.unit is not None and self.it.units:
            return units.tagged(node.value, units.DIMENSIONS[node.unit])
        return node.value

    def _here(self, node: ast.Here, into: int | None = None) -> Eval:
        """HERE; ``into``, a slot its value is stored in (an assignment's)."""
        pose, span = self.it.backend.pose, node.span

        def here(slots: Any) -> Value:
            try:
                result: Pose = pose()
            except _CALLED_OUT as error:
                raise _failed(error, span) from None
            if into is not None:
                slots[into] = result
            return result

        return here

    def _local(self, node: ast.Expr) -> int | None:
        """The slot of ``node`` where it is a variable of the routine being compiled (not a global); else None."""
        if not isinstance(node, ast.Var) or self.index is None or self._known(node)[0]:
            return None
        return self.index.get(node.name)

    def _var(self, node: ast.Var) -> Eval:
        name, globals_ = node.name, self.it.globals
        known, fixed = self._known(node)
        if known:
            return lambda slots: fixed
        i = self._local(node)
        if i is not None:

            def local(slots: Slots) -> Value:
                value: Value = slots[i]
                if value is _UNSET:
                    raise _unassigned(node)
                return value

            return local

        def global_(slots: Any) -> Value:
            try:
                return globals_[name]
            except KeyError:
                raise _unassigned(node) from None

        if self.index is not None:
            return global_

        def scoped(scope: Mapping[str, Value]) -> Value:  # an expression from outside: the scope's, else a global
            try:
                return scope[name]
            except KeyError:
                return global_(scope)

        return scoped

    def _call(self, node: ast.Call, into: int | None = None) -> Eval:
        """A call; ``into``, a slot the value of a built-in's call is stored in (``x = getCorrection(m);``)."""
        it, args = self.it, tuple(self.expr(a) for a in node.args)
        routine = it._compiled.get(node.name)
        if routine is not None:
            invoke = it._invoker(routine, None if self.routine is None else CallSite(node.span, self.routine))
            if not args:  # ``graspRod();``: the call itself, with the caller's slots as its unused last argument
                return partial(invoke, [])
            return lambda slots: invoke([arg(slots) for arg in args])
        builtin = it.builtins.get(node.name)
        if builtin is None:  # pragma: no cover - the checker resolves every call
            raise RpRuntimeError(f"undefined procedure or function '{node.name}'", node.name_span)
        return self._builtin(node, builtin, args, into)

    def _builtin(self, node: ast.Call, builtin: Builtin, args: tuple[Eval, ...], into: int | None) -> Eval:
        """A call of a built-in: its arguments' types checked, its failures an error of its kind at the call."""
        it, impl, name = self.it, builtin.impl, node.name
        kind = "SENSOR" if builtin.sensor else "ACTION" if builtin.action else "RUNTIME"
        checks = tuple(
            (i, _EXACT_TYPES.get(want, ()), want, node.args[i].span)
            for i, want in enumerate(builtin.params[: len(args)])
            if want != ANY and self._static_type(node.args[i]) != want
        )
        known = [self._known(a) for a in node.args]
        if builtin.bind is not None and known and known[0][0] and not it.units and all(i for i, *_ in checks):
            return self._calling(node, builtin.bind(it, known[0][1]), args[1:], checks, kind, into, bound=True)
        fixed = tuple(value for _, value in known) if all(k for k, _ in known) else None  # no argument to evaluate
        if it.units:
            impl = _with_units(name, impl)
        return self._calling(node, impl, args, checks, kind, into, bound=False, fixed=fixed)

    def _calling(
        self,
        node: ast.Call,
        impl: Callable[..., Value],
        args: tuple[Eval, ...],
        checks: Any,
        kind: str,
        into: int | None,
        *,
        bound: bool,
        fixed: tuple[Value, ...] | None = None,
    ) -> Eval:
        """The call of a built-in: ``impl(it, values)``, or ``impl(*values)`` where it is ``bound`` to its first
        argument, known before the run (:attr:`Builtin.bind`; ``args`` the others). The arguments are checked
        against ``checks`` (an argument's index, its exact types, its type's name, its span) and a failure is
        an error of ``kind`` at the call: the same errors at the same positions either way. Its value is stored
        in slot ``into`` too, if given (an assignment's: a call fewer)."""
        it, span, name, isfinite = self.it, node.span, node.name, math.isfinite
        first = 1 if bound else 0  # the index in ``checks`` of the first argument evaluated here
        single = args[0] if len(args) == 1 else None  # (one argument: no list comprehension's call)
        if not checks and (not args if bound else fixed is not None):  # nothing to evaluate or check at the call
            at_once = impl if bound else partial(impl, it, fixed)

            def call_at_once(slots: Any) -> Value:  # getCorrection(Distance), ForceZ(), vacuumOn()
                try:
                    result = at_once()
                except _CALLED_OUT as error:
                    raise _failed(error, span, kind) from None
                if isinstance(result, float) and not isfinite(result):
                    raise _not_finite(name, result, span)
                if into is not None:
                    slots[into] = result
                return result

            return call_at_once

        def call(slots: Any) -> Value:  # (fixed arguments with checks: ``args`` gives the same values; its ending
            # is call_at_once's: keep the two the same)
            values: Sequence[Value]
            if single is not None:
                values = (single(slots),)
            else:
                values = [arg(slots) for arg in args] if args else ()
            for i, exact, want, arg_span in checks:
                value = values[i - first]
                if value.__class__ not in exact and type_name(value) != want:
                    raise RpRuntimeError(messages.argument_type(i + 1, name, want, type_name(value)), arg_span)
            try:
                result = impl(*values) if bound else impl(it, values)
            except _CALLED_OUT as error:
                raise _failed(error, span, kind) from None
            if isinstance(result, float) and not isfinite(result):  # a reading, distance() of far poses
                raise _not_finite(name, result, span)
            if into is not None:
                slots[into] = result
            return result

        return call

    def _known(self, node: ast.Expr) -> tuple[bool, Value]:
        """(True, its value) for an expression whose value is fixed before the routine runs: a literal, or in a
        routine a global once :meth:`Interpreter.start` has set them (constants, poses and mappings do not
        change after); else (False, None)."""
        if isinstance(node, ast.Number | ast.String | ast.Bool):
            return True, self._literal_value(node)
        globals_ = self.it.globals
        if isinstance(node, ast.Var) and self.it.started and self.index is not None and node.name in globals_:
            return True, globals_[node.name]
        return False, None

    def _static_type(self, node: ast.Expr) -> str:
        """The type ``node`` has whenever it has a value, where that is plain (a value fixed before the run, a pose
        literal); else ANY. A built-in's argument of its parameter's type needs no check at run time."""
        known, value = self._known(node)
        if known:
            return type_name(value)
        return POSE if isinstance(node, ast.PoseLiteral) else ANY

    def _list(self, node: ast.ListLiteral) -> Eval:
        items = tuple(self.expr(item) for item in node.items if not isinstance(item, ast.RowTuple))
        return lambda slots: tuple(item(slots) for item in items)

    def _index(self, node: ast.Index) -> Eval:
        target, index = self.expr(node.target), self.number(node.index, "a list index")
        target_span, index_span = node.target.span, node.index.span

        def run(slots: Any) -> Value:
            items = target(slots)
            if not isinstance(items, tuple):
                raise RpRuntimeError(messages.needs("'[…]'", "list", type_name(items)), target_span)
            i = index(slots)
            if not i.is_integer():
                raise RpRuntimeError(f"a list index is a whole number, got {show(i)}", index_span)
            if not 1 <= i <= len(items):
                raise RpRuntimeError(messages.out_of_range(show(i), len(items)), index_span)
            item: Value = items[int(i) - 1]
            return item

        return run

    def _fixed(self, node: ast.Expr) -> tuple[bool, Value]:
        """:meth:`_known`, and a pose literal of plain numbers (:meth:`_fixed_pose`): an operand that an operator's
        closure holds instead of calling for it (``HERE + {z: 20}``, ``ForceZ() < forcecontact``)."""
        if isinstance(node, ast.PoseLiteral):
            pose = self._fixed_pose(node)
            return pose is not None, pose
        return self._known(node)

    def _operand(self, node: ast.Expr) -> tuple[bool, Value, Eval]:
        """:meth:`_fixed`, and the operand's closure: where it is fixed, one giving that value (a pose literal
        is made once, not again by :meth:`expr`)."""
        fixed, constant = self._fixed(node)
        return fixed, constant, (lambda slots: constant) if fixed else self.expr(node)

    def _fixed_pose(self, node: ast.PoseLiteral) -> Pose | None:
        """The pose of a literal whose components are plain numbers known before the run (``{z: 20}``), made
        once; else None (an angle beyond the bound too: that is the run's error, at the component)."""
        known = [self._known(f.value) for f in node.fields]
        if all(k and value.__class__ is float for k, value in known):
            with contextlib.suppress(AngleError):
                parts: dict[str, Any] = {f.name: value for f, (_, value) in zip(node.fields, known, strict=True)}
                return Pose(**parts)
        return None

    def _pose_literal(self, node: ast.PoseLiteral) -> Eval:
        fields = tuple((f.name, self.number(f.value, f"component {f.name}", f.name)) for f in node.fields)
        spans = {f.name: f.value.span for f in node.fields}
        pose = self._fixed_pose(node)
        if pose is not None:  # e.g. {z: 20}: one pose, made here
            return lambda slots: pose

        def run(slots: Any) -> Value:
            parts = {name: value(slots) for name, value in fields}
            try:
                return Pose(**parts)
            except AngleError as error:  # beyond the bound: an error at that component's value
                raise RpRuntimeError(f"component {error}", spans.get(error.component, node.span)) from None

        return run

    def _component(self, node: ast.Component) -> Eval:
        target, name, target_span = self.expr(node.target), node.name, node.target.span
        if name not in COMPONENTS:  # pragma: no cover - the checker rejects it
            raise RpRuntimeError(messages.no_component(name), node.name_span)

        dim = units.component_dimension(name) if self.it.units else None

        def run(slots: Any) -> Value:
            pose = target(slots)
            if not isinstance(pose, Pose):
                raise RpRuntimeError(messages.needs(f"'.{name}'", "pose", type_name(pose)), target_span)
            return pose.component(name) if dim is None else Quantity(pose.component(name), dim)

        return run

    def _unary(self, node: ast.Unary) -> Eval:
        if node.op == "NOT":
            return self.truth(node.operand, "NOT", negated=True)
        value, span = self.expr(node.operand), node.span

        def negate(slots: Any) -> Value:
            result = value(slots)
            if isinstance(result, Pose):
                return -result
            if isinstance(result, bool) or not isinstance(result, float | int):
                raise RpRuntimeError(messages.cannot_negate(type_name(result)), span)
            return -result

        return negate

    def _binary(self, node: ast.Binary) -> Eval:
        op = node.op
        if op in ("AND", "OR"):
            left, right = self.truth(node.left, op), self.truth(node.right, op)
            if op == "AND":
                return lambda slots: left(slots) and right(slots)
            return lambda slots: left(slots) or right(slots)
        first = self.expr(node.left)
        if op == "+":
            isfinite, concatenate = math.isfinite, self.it._concatenate
            fixed, constant, second = self._operand(node.right)  # known before the run: held, not called

            def plus(slots: Any) -> Value:
                a = first(slots)
                b = constant if fixed else second(slots)
                if a.__class__ is Pose and b.__class__ is Pose:  # (as _apply: the fast path of p + {z: 20})
                    pose = a + b
                    if isfinite(pose.x + pose.y + pose.z + pose.a + pose.b + pose.c):  # finite: so is each part
                        return pose
                    return _finite_pose(pose, node)
                if isinstance(a, str) or isinstance(b, str):
                    return concatenate(show(a), show(b), node)
                return _apply(op, a, b, node)

            return plus
        order = _ORDER.get(op)
        if order is not None:  # two plain floats (nearly every comparison) need none of _apply's tests
            fixed, constant, second = self._operand(node.right)

            def compare(slots: Any) -> Value:
                a = first(slots)
                b = constant if fixed else second(slots)
                if a.__class__ is float and b.__class__ is float:
                    return order(a, b)
                return _apply(op, a, b, node)

            return compare
        second = self.expr(node.right)
        return lambda slots: _apply(op, first(slots), second(slots), node)


#: What a call into the backend, the calibrations or a built-in may raise: made a runtime error by :func:`_failed`.
_CALLED_OUT = (BackendError, CalibrationUseError, BuiltinError)


def _not_finite(name: str, result: float, span: Span) -> RpRuntimeError:
    """The error of a built-in whose result is infinite or NaN, at its call."""
    return RpRuntimeError(f"{name}(…) gave {show(result)}, not a finite number", span)


def _unassigned(var: ast.Var) -> RpRuntimeError:
    """The error of reading ``var`` before its first assignment, at the use."""
    return RpRuntimeError(f"variable '{var.name}' is used before it is assigned", var.span)


def _failed(error: Exception, span: Span | None, kind: str = "RUNTIME") -> RpRuntimeError:
    """The runtime error at ``span`` for a failed call: CALIBRATION for the calibrations', RUNTIME for a
    built-in's misuse, ``kind`` for the backend's (what the call asked of the cell: a reading, an action or a
    motion)."""
    if isinstance(error, CalibrationUseError):
        kind = "CALIBRATION"
    elif isinstance(error, BuiltinError):
        kind = "RUNTIME"
    return RpRuntimeError(str(error), span, kind)


def call_out(span: Span | None, action: Callable[..., Any], *args: Any, kind: str = "RUNTIME") -> Any:
    """Call into the backend, the calibrations or a built-in; their failures become runtime errors at ``span``
    (of the kind :func:`_failed` says)."""
    try:
        return action(*args)
    except _CALLED_OUT as error:
        raise _failed(error, span, kind) from None


def _with_units(name: str, impl: Impl) -> Impl:
    """A built-in where units are checked at run time: it sees plain numbers, its result has its dimension."""

    def call(rt: Runtime, args: Sequence[Value]) -> Value:
        plain = list(args)
        dim = units.builtin_dim(name, plain)
        result = impl(rt, plain)
        return result if dim is None or not _is_number(result) else units.tagged(result, dim)  # type: ignore[arg-type]

    return call


def _as_number(value: Value, what: str, span: Span, where: str | None = None) -> float:
    """``value`` where ``what`` needs a plain number (the slow path: not already a float); ``where`` (a pose
    component's name, or "WAIT") refuses a run-time quantity of another dimension."""
    if isinstance(value, bool) or not isinstance(value, float | int):
        raise RpRuntimeError(messages.needs(what, "number", type_name(value)), span)
    if where is not None and type(value) is Quantity:
        wrong = units.misplaced(where, value)
        if wrong is not None:
            raise RpRuntimeError(wrong, span)
    return float(value)


#: The binary operators whose result is TRUE or FALSE whatever their operands (else they are an error).
_TRUTH_OPERATORS = frozenset(("AND", "OR", "==", "!=", "<", "<=", ">", ">="))


def _gives_truth(node: ast.Expr) -> bool:
    """Is ``node``'s value TRUE or FALSE whenever it has one (a comparison, AND, OR, NOT)?"""
    if isinstance(node, ast.Binary):
        return node.op in _TRUTH_OPERATORS
    return isinstance(node, ast.Unary) and node.op == "NOT"


def _is_number(value: Value) -> bool:
    return value.__class__ is float or (isinstance(value, float | int) and not isinstance(value, bool))


def _finite_pose(result: Pose, node: ast.Binary) -> Pose:
    if not all(map(math.isfinite, result.values())):
        raise RpRuntimeError(messages.not_finite(f"a component of the pose {node.op} pose"), node.op_span)
    return result


_ARITHMETIC: dict[str, Callable[[float, float], float]] = {
    "+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv,
}  # fmt: skip
_ORDER: dict[str, Callable[[float, float], bool]] = {
    "<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge,
}  # fmt: skip


def _apply(op: str, left: Value, right: Value, node: ast.Binary) -> Value:
    """The one function that applies a binary operator (other than AND, OR and a string's +) to run-time values."""
    tl, tr = left.__class__, right.__class__
    if (tl is Quantity or tr is Quantity) and _is_number(left) and _is_number(right):  # unproven units (units)
        a, b = float(left), float(right)  # type: ignore[arg-type]
        da, db = units.dim_of(left), units.dim_of(right)
        if units.clash(op, da, db):
            assert da is not None and db is not None
            raise RpRuntimeError(units.mixed(op, da, units.shown(a, da), db, units.shown(b, db)), node.right.span)
        return units.tagged(_apply(op, a, b, node), units.result_dim(op, da, db))  # type: ignore[arg-type]
    if ((tl is float or tl is int) and (tr is float or tr is int)) or (_is_number(left) and _is_number(right)):
        a, b = float(left), float(right)  # type: ignore[arg-type]
        arithmetic = _ARITHMETIC.get(op)
        if arithmetic is not None:
            if op == "/" and b == 0:
                raise RpRuntimeError("division by zero", node.right.span)
            result = arithmetic(a, b)
            if not math.isfinite(result):  # an overflow is an error at the operator
                raise RpRuntimeError(messages.not_finite(f"{show(a)} {op} {show(b)}"), node.op_span)
            return result
        if op == "==":
            return numbers_equal(a, b)
        if op == "!=":
            return not numbers_equal(a, b)
        return _ORDER[op](a, b)
    if isinstance(left, Pose) and isinstance(right, Pose):
        if op == "+":
            return _finite_pose(left + right, node)
        if op == "-":
            return _finite_pose(left - right, node)
        if op == "==":
            return left.close_to(right)
        if op == "!=":
            return not left.close_to(right)
    elif op in ("==", "!=") and isinstance(left, tuple) and isinstance(right, tuple):
        same = len(left) == len(right) and all(_apply("==", a, b, node) for a, b in zip(left, right, strict=True))
        return same if op == "==" else not same
    elif op in ("==", "!="):
        same = type_name(left) == type_name(right) and left == right
        return same if op == "==" else not same
    elif op in ("+", "-") and isinstance(left, Pose) != isinstance(right, Pose):  # worded as the checker's
        number, at = (right, node.right) if isinstance(left, Pose) else (left, node.left)
        if isinstance(number, float | int) and not isinstance(number, bool):
            raise RpRuntimeError(messages.pose_and_number(op, show(float(number)), units.dim_of(number)), at.span)
    raise RpRuntimeError(messages.cannot_apply(op, type_name(left), type_name(right)), node.op_span)
