"""The debugger's engine: breakpoints, stepping, frames, scopes and read-only evaluation, for any front end.

Design: the :class:`Debugger` is a :class:`~rplang.hooks.Listener` of the
session, so it sees the run only through the interpreter's one statement
hook (a :class:`~rplang.hooks.Step`: the statement, the scope, the call
stack) and the engine's decisions. Before each statement it decides whether
to stop — a breakpoint on the statement's line (its condition true), a step
finished, a pause asked for, the start of the execution ``run N`` aimed at —
and, if so, hands control to its :class:`Frontend` (the terminal's command
loop, the Debug Adapter Protocol's message loop), which inspects the stopped
program through the engine (:meth:`Debugger.frames`, :meth:`evaluate`,
:meth:`pose_lines`, :meth:`calib_lines`) and returns after choosing how to go
on (:meth:`resume`). While running, the front end is polled between
statements (DAP's pause and new breakpoints). Quitting raises :class:`Quit`,
a Ctrl-C to the session: the robot stops, finished executions are reported
and stored, the unfinished one is not.

Stepping counts lines, as debuggers do: ``step`` stops at the next statement
on another line (or in another routine), ``next`` at the next such statement
not inside a call made from here, ``finish`` at the first statement after the
current routine returns. A breakpoint triggers when the run arrives on its
line, once per arrival (``IF c THEN x = 1;`` is one stop, not two).

Expressions (``print``, conditions, DAP's evaluate) are rp expressions,
evaluated in the stopped frame's scope without side effects: they may call
only the pure built-ins (``abs``, ``distance``, …), never a sensor, an action,
a mapping built-in or a FUNCTION of the program, so looking never changes the
run (the same seed gives the same report as ``rp run``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from rplang import ast
from rplang.binding import task_axes
from rplang.calib import estimate_lines, tuple_lines
from rplang.coverage import statements
from rplang.errors import RpError, Span
from rplang.geometry import Pose, matmul, transpose
from rplang.hooks import Listener, Step
from rplang.messages import counted
from rplang.parser import parse
from rplang.reaching import assigned_names
from rplang.suggestions import suggest
from rplang.trace import format_event
from rplang.values import MappingValue, Value, show
from rplang.walk import walk

if TYPE_CHECKING:
    from rplang.builtins import Builtin
    from rplang.checker import Program
    from rplang.engine.calibration import Calibration

#: Tuples of S that ``calib M`` lists (the newest); the count says how many there are in all.
SHOWN_TUPLES = 20


class Quit(KeyboardInterrupt):
    """The user quit the debugger: to the session it is a Ctrl-C (the robot stops, finished executions stay)."""


class DebugError(Exception):
    """A command the debugger cannot carry out: its message is shown, the session goes on."""


@dataclass
class Breakpoint:
    id: int
    line: int  # the statement line it stops at (the line asked for, or the next one with a statement)
    condition: ast.Expr | None = None
    condition_text: str = ""
    hits: int = 0
    file: str | None = None  # None: the program's own file; else an IMPORTed routine's

    def __str__(self) -> str:
        condition = f" if {self.condition_text}" if self.condition is not None else ""
        return f"breakpoint {self.id} at line {self.line}{condition}"


@dataclass(frozen=True)
class Frame:
    """One frame of the call stack: the routine and where it stands (the statement, or the call it is in)."""

    id: int  # 0 is the innermost
    routine: str
    span: Span
    scope: Mapping[str, Value]  # its variables (read-only, live)

    def __str__(self) -> str:
        return f"#{self.id} {self.routine} at {self.span}"


class Frontend(Protocol):
    def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
        """The run is stopped (``reason``: entry, breakpoint, step, pause, execution); return to go on."""

    def poll(self, debugger: Debugger) -> None:
        """Between statements while running: handle what arrived (may ask for a pause)."""


class Debugger(Listener):
    """See the module docstring. ``stop_on_entry``: stop before the first statement of the first execution."""

    decisions = True

    def __init__(self, frontend: Frontend, builtins: dict[str, Builtin], *, stop_on_entry: bool = True) -> None:
        self.frontend = frontend
        self.builtins = builtins
        self.program: Program | None = None
        self.breakpoints: dict[int, Breakpoint] = {}
        self.execution = 0
        self.step: Step | None = None  # where the run is stopped (or last was)
        self.decisions_seen: dict[str, dict[str, Any]] = {}  # mapping -> its last engine decision
        self.pause_requested = False
        self._mode = "step" if stop_on_entry else "continue"
        self._mode_depth = 0
        self._reason = "entry"
        self._detail = ""  # which breakpoint stopped the run (and why, if its condition failed)
        self._target: int | None = None  # run N: the execution to stop at the start of
        self._last: tuple[int, int] = (0, 0)  # (depth, line) of the statement seen last
        self._scopes: list[Mapping[str, Value]] = []  # each frame's scope, outermost first
        self._lines: set[int] = set()
        self._first_lines: dict[str, int] = {}
        self._first_files: dict[str, str] = {}
        self._next_id = 1

    # ---- the listener
    def begin(self, program: Program) -> None:
        self.program = program
        own = program.file  # breakpoints are lines of the program's file (an IMPORTed routine by its name)
        self._lines = {node.span.line for node in statements(program) if node.span.file == own}
        self._first_lines = {name: r.body[0].span.line for name, r in program.routines.items() if r.body}
        self._first_files = {name: r.body[0].span.file for name, r in program.routines.items() if r.body}

    def start_execution(self, number: int) -> None:
        self.execution = number
        self._last = (0, 0)  # the first statement is an arrival, even on the line the last execution ended on

    def decision(self, event: dict[str, Any]) -> None:
        self.decisions_seen[event["mapping"]] = event

    def statement(self, step: Step) -> None:
        depth, line = step.depth, step.stmt.span.line
        scopes = self._scopes
        del scopes[depth:]
        while len(scopes) < depth:
            scopes.append({})
        scopes[depth - 1] = step.scope
        arrived = (depth, line) != self._last
        self._last = (depth, line)
        self.frontend.poll(self)
        reason = self._should_stop(step, depth, line, arrived)
        if reason is not None:
            self._stop(step, reason)

    def _should_stop(self, step: Step, depth: int, line: int, arrived: bool) -> str | None:
        if self.pause_requested:
            self.pause_requested = False
            return "pause"
        if self._target is not None:
            if self.execution < self._target:
                return None
            self._target = None
            return "execution"
        mode = self._mode
        if mode == "step" and arrived:
            return "entry" if self._reason == "entry" else "step"
        if (mode == "next" and arrived and depth <= self._mode_depth) or (
            mode == "finish" and depth < self._mode_depth
        ):
            return "step"
        if arrived:
            file = step.stmt.span.file
            for bp in self.breakpoints.values():
                if bp.line != line or file != (bp.file or self._own_file):
                    continue
                self._detail = str(bp)
                if self._condition_holds(bp, step):  # (a condition that fails says so in _detail)
                    bp.hits += 1
                    return "breakpoint"
        return None

    @property
    def _own_file(self) -> str:
        return self.program.file if self.program is not None else ""

    def _condition_holds(self, bp: Breakpoint, step: Step) -> bool:
        if bp.condition is None:
            return True
        try:
            value = step.evaluate(bp.condition)
        except RpError as error:  # a condition that cannot be evaluated here stops, saying why
            self._detail = f"{bp}: its condition failed: {error.message}"
            return True
        return value is True

    def _stop(self, step: Step, reason: str) -> None:
        detail, self._detail = (self._detail if reason == "breakpoint" else ""), ""
        self.step = step
        self._mode = "continue"
        self._reason = ""
        self.frontend.stopped(self, reason, detail)
        self._last = (step.depth, step.stmt.span.line)

    # ---- going on
    def resume(self, how: str) -> None:
        """``continue``, ``step``, ``next`` or ``finish`` from where the run is stopped."""
        if how not in ("continue", "step", "next", "finish"):
            raise ValueError(how)
        self._mode = how
        self._mode_depth = self.step.depth if self.step is not None else 0

    def run_to(self, execution: int) -> None:
        """Go on to the start of ``execution`` (breakpoints before it do not stop)."""
        if execution <= self.execution:
            raise DebugError(f"execution {execution} has started already (this is execution {self.execution})")
        self._target = execution
        self._mode = "continue"

    # ---- breakpoints
    def add_breakpoint(self, where: str, condition: str | None = None, number: int | None = None) -> Breakpoint:
        """A breakpoint at a line number or at a routine's first statement, with an optional condition.

        ``number`` is its id if the front end numbers breakpoints itself (DAP); else the next free one.
        """
        line = self._line_of(where)
        expr = self.parse(condition) if condition else None
        if number is None:
            number = self._next_id
        self._next_id = max(self._next_id, number + 1)
        file = self._first_files.get(where.strip())
        bp = Breakpoint(number, line, expr, condition or "", file=file if file != self._own_file else None)
        self.breakpoints[bp.id] = bp
        return bp

    def delete_breakpoint(self, number: int) -> Breakpoint:
        try:
            return self.breakpoints.pop(number)
        except KeyError:
            raise DebugError(f"no breakpoint {number}") from None

    def _line_of(self, where: str) -> int:
        where = where.strip()
        if where.isdigit():
            asked = int(where)
            later = sorted(line for line in self._lines if line >= asked)
            if not later:
                raise DebugError(f"no statement on line {asked} or after it")
            return later[0]
        if where in self._first_lines:
            return self._first_lines[where]
        routines = ", ".join(sorted(self._first_lines)) or "none"
        raise DebugError(f"'{where}' is neither a line number nor a routine with statements (routines: {routines})")

    def statement_line(self, line: int) -> int | None:
        """The first line at or after ``line`` that has a statement (where a breakpoint there stops)."""
        later = [n for n in self._lines if n >= line]
        return min(later) if later else None

    # ---- looking
    def frames(self) -> list[Frame]:
        """The call stack where the run is stopped, innermost first."""
        step = self._stopped()
        routines, calls, scopes = step.routines, step.calls, self._scopes
        frames = [Frame(0, routines[-1], step.stmt.span, step.scope)]
        for i in reversed(range(len(calls))):
            frames.append(Frame(len(frames), routines[i], calls[i].span, scopes[i] if i < len(scopes) else {}))
        return frames

    def _stopped(self) -> Step:
        if self.step is None:
            raise DebugError("the program is not running")
        return self.step

    def parse(self, text: str) -> ast.Expr:
        """An rp expression, checked to have no side effects; a mistake is a :class:`DebugError`."""
        source = f"PROGRAM debugger() {{\n  value = (\n{text}\n);\n}}\n"
        try:
            module = parse(source, "<expression>")
        except RpError as error:
            column = f" at column {error.span.column}" if error.span is not None and error.span.line == 3 else ""
            raise DebugError(f"not an expression{column}: {error.message}") from None
        body = module.decls[0].body if len(module.decls) == 1 and isinstance(module.decls[0], ast.Routine) else ()
        if len(body) != 1 or not isinstance(body[0], ast.Assign):
            raise DebugError("not one expression")
        expr = body[0].value
        for node in walk(expr):
            if isinstance(node, ast.Call):
                builtin = self.builtins.get(node.name)
                if builtin is None or not builtin.pure:
                    what = "a FUNCTION of the program" if builtin is None else "a reading, motion or learning step"
                    raise DebugError(
                        f"{node.name}(…) is {what}: the debugger only looks, so an expression may call only "
                        f"the pure built-ins ({', '.join(sorted(n for n, b in self.builtins.items() if b.pure))})"
                    )
        return expr

    def evaluate(self, text: str, frame: int = 0) -> Value:
        """``text`` evaluated in frame ``frame`` (0: the innermost) of the stopped program."""
        step = self._stopped()
        expr = self.parse(text)
        frames = self.frames()
        if not 0 <= frame < len(frames):
            raise DebugError(f"no frame {frame}")
        try:
            return step.evaluate(expr, frames[frame].scope)
        except RpError as error:
            raise DebugError(self._undefined(expr, frames[frame]) or error.message) from None

    def _undefined(self, expr: ast.Expr, frame: Frame) -> str | None:
        """For an expression that failed: "undefined name 'x'" (with the checker's did-you-mean) if it reads a
        name that neither the frame's routine ever sets nor any global is; None if every name is one of them (a
        local not yet assigned is the evaluator's message to give)."""
        known = {*frame.scope, *self._stopped().globals}
        routine = self.program.routines.get(frame.routine) if self.program is not None else None
        if routine is not None:
            known.update(p.name for p in routine.params)
            known.update(name for name, _ in assigned_names(routine.body))
        for node in walk(expr):
            if isinstance(node, ast.Var) and node.name not in known:
                return f"undefined name '{node.name}'{suggest(node.name, known)}"
        return None

    def globals(self) -> dict[str, Value]:
        return dict(self._stopped().globals)

    def pose_lines(self) -> list[str]:
        """HERE in the world, and in each mapping's task frame (its POSITION, the axes its DIMENSION is meant in)."""
        (label, here, _), *frames = self.here_frames()
        return [f"{label}: {here}", *(f"  {label}: {pose}; {offset}" for label, pose, offset in frames)]

    def mapping(self, name: str) -> tuple[MappingValue, Calibration | None]:
        """The mapping ``name`` and its calibration in this run (None before its first use)."""
        step = self._stopped()
        mapping = step.globals.get(name)
        if not isinstance(mapping, MappingValue):
            names = ", ".join(n for n, v in step.globals.items() if isinstance(v, MappingValue)) or "none"
            raise DebugError(f"'{name}' is not a MAPPING (mappings: {names})")
        return mapping, step.calibrations.calibrations.get(name)

    def last_decision(self, name: str) -> str:
        """The engine's last decision for the mapping, as the trace shows it."""
        last = self.decisions_seen.get(name)
        return format_event(dict(last)).strip() if last is not None else "none yet"

    def calib_lines(self, name: str) -> list[str]:
        """The mapping's S (the newest tuples), s_ref, the current estimate and the engine's last decision."""
        mapping, cal = self.mapping(name)
        spec = mapping.spec
        head = f"{name}: {spec.kind} {spec.axis} of {spec.position}, SENSORS {spec.sensors}, ESTIMATOR {spec.estimator}"
        if cal is None:
            return [head, "  not used yet in this run: s_ref not obtained, no tuples"]
        tuples = cal.tuples
        s_ref = "-" if cal.s_ref is None else f"{cal.s_ref:.4g}"
        newest = f" (the newest {SHOWN_TUPLES} below)" if len(tuples) > SHOWN_TUPLES else ""
        lines = [head, f"  s_ref {s_ref}; {counted(len(tuples), 'tuple')}{newest}"]
        lines.extend(tuple_lines(tuples[-SHOWN_TUPLES:], spec.unit))
        lines.extend(estimate_lines(cal.estimate, spec, rows=5))
        lines.append(f"  last decision: {self.last_decision(name)}")
        return lines

    def here_frames(self) -> list[tuple[str, Pose, str]]:
        """HERE in the world, then in each mapping's task frame: (label, pose, its offset along the DIMENSION)."""
        step = self._stopped()
        here = step.backend.pose()
        found = [("HERE (world frame)", here, "")]
        for mapping in (v for v in step.globals.values() if isinstance(v, MappingValue)):
            if mapping.frame is None:
                continue
            spec, axes = mapping.spec, task_axes(mapping.spec, mapping.frame)
            offset = here.offset_along(axes, spec.kind, spec.axis, origin=mapping.frame)
            unit = "mm" if spec.kind == "TRANSLATION" else "deg"
            label = f"in {mapping.name}'s frame ({spec.position}, {spec.frame} axes)"
            found.append(
                (label, _in_frame(here, axes), f"{spec.kind} {spec.axis} = {round(offset, 3) + 0.0:.3f} {unit}")
            )
        return found

    def source_line(self, span: Span) -> str:
        """The text of ``span``'s line in its file, for showing where the run stands."""
        from rplang.trace import Tracer

        return Tracer().source_line(span.file, span.line)


def _in_frame(pose: Pose, frame: Pose) -> Pose:
    """``pose`` seen from ``frame``: its position and orientation in the frame's axes."""
    rf = frame.rotation()
    delta = (pose.x - frame.x, pose.y - frame.y, pose.z - frame.z)
    x, y, z = (sum(rf[i][k] * delta[i] for i in range(3)) for k in range(3))
    return Pose.from_rotation(x, y, z, matmul(transpose(rf), pose.rotation()))


def format_value(value: Value) -> str:
    """A value as ``print`` shows it: as PRINT does, numbers in full."""
    if isinstance(value, float) and math.isfinite(value) and value != int(value):
        return repr(value)
    return show(value)
