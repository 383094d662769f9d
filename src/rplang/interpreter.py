"""Tree-walking evaluation of a checked program.

Scopes: each routine call gets a dictionary of locals (parameters and the
variables it assigns); constants, poses, mappings and routines are global.
A variable exists from its first assignment; reading it earlier is a
runtime error at the use.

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
``errorKind()`` read the error; ``RETRY [n];`` (a signal, as RETURN is)
runs the body again, at most ``n`` times (default
:data:`DEFAULT_RETRIES`) per run of the TRY statement, after which the
error propagates with a note saying so. The safety limits above are
:class:`~rplang.errors.LimitReached`: no handler catches them.

Units: a program whose dimensions the checker proved (``Program.runtime_units``
false, every shipped program) runs on plain floats. Otherwise unit literals,
pose components and dimensioned built-ins make :class:`~rplang.units.Quantity`
values (the three ``_eval`` entries swapped at construction), ``_apply``
refuses mixing two dimensions, a pose component or a WAIT one of the wrong
dimension (``_number``), and built-ins see plain floats: a RUNTIME error at
the operand, as the checker's would be.

Lists are tuples (immutable): ``items[i]`` counts from 1 and is
bounds-checked, ``FOR item IN items`` walks one, ``append`` makes a new
one of at most :data:`~rplang.builtins.MAX_LIST_LENGTH` items.
"""

from __future__ import annotations

import contextlib
import functools
import math
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from rplang import ast, messages, units
from rplang.backends.base import Backend, BackendError, GuardsMotions, guards_unsupported
from rplang.builtins import Builtin, BuiltinError
from rplang.calibrations import Calibrations, CalibrationUseError
from rplang.checker import Program
from rplang.errors import CallSite, LimitReached, RpRuntimeError, Span
from rplang.geometry import COMPONENTS, AngleError, Pose
from rplang.hooks import Step
from rplang.units import Quantity
from rplang.values import MappingValue, Value, numbers_equal, show, type_name

DEFAULT_MAX_STEPS = 1_000_000
#: The longest string a program may build, in characters.
MAX_STRING_LENGTH = 1_000_000
#: The characters an execution may build by concatenation in all (so at most ~100 MB-400 MB live).
MAX_STRING_TOTAL = 100_000_000
MAX_CALL_DEPTH = 200
#: How often ``RETRY;`` without a limit runs a TRY block again.
DEFAULT_RETRIES = 3
_PYTHON_RECURSION_LIMIT = 20_000


class NestedTooDeeply(RpRuntimeError):
    """Python's own recursion limit was reached: the run ends (it is not one execution's failure)."""


class _ReturnSignal(Exception):
    def __init__(self, value: Value) -> None:
        self.value = value


class _RetrySignal(Exception):
    def __init__(self, limit: int, span: Span) -> None:
        self.limit = limit
        self.span = span


class _HaltSignal(Exception):
    def __init__(self, span: Span) -> None:
        self.span = span


class Interpreter:
    """Evaluates one execution of a checked :class:`Program` at a time, on a backend.

    ``calibrations`` serves the mapping built-ins; ``on_statement`` (if given)
    sees every statement just before it runs, as a :class:`~rplang.hooks.Step`
    (the one hook the tracer, the debugger and coverage share). The run of N
    executions, the report, the store and the trace belong to
    :mod:`rplang.session`.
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
        self.depth = 0
        self.loops: list[ast.Stmt] = []
        self.calls: list[CallSite] = []  # the call stack below the entry program, outermost first
        self.routines: list[str] = []  # the routines being run, the entry program first
        self.stopped_early: bool | None = None  # did the last guarded motion stop early? (None: none ran)
        self.warnings: list[str] = []  # this execution's, e.g. "file:line: the guarded motion reached …"
        self._unmet: str | None = None  # the last guarded motion's unmet UNTIL, until stoppedEarly() asks
        self.handling: list[RpRuntimeError] = []  # the errors the running ON ERROR handlers handle, innermost last
        self._exec: dict[type, Callable[[Any, dict[str, Value]], None]] = {
            ast.Assign: self._assign,
            ast.Move: self._move,
            ast.If: self._if,
            ast.DoWhile: self._do_while,
            ast.While: self._while,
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
        self._eval: dict[type, Callable[[Any, dict[str, Value]], Value]] = {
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
        self.units = program.runtime_units  # values carry their dimension (rplang.units)
        if self.units:
            self._eval[ast.Number] = self._quantity
            self._eval[ast.Component] = self._component_quantity

    # ---- running
    def start(self) -> None:
        """Before the first execution: the constants and mappings (s_ref is obtained at a mapping's first use)."""
        with self._guarded():
            env: dict[str, Value] = {}
            for const in self.program.constants:
                self.globals[const.name] = self.eval(const.value, env)
            for name, spec in self.program.mappings.items():
                frame = self.globals.get(spec.position)
                self.globals[name] = MappingValue(spec, frame if isinstance(frame, Pose) else None)

    def execute(self) -> Span | None:
        """One execution of the entry program; the span of the HALT that ended it, if one did.

        A runtime error stops the backend and propagates; ``steps`` and
        ``moves`` then count what the execution did before it.
        """
        entry = self.program.entry
        self.steps = self.moves = self.depth = self.string_chars = 0
        self.loops, self.calls, self.routines, self.handling = [], [], [], []
        self.stopped_early = self._unmet = None
        self.warnings = []
        with self._guarded():
            try:
                self._invoke(entry, [], entry.span)
            except _HaltSignal as halt:
                return halt.span
            finally:
                self._flush_unmet()
        return None

    @contextlib.contextmanager
    def _guarded(self) -> Iterator[None]:
        """Deep recursion allowed; on any failure the backend is stopped; Python's recursion limit is an error."""
        old_limit = sys.getrecursionlimit()
        sys.setrecursionlimit(max(old_limit, _PYTHON_RECURSION_LIMIT))
        try:
            yield
        except RecursionError:
            self.stop()
            raise NestedTooDeeply("the program is nested too deeply to run", self.program.entry.span) from None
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
    def _invoke(self, routine: ast.Routine, args: Sequence[Value], span: Span) -> Value:
        if self.depth >= MAX_CALL_DEPTH:
            raise LimitReached(
                f"calls nested {MAX_CALL_DEPTH} deep when calling '{routine.name}': "
                "does a recursive FUNCTION or PROCEDURE lack a base case?",
                span,
            )
        env: dict[str, Value] = {p.name: a for p, a in zip(routine.params, args, strict=True)}
        self.depth += 1
        if self.depth > 1:  # the entry program has no call site
            self.calls.append(CallSite(span, self.routines[-1]))
        self.routines.append(routine.name)
        try:
            self.block(routine.body, env)
        except _ReturnSignal as ret:
            return ret.value
        except RpRuntimeError as error:
            if not error.calls:  # the innermost routine the error passes names the whole chain
                error.calls = tuple(reversed(self.calls))
            raise
        finally:
            self.depth -= 1
            self.routines.pop()
            if self.depth > 0:
                self.calls.pop()
        if routine.kind == "FUNCTION":
            raise RpRuntimeError(f"FUNCTION '{routine.name}' ended without RETURN", routine.name_span)
        return None

    # ---- statements
    def block(self, body: tuple[ast.Stmt, ...], env: dict[str, Value]) -> None:
        for stmt in body:
            self.steps += 1
            if self.steps > self.max_steps:
                self._out_of_steps(stmt)
            if self.on_statement is not None:
                self.on_statement(Step(self, stmt, env))
            self._exec[type(stmt)](stmt, env)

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

    def _assign(self, node: ast.Assign, env: dict[str, Value]) -> None:
        env[node.name] = self.eval(node.value, env)

    def _move(self, node: ast.Move, env: dict[str, Value]) -> None:
        target = self.eval(node.target, env)
        if not isinstance(target, Pose):
            raise RpRuntimeError(messages.needs("MOVE", "pose", type_name(target)), node.target.span)
        if node.until is None:
            call_out(node.span, self.backend.move, target, node.kind, kind="MOTION")
        else:
            self._guarded_move(node, node.until, target, env)
        self.moves += 1

    def _guarded_move(self, node: ast.Move, until: ast.Expr, target: Pose, env: dict[str, Value]) -> None:
        """``MOVE … UNTIL cond``: the backend checks ``cond`` along the path; an unmet one is a warning."""
        if not isinstance(self.backend, GuardsMotions):
            raise RpRuntimeError(guards_unsupported(self.backend.name), node.span)
        condition = functools.partial(self._truth, until, env, "UNTIL")  # evaluated by the backend, along the path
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

    def _if(self, node: ast.If, env: dict[str, Value]) -> None:
        if self._truth(node.condition, env, "IF"):
            self.block(node.then, env)
        elif node.otherwise is not None:
            self.block(node.otherwise, env)

    def _do_while(self, node: ast.DoWhile, env: dict[str, Value]) -> None:
        self.loops.append(node)
        try:
            while True:
                self.block(node.body, env)
                if not self._truth(node.condition, env, "WHILE"):
                    break
                self._tick(node)
        finally:
            self.loops.pop()

    def _while(self, node: ast.While, env: dict[str, Value]) -> None:
        self.loops.append(node)
        try:
            while self._truth(node.condition, env, "WHILE"):
                self.block(node.body, env)
                self._tick(node)
        finally:
            self.loops.pop()

    def _tick(self, loop: ast.Stmt) -> None:
        """Count a loop's iteration, so an empty body still exhausts the budget."""
        self.steps += 1
        if self.steps > self.max_steps:
            self._out_of_steps(loop)

    def _for(self, node: ast.For, env: dict[str, Value]) -> None:
        start = self._number(node.start, env, "FOR")
        stop = self._number(node.stop, env, "TO")
        step = 1.0 if node.step is None else self._number(node.step, env, "STEP")
        if step == 0:
            raise RpRuntimeError(messages.STEP_ZERO, node.step.span if node.step else node.span)
        self.loops.append(node)
        try:
            i = start
            while (i <= stop) if step > 0 else (i >= stop):
                env[node.var] = i
                self.block(node.body, env)
                self._tick(node)
                i += step
        finally:
            self.loops.pop()

    def _for_in(self, node: ast.ForIn, env: dict[str, Value]) -> None:
        items = self.eval(node.items, env)
        if not isinstance(items, tuple):
            raise RpRuntimeError(messages.needs("FOR … IN", "list", type_name(items)), node.items.span)
        self.loops.append(node)
        try:
            for item in items:
                env[node.var] = item
                self.block(node.body, env)
                self._tick(node)
        finally:
            self.loops.pop()

    def _try(self, node: ast.Try, env: dict[str, Value]) -> None:
        retries = 0
        while True:
            try:
                self.block(node.body, env)
                return
            except LimitReached:
                raise
            except RpRuntimeError as error:
                if node.kind is not None and error.error_kind != node.kind:
                    raise
                caught = error
            self.handling.append(caught)
            try:
                self.block(node.handler, env)
                return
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
                self.handling.pop()

    def _retry(self, node: ast.Retry, env: dict[str, Value]) -> None:
        limit = float(DEFAULT_RETRIES) if node.limit is None else self._number(node.limit, env, "RETRY")
        if limit < 0 or not limit.is_integer():
            raise RpRuntimeError(f"RETRY needs a whole number of times, 0 or more, got {show(limit)}", node.span)
        raise _RetrySignal(int(min(limit, self.max_steps)), node.span)

    def _raise(self, node: ast.Raise, env: dict[str, Value]) -> None:
        raise RpRuntimeError(show(self.eval(node.message, env)), node.span, "USER")

    def handled_error(self) -> RpRuntimeError | None:
        """The error the innermost running ON ERROR handler handles (errorMessage(), errorKind())."""
        return self.handling[-1] if self.handling else None

    def _call_stmt(self, node: ast.CallStmt, env: dict[str, Value]) -> None:
        self._call(node.call, env)

    def _return(self, node: ast.Return, env: dict[str, Value]) -> None:
        raise _ReturnSignal(None if node.value is None else self.eval(node.value, env))

    def _wait(self, node: ast.Wait, env: dict[str, Value]) -> None:
        seconds = self._number(node.seconds, env, "WAIT", "WAIT")
        if seconds < 0:
            raise RpRuntimeError(f"WAIT needs a duration of 0 s or more, got {show(seconds)}", node.seconds.span)
        call_out(node.span, self.backend.wait, seconds)

    def _print(self, node: ast.Print, env: dict[str, Value]) -> None:
        self.out(" ".join(show(self.eval(v, env)) for v in node.values))

    def _halt(self, node: ast.Halt, env: dict[str, Value]) -> None:
        raise _HaltSignal(node.span)

    # ---- expressions
    def eval(self, node: ast.Expr, env: dict[str, Value]) -> Value:
        return self._eval[type(node)](node, env)

    def _truth(self, node: ast.Expr, env: dict[str, Value], what: str) -> bool:
        value = self.eval(node, env)
        if not isinstance(value, bool):
            raise RpRuntimeError(f"{what} needs TRUE or FALSE, got a {type_name(value)}", node.span)
        return value

    def _number(self, node: ast.Expr, env: dict[str, Value], what: str, where: str | None = None) -> float:
        """A plain number; ``where`` (a component's name, or "WAIT") refuses a run-time quantity of another
        dimension."""
        value = self.eval(node, env)
        if isinstance(value, bool) or not isinstance(value, float | int):
            raise RpRuntimeError(messages.needs(what, "number", type_name(value)), node.span)
        if where is not None and type(value) is Quantity:
            wrong = units.misplaced(where, value)
            if wrong is not None:
                raise RpRuntimeError(wrong, node.span)
        return float(value)

    def _literal(self, node: ast.Number | ast.String | ast.Bool, env: dict[str, Value]) -> Value:
        return node.value

    def _quantity(self, node: ast.Number, env: dict[str, Value]) -> Value:
        return units.tagged(node.value, units.DIMENSIONS[node.unit]) if node.unit is not None else node.value

    def _here(self, node: ast.Here, env: dict[str, Value]) -> Value:
        pose: Pose = call_out(node.span, self.backend.pose)
        return pose

    def _var(self, node: ast.Var, env: dict[str, Value]) -> Value:
        try:
            return env[node.name]
        except KeyError:
            pass
        try:
            return self.globals[node.name]
        except KeyError:
            raise RpRuntimeError(f"variable '{node.name}' is used before it is assigned", node.span) from None

    def _call(self, node: ast.Call, env: dict[str, Value]) -> Value:
        args = [self.eval(a, env) for a in node.args]
        routine = self.program.routines.get(node.name)
        if routine is not None:
            return self._invoke(routine, args, node.span)
        builtin = self.builtins[node.name]
        dim = units.builtin_dim(node.name, args) if self.units else None  # and the arguments made plain
        for i, (value, want) in enumerate(zip(args, builtin.params, strict=False)):
            if want != "any" and type_name(value) != want:
                raise RpRuntimeError(
                    messages.argument_type(i + 1, node.name, want, type_name(value)), node.args[i].span
                )
        kind = "SENSOR" if builtin.sensor else "ACTION" if builtin.action else "RUNTIME"
        result: Value = call_out(node.span, builtin.impl, self, args, kind=kind)
        if isinstance(result, float) and not math.isfinite(result):  # a backend's reading, distance() of far poses
            raise RpRuntimeError(f"{node.name}(…) gave {show(result)}, not a finite number", node.span)
        return result if dim is None or not _is_number(result) else units.tagged(result, dim)  # type: ignore[arg-type]

    def _list(self, node: ast.ListLiteral, env: dict[str, Value]) -> Value:
        return tuple(self.eval(item, env) for item in node.items if not isinstance(item, ast.RowTuple))

    def _index(self, node: ast.Index, env: dict[str, Value]) -> Value:
        items = self.eval(node.target, env)
        if not isinstance(items, tuple):
            raise RpRuntimeError(messages.needs("'[…]'", "list", type_name(items)), node.target.span)
        i = self._number(node.index, env, "a list index")
        if not i.is_integer():
            raise RpRuntimeError(f"a list index is a whole number, got {show(i)}", node.index.span)
        if not 1 <= i <= len(items):
            raise RpRuntimeError(messages.out_of_range(show(i), len(items)), node.index.span)
        return items[int(i) - 1]

    def _pose_literal(self, node: ast.PoseLiteral, env: dict[str, Value]) -> Value:
        parts = {f.name: self._number(f.value, env, f"component {f.name}", f.name) for f in node.fields}
        try:
            return Pose(**parts)
        except AngleError as error:  # beyond the bound: an error at that component's value
            span = next(f.value.span for f in node.fields if f.name == error.component)
            raise RpRuntimeError(f"component {error}", span) from None

    def _component(self, node: ast.Component, env: dict[str, Value]) -> Value:
        target = self.eval(node.target, env)
        if not isinstance(target, Pose):
            raise RpRuntimeError(messages.needs(f"'.{node.name}'", "pose", type_name(target)), node.target.span)
        if node.name not in COMPONENTS:  # pragma: no cover - the checker rejects it
            raise RpRuntimeError(messages.no_component(node.name), node.name_span)
        return target.component(node.name)

    def _component_quantity(self, node: ast.Component, env: dict[str, Value]) -> Value:
        return Quantity(self._component(node, env), units.component_dimension(node.name))  # type: ignore[arg-type]

    def _unary(self, node: ast.Unary, env: dict[str, Value]) -> Value:
        if node.op == "NOT":
            return not self._truth(node.operand, env, "NOT")
        value = self.eval(node.operand, env)
        if isinstance(value, Pose):
            return -value
        if isinstance(value, bool) or not isinstance(value, float | int):
            raise RpRuntimeError(messages.cannot_negate(type_name(value)), node.span)
        return -value

    def _binary(self, node: ast.Binary, env: dict[str, Value]) -> Value:
        op = node.op
        if op == "AND":
            return self._truth(node.left, env, "AND") and self._truth(node.right, env, "AND")
        if op == "OR":
            return self._truth(node.left, env, "OR") or self._truth(node.right, env, "OR")
        left, right = self.eval(node.left, env), self.eval(node.right, env)
        if op == "+" and (isinstance(left, str) or isinstance(right, str)):
            return self._concatenate(show(left), show(right), node)
        return _apply(op, left, right, node)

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


def call_out(span: Span | None, action: Callable[..., Any], *args: Any, kind: str = "RUNTIME") -> Any:
    """Call into the backend, the calibrations or a built-in; their failures become runtime errors at ``span``.

    The error's kind: CALIBRATION for the calibrations', RUNTIME for a built-in's misuse, ``kind`` for the
    backend's (what the call asked of the cell: a reading, an action or a motion).
    """
    try:
        return action(*args)
    except BackendError as error:
        raise RpRuntimeError(str(error), span, kind) from None
    except CalibrationUseError as error:
        raise RpRuntimeError(str(error), span, "CALIBRATION") from None
    except BuiltinError as error:
        raise RpRuntimeError(str(error), span, "RUNTIME") from None


def _is_number(value: Value) -> bool:
    return isinstance(value, float | int) and not isinstance(value, bool)


def _finite(result: float, a: float, op: str, b: float, node: ast.Binary) -> float:
    """An arithmetic result, which must be finite: an overflow is an error at the operator."""
    if not math.isfinite(result):
        raise RpRuntimeError(messages.not_finite(f"{show(a)} {op} {show(b)}"), node.op_span)
    return result


def _finite_pose(result: Pose, node: ast.Binary) -> Pose:
    if not all(math.isfinite(v) for v in result.values()):
        raise RpRuntimeError(messages.not_finite(f"a component of the pose {node.op} pose"), node.op_span)
    return result


def _apply(op: str, left: Value, right: Value, node: ast.Binary) -> Value:
    tl, tr = type(left), type(right)
    if (tl is Quantity or tr is Quantity) and _is_number(left) and _is_number(right):  # unproven units (units)
        a, b = float(left), float(right)  # type: ignore[arg-type]
        da, db = units.dim_of(left), units.dim_of(right)
        if units.clash(op, da, db):
            assert da is not None and db is not None
            raise RpRuntimeError(units.mixed(op, da, units.shown(a, da), db, units.shown(b, db)), node.right.span)
        return units.tagged(_apply(op, a, b, node), units.result_dim(op, da, db))  # type: ignore[arg-type]
    if ((tl is float or tl is int) and (tr is float or tr is int)) or (_is_number(left) and _is_number(right)):
        a, b = float(left), float(right)  # type: ignore[arg-type]
        if op == "+":
            return _finite(a + b, a, op, b, node)
        if op == "-":
            return _finite(a - b, a, op, b, node)
        if op == "*":
            return _finite(a * b, a, op, b, node)
        if op == "/":
            if b == 0:
                raise RpRuntimeError("division by zero", node.right.span)
            return _finite(a / b, a, op, b, node)
        if op == "==":
            return numbers_equal(a, b)
        if op == "!=":
            return not numbers_equal(a, b)
        return {"<": a < b, "<=": a <= b, ">": a > b, ">=": a >= b}[op]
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
    raise RpRuntimeError(messages.cannot_apply(op, type_name(left), type_name(right)), node.op_span)
