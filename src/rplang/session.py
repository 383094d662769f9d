"""A session: N executions of one program on one backend, the run layer above the interpreter.

The session alone talks to the store, the report and the trace: it opens a
run in the store, builds the run's :class:`~rplang.calibrations.Calibrations`
(restored from the store), the :class:`~rplang.interpreter.Interpreter` and
the :class:`~rplang.report.Report` — each complete at construction — then,
for every execution, resets the backend, lets the interpreter run the entry
program once, records what it did and commits it to the store.

A runtime error inside an execution is recorded and the run goes on, unless
``stop_on_error``; errors outside an execution (measuring the reference
signals, resetting the cell) end the run.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, TypedDict, Unpack

from rplang.backends.base import Backend, Describes, Description, GroundTruth
from rplang.binding import task_axes
from rplang.builtins import Builtin
from rplang.calibrations import Calibrations, new_calibration
from rplang.checker import Program
from rplang.engine.spec import spec_to_json
from rplang.errors import RpError, RpRuntimeError
from rplang.hooks import Listener, Step, statement_hook
from rplang.interpreter import DEFAULT_MAX_STEPS, Interpreter, NestedTooDeeply, call_out
from rplang.report import ExecutionRecord, Report, tuple_json

if TYPE_CHECKING:
    from rplang.binding import CalibrationStore
    from rplang.engine.calibration import Calibration
    from rplang.engine.spec import MappingSpec
    from rplang.geometry import Pose
    from rplang.store import Store
    from rplang.trace import Tracer


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a run: ``report`` holds the executions that finished, marked ``interrupted``.

    The execution that was running is not in it, and nothing of it reached the store; every one that finished
    was committed before this is raised (the store's group commit is flushed). ``cause`` is what stopped the
    run: a KeyboardInterrupt, or a subclass of it such as the debugger's Quit.
    """

    def __init__(self, report: Report, cause: KeyboardInterrupt | None = None) -> None:
        super().__init__()
        self.report = report
        self.cause = cause


class SessionOptions(TypedDict, total=False):
    """How a run goes: the keywords of :class:`Session` and of :func:`rplang.api.run`, listed once.

    Each may be left out (its default in brackets).
    """

    out: Callable[[str], None]  # where PRINT goes (print)
    max_steps: int  # statements per execution before it is stopped as looping (DEFAULT_MAX_STEPS)
    stop_on_error: bool  # a runtime error raises instead of being recorded (False)
    store: Store | None  # continues the calibration and gets every execution committed (None: in memory)
    warn: Callable[[str], None] | None  # receives the store's warnings, e.g. an archived mapping (None)
    on_execution: Callable[[ExecutionRecord], None] | None  # called once each execution is committed (None)
    tracer: Tracer | None  # sees every statement, reading, motion and engine decision (None)
    keep: int | None  # bounds the execution records the report holds; its rates cover the whole run (None)
    calibration: Callable[[MappingSpec, Pose], Calibration] | None  # makes a mapping's Calibration (a study's)
    listeners: Sequence[Listener]  # the debugger, coverage (rplang.hooks): executions, statements, decisions (())


class Session:
    """Runs a checked program's executions; see the module docstring. Its keywords: :class:`SessionOptions`."""

    def __init__(
        self, program: Program, backend: Backend, builtins: dict[str, Builtin], **options: Unpack[SessionOptions]
    ) -> None:
        unknown = sorted(set(options) - SessionOptions.__optional_keys__)
        if unknown:  # what a signature of named keywords would refuse (mypy does too)
            raise TypeError(f"Session got an unexpected keyword argument {unknown[0]!r}")
        store, warn, tracer = options.get("store"), options.get("warn"), options.get("tracer")
        calibration = options.get("calibration")
        if tracer is not None:
            from rplang.trace import TracingBackend

            backend = TracingBackend(backend, tracer)
        self.program, self.backend, self.tracer = program, backend, tracer
        self.stop_on_error = options.get("stop_on_error", False)
        self.on_execution = options.get("on_execution")
        self.store = store
        self._uncommitted: list[ExecutionRecord] = []  # finished, in the store's group commit, not yet told
        self._finishing: ExecutionRecord | None = None  # handed to the store, not yet in the report (Ctrl-C's window)
        described = backend.describe() if isinstance(backend, Describes) else Description()
        run, self.first = None, 1
        if store is not None:
            run = store.begin_run(program.file, described.cell, described.seed, backend.name)
            self.first = store.last_execution() + 1
        persist: CalibrationStore | None = store
        listeners = options.get("listeners", ())
        self.listeners = [*([_TracerListener(tracer, backend)] if tracer is not None else []), *listeners]
        self.calibrations = Calibrations(
            backend, store=persist, run=run, warn=warn, trace=_decisions(self.listeners),
            calibration=calibration or new_calibration,
        )  # fmt: skip
        self.interpreter = Interpreter(
            program, backend, builtins, calibrations=self.calibrations, out=options.get("out", print),
            max_steps=options.get("max_steps", DEFAULT_MAX_STEPS), on_statement=statement_hook(self.listeners),
        )  # fmt: skip
        self.report = Report(
            program.file, program.entry.name, backend.name, seed=described.seed, cell=described.cell,
            details=self._details, keep=options.get("keep"),
        )  # fmt: skip

    def run(self, executions: int = 1) -> Report:
        """Run the entry program ``executions`` times, numbered on from the store's last; the report."""
        try:
            for listener in self.listeners:
                listener.begin(self.program)
            self.interpreter.start()
            for number in range(self.first, self.first + executions):
                record = self._execution(number)
                self.report.add(record)
                self._finishing = None
                if self.on_execution is not None:
                    self._committed(record)
                if self.report.halted:
                    break
            self._flush()
        except KeyboardInterrupt as stop:  # Ctrl-C: the robot stops; what finished is committed, reported, marked
            self.interpreter.stop()
            self._flush()
            self._report_if_committed()
            self.report.interrupted = True
            self.report.finish(self.calibrations.sizes())
            raise Interrupted(self.report, stop) from None
        except BaseException:  # a failing store: the robot stops before the error leaves
            self.interpreter.stop()
            with contextlib.suppress(RpError):  # what finished is committed, unless the store is what failed
                self._flush()
            raise
        self.report.finish(self.calibrations.sizes())
        return self.report

    def _report_if_committed(self) -> None:
        """Ctrl-C between an execution's commit and its report: the store has it, so the report counts it too.

        The interrupt can land after the execution was queued in the store's group commit (during an fsync, say)
        and before :meth:`Report.add` — the flush then commits it, and the summary must cover what the store
        holds. (Landing inside ``Report.add`` itself, after its count, leaves that execution counted as it is.)
        """
        record, self._finishing = self._finishing, None
        if record is None or self.store is None or self.report.count > record.number - self.first:
            return
        if self.store.last_execution() >= record.number:
            self.report.add(record)
            if self.on_execution is not None:
                self._uncommitted.append(record)
                self._tell()

    def _committed(self, record: ExecutionRecord) -> None:
        """``on_execution`` for each finished execution, once the store has committed it (at once without one)."""
        self._uncommitted.append(record)
        if self.store is None or not self.store.pending:
            self._tell()

    def _flush(self) -> None:
        """Commit every finished execution (the store's group commit), then tell ``on_execution`` of them."""
        if self.store is not None:
            self.store.flush()
        self._tell()

    def _tell(self) -> None:
        told, self._uncommitted = self._uncommitted, []
        if self.on_execution is not None:
            for each in told:
                self.on_execution(each)

    def _execution(self, number: int) -> ExecutionRecord:
        interpreter, calibrations = self.interpreter, self.calibrations
        for listener in self.listeners:
            listener.start_execution(number)
        call_out(None, self.backend.reset, number)
        calibrations.start_execution(number)
        start = self.backend.time()
        error: RpRuntimeError | None = None
        try:
            halt = interpreter.execute()
            if halt is not None:
                self.report.halt(f"{halt.file}:{halt.line}")
        except NestedTooDeeply:
            raise
        except RpRuntimeError as failure:
            if self.stop_on_error:
                calibrations.commit(number, str(failure))  # what it learnt before failing is kept
                raise
            error = failure
        message = str(error) if error is not None else None
        cycle_time = self.backend.time() - start
        record = ExecutionRecord(
            number, interpreter.steps, interpreter.moves, calibrations.records(), cycle_time, message, error,
            warnings=interpreter.warnings,  # the execution's own list (execute() starts a new one)
        )  # fmt: skip
        self._finishing = record
        if self.store is not None:  # (Calibrations.commit does nothing without one: a call fewer an execution)
            calibrations.commit(number, message)
        return record

    def _details(self) -> dict[str, dict[str, Any]]:
        """Per mapping, for plots: its spec, s_ref, S and the true curve where the backend knows it."""
        details = {name: self._calibration_json(cal) for name, cal in self.calibrations.calibrations.items()}
        for name, nd in self.calibrations.nd.calibrations.items():  # an n-D mapping's tuples: vectors
            details[name] = {
                "spec": spec_to_json(nd.spec),
                "s_ref": None if nd.s_ref is None else nd.s_ref.tolist(),
                "tuples": [[list(t.x), list(t.s), t.execution, t.source] for t in nd.data],
                "true_curve": None,
            }
        return details

    def _calibration_json(self, cal: Calibration) -> dict[str, Any]:
        spec = cal.spec
        frame = self.calibrations.frames.get(spec.name)
        curve = None
        if isinstance(self.backend, GroundTruth) and frame is not None:
            axes = task_axes(spec, frame)
            curve = self.backend.true_curve(axes, spec.kind, spec.axis, spec.sensors.terms, spec.range, position=frame)
        return {
            "spec": spec_to_json(spec),
            "s_ref": cal.s_ref,
            "tuples": [tuple_json(t) for t in cal.data],
            "true_curve": [list(p) for p in curve] if curve else None,
        }


class _TracerListener(Listener):
    """The tracer as a listener: each execution's start, each statement with the pose, the engine's decisions."""

    decisions = True

    def __init__(self, tracer: Tracer, backend: Backend) -> None:
        self.tracer, self.backend = tracer, backend

    def start_execution(self, number: int) -> None:
        self.tracer.start(number)

    def statement(self, step: Step) -> None:
        span = step.stmt.span
        self.tracer.statement(span.file, span.line, self.backend.pose())

    def decision(self, event: dict[str, Any]) -> None:
        self.tracer.emit(event)


def _decisions(listeners: Sequence[Listener]) -> Callable[[dict[str, Any]], None] | None:
    """The engine's trace callback: each listener that asks gets its own copy of every decision."""
    wanting = [listener.decision for listener in listeners if listener.decisions]
    if not wanting:
        return None

    def fan_out(event: dict[str, Any]) -> None:
        for decision in wanting:
            decision(dict(event))

    return fan_out
