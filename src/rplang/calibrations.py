"""The calibrations of one run: one :class:`~rplang.engine.calibration.Calibration` per mapping, bound to the cell.

In the paper's terms: each mapping has a reference signal s_ref (measured
with the object presented at the reference, averaged over
:data:`REFERENCE_SAMPLES` readings) and a data set S of data tuples; a
program asks for a *correction* (``getCorrection``), reports where it found
the object (``update``), or asks whether the signal is back at the reference
(``atReference``). :class:`Calibrations` turns those calls into sensor
readings and engine decisions.

Persistence goes through :class:`~rplang.binding.CalibrationStore`, a small protocol that
:class:`rplang.store.Store` satisfies: the calibrations restore S and s_ref
from it when a mapping is first used and commit what each execution added.
This module does not import the store, the interpreter or the report.

A failure here raises :class:`CalibrationUseError` (a mapping used wrongly at
run time) or the backend's :class:`~rplang.backends.base.BackendError`; the
interpreter attaches the call's position.

Cost: every execution calls this binding a few times and each call reads
SAMPLES times, so what a mapping's calls share is worked out once, at its
first use: a :class:`_Bound` holds its calibration, p_ref and task axes (both
fixed for the run), and :func:`combination_mean` the trimmed mean of its
SAMPLES readings as one function (no generator, ``sum`` or call per reading). A
mapping's three calls are closures made once (:meth:`Calibrations.calls`,
:class:`MappingCalls`); a built-in call that names its mapping holds them
from where it is compiled (``Builtin.bind``), so a call is one frame of the
binding, not a lookup, a readiness test and three forwarding frames.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from typing import TYPE_CHECKING, Any

from rplang.backends.base import Backend, BackendError, GroundTruth, ResumesClock
from rplang.binding import (
    REFERENCE_SAMPLES,
    CalibrationStore,
    CalibrationUseError,
    Trace,
    TupleSpan,
    combination_mean,
    reference_failed,
    reference_given,
    reference_signal,
    reference_unread,
    task_axes,
)
from rplang.engine.errors import CalibrationError
from rplang.engine.record import ExecutionStats, NdTuple
from rplang.geometry import Pose
from rplang.ndcalibrations import NdCalibrations
from rplang.records import record
from rplang.values import MappingValue

if TYPE_CHECKING:
    from rplang.engine.calibration import Calibration
    from rplang.engine.spec import MappingSpec


@dataclass(slots=True)
class _CorrectionReading:
    """Case 2: a mapping's newest reading, where it was taken, and which of getCorrection/atReference used it."""

    pose: Pose
    signal: Any  # float; an n-D mapping's: one per sensor expression
    number: int
    askers: set[str]


@record(slots=True)
class _Bound:
    """A 1-D mapping as its calls use it, made at its first use: what stays fixed for the run."""

    cal: Calibration
    frame: Pose  # p_ref, the pose its POSITION names
    axes: Pose  # the frame its DIMENSION is meant in (:func:`task_axes`)
    mean: Callable[[], float]  # its sensor combination read ``samples`` times, averaged (:func:`combination_mean`)
    samples: int  # its SAMPLES


def _unbound() -> float:
    """A 1-D mapping's Case 2 signal before its first use: never read, as correct and at_reference bind it
    (``ready()``, which sets the signal) before they read; here to say so should that ever change."""
    raise AssertionError("a mapping's signal read before the mapping was bound")


@record(slots=True)
class MappingCalls:
    """A mapping's calibration calls with the mapping bound (:meth:`Calibrations.calls`): what a built-in's call
    of a mapping named in the program runs, with no lookup of the mapping per call."""

    get_correction: Callable[[], Pose]
    update: Callable[[Pose], None]
    at_reference: Callable[[], bool]


def _world_delta(start: Pose, end: Pose) -> list[float]:
    """The displacement from ``start`` to ``end`` in the world (mm), for the trace."""
    return [end.x - start.x, end.y - start.y, end.z - start.z]


def new_calibration(spec: MappingSpec, frame: Pose) -> Calibration:
    """A fresh Calibration of ``spec`` (the frame plays no part: a study's factory may use it)."""
    from rplang.engine.calibration import Calibration  # numpy and the fit: only when a program runs

    return Calibration(spec)


class Calibrations:
    """The calibrations of one run: a Calibration per mapping, bound to the backend (and a store, if any).

    ``store`` and ``run`` (the store's run id) persist S and s_ref; ``warn``
    receives the store's warnings; ``trace`` the engine's decisions;
    ``calibration`` makes a mapping's Calibration from its spec and frame
    (a study may fix S, e.g. an oracle's).
    """

    def __init__(
        self,
        backend: Backend,
        *,
        store: CalibrationStore | None = None,
        run: int | None = None,
        warn: Callable[[str], None] | None = None,
        trace: Trace | None = None,
        calibration: Callable[[MappingSpec, Pose], Calibration] = new_calibration,
    ) -> None:
        self.backend = backend
        self.calibrations: dict[str, Calibration] = {}
        self.frames: dict[str, Pose] = {}  # mapping name -> its frame (the pose its POSITION names)
        self.store, self.run = store, run
        self.warn = warn or (lambda message: None)
        self.trace = trace
        self._truth = backend if isinstance(backend, GroundTruth) else None
        self._make = calibration
        self._stored: dict[str, int] = {}  # mapping name -> its id in the store
        self._committed: dict[str, int] = {}  # mapping name -> tuples of S already in the store
        self._bound: dict[str, _Bound] = {}  # each 1-D mapping used so far, by name
        self._reference_bound: dict[str, _Bound] = {}  # ... and as reference(M) reads it: made at its first use
        self._calls: dict[str, MappingCalls] = {}  # each mapping's calls (:meth:`calls`), by name
        self._correction_reading: dict[str, _CorrectionReading] = {}  # Case 2: each mapping's newest reading
        self._readings_taken = 0
        self.execution: int | None = None  # the execution running (start_execution)
        self.nd = NdCalibrations(self)  # the n-D mappings (issue 17): every call on one goes there
        # The calibration clock continues across runs: a backend whose clock restarts at 0 (the simulator)
        # is set to the store's last time where it can be (then times add up as in one run, bit for bit), else
        # shifted past it; one on wall-clock time is neither.
        self.time_offset = 0.0
        last = store.last_clock() if store is not None else 0.0
        resumed = last > backend.time() and isinstance(backend, ResumesClock) and backend.resume_clock(last)
        if not resumed:
            self.time_offset = max(0.0, last - backend.time())

    def time(self) -> float:
        """The calibration clock (s): the backend's, continued across runs with a store."""
        return self.backend.time() + self.time_offset

    @property
    def truth_backend(self) -> GroundTruth | None:
        """The backend, where it knows the objects' true offsets (reports only)."""
        return self._truth

    def calibration(self, mapping: MappingValue) -> Calibration:
        """The mapping's calibration, made (and restored from the store) on first use, s_ref obtained.

        s_ref is, in this order: the REFERENCE row's number; the store's; else measured now, at the
        mapping's first use, with the backend presenting the object at its reference.
        """
        bound = self._ready(mapping)
        if bound is None:
            raise CalibrationUseError(
                f"{mapping.name} is an n-D mapping with {len(mapping.spec.signals)} signals: signal() is for "
                "1-D mappings (getCorrection, update and atReference take n-D ones)"
            )
        return bound.cal

    def _ready(self, mapping: MappingValue) -> _Bound | None:
        """:meth:`calibration`, bound (the fast path: one lookup and one test); None for an n-D mapping."""
        bound = self._bound.get(mapping.spec.name)  # (not mapping.name: a property is a call)
        if bound is not None and bound.cal.s_ref is not None:
            return bound
        if mapping.spec.is_nd:
            return None
        bound = self._bind(mapping)
        if bound.cal.s_ref is None:
            self.measure_reference(bound.cal)
        return bound

    def _bind(self, mapping: MappingValue) -> _Bound:
        """The mapping's :class:`_Bound`, made with its calibration on first use; s_ref only if given or stored."""
        bound = self._bound.get(mapping.name)
        if bound is None:
            cal = self._made(mapping)
            frame = self.frames[mapping.name]
            spec = cal.spec
            terms, axes = spec.sensors.terms, task_axes(spec, frame)
            mean = combination_mean(self.backend, terms, spec.samples)
            bound = self._bound[mapping.name] = _Bound(cal, frame, axes, mean, spec.samples)
        return bound

    def _made(self, mapping: MappingValue) -> Calibration:
        """The mapping's calibration, made and restored on first use; s_ref only if given or stored."""
        cal = self.calibrations.get(mapping.name)
        if cal is None:
            assert mapping.frame is not None, "the checker makes sure POSITION names a pose"
            self.frames[mapping.name] = mapping.frame
            cal = self.calibrations[mapping.name] = self._make(mapping.spec, mapping.frame)
            if self.execution is not None:
                cal.start_execution(self.execution)
            if self.store is not None:
                self._restore(cal)
            given = mapping.spec.reference_signal
            if given is not None and cal.s_ref != given:  # the row wins over a stored value
                self._set_reference(cal, given, how="given")
        return cal

    def _restore(self, cal: Calibration) -> None:
        assert self.store is not None
        stored, warning = self.store.open_mapping(cal.spec, self.frame(cal), self.described(cal.spec))
        if warning:
            self.warn(warning)
        cal.data.extend(stored.tuples)
        if stored.s_ref is not None:
            cal.set_reference(stored.s_ref, stored.s_ref_time or 0.0)
        cal.track_drift = stored.track_drift
        self._stored[cal.spec.name] = stored.id
        self._committed[cal.spec.name] = len(cal.data)

    def stored_as(self, name: str, mapping_id: int, committed: int) -> None:
        """Mapping ``name`` is ``mapping_id`` in the store, which holds its first ``committed`` tuples."""
        self._stored[name], self._committed[name] = mapping_id, committed

    def stored_id(self, name: str) -> int | None:
        return self._stored.get(name)

    def described(self, spec: MappingSpec) -> dict[str, dict[str, str]] | None:
        """The backend's description of each sensor the mapping reads; None if it describes none of them."""
        infos = self.backend.sensors()
        names = [n for signal in spec.signals for n in signal.sensors] if spec.is_nd else spec.sensors.sensors
        described = {n: infos[n].description() for n in names if n in infos}
        return described if any(any(d.values()) for d in described.values()) else None

    def measure_reference(self, cal: Calibration) -> None:
        """s_ref: the signal with the object presented at the reference, averaged."""
        try:
            s_ref = reference_signal(self.backend, cal.spec, self.frame(cal))
        except BackendError as error:
            raise CalibrationUseError(reference_failed(cal.spec.name, str(error))) from None
        self._set_reference(cal, s_ref, how="presented")

    def _set_reference(self, cal: Calibration, s_ref: float, how: str) -> None:
        cal.set_reference(s_ref, self.time())
        if self.trace is not None:
            spec = cal.spec
            axes = task_axes(spec, self.frame(cal)).rotation()
            direction = [round(axes[i]["XYZ".index(spec.axis)], 6) + 0.0 for i in range(3)]  # + 0.0: no -0
            self._trace(
                cal, "reference", s_ref=s_ref, how=how, frame=spec.frame, kind=spec.kind, axis=spec.axis,
                world_direction=direction,
            )  # fmt: skip
        self._save_reference(cal)

    def _save_reference(self, cal: Calibration) -> None:
        if self.store is not None and cal.s_ref is not None and cal.spec.name in self._stored:
            self.store.save_reference(self._stored[cal.spec.name], cal.s_ref, self.time())

    def commit(self, number: int, error: str | None = None) -> None:
        """Store what execution ``number`` added to every S, in one transaction (no store: nothing).

        With each mapping's REFERENCE TRACK residual and the engine's own judgement of its hit (the record the
        report tallies, not a second one). One pass over the mappings: this runs after every execution.
        """
        if self.store is None or self.run is None:
            return
        stored, committed = self._stored, self._committed
        spans: list[TupleSpan] = []  # read at the group's flush, each S once (not DataSet.since an execution)
        drift: list[tuple[int, float]] = []
        hits: list[tuple[int, bool]] = []
        for name, cal in self.calibrations.items():
            size = len(cal.data)
            start = committed.get(name, size)
            if start < size:
                spans.append((stored[name], cal.data, start, size))
            committed[name] = size
            if name in stored:
                drift.append((stored[name], cal.track_drift))
                if cal.stats.hit is not None:
                    hits.append((stored[name], cal.stats.hit))
        nd_rows: list[tuple[int, NdTuple]] = []
        for name, nd in self.nd.calibrations.items():
            start = committed.get(name, len(nd.data))
            nd_rows.extend((stored[name], t) for t in nd.data[start:])
            committed[name] = len(nd.data)
            if name in stored and nd.stats.hit is not None:
                hits.append((stored[name], nd.stats.hit))
        self.store.commit_execution(self.run, number, self.time(), (), error, drift, hits, nd_rows, spans)

    def start_execution(self, number: int) -> None:
        self._correction_reading.clear()
        self.execution = number  # a calibration made later in this execution starts it too
        for cal in self.calibrations.values():
            cal.start_execution(number)
        if self.nd.calibrations:
            self.nd.start_execution(number)

    def records(self) -> dict[str, ExecutionStats]:
        """What the execution that just ended did with each mapping (the engine's own records, not copies)."""
        records = {name: cal.stats for name, cal in self.calibrations.items()}
        if self.nd.calibrations:
            records |= {name: cal.stats for name, cal in self.nd.calibrations.items()}
        return records

    def sizes(self) -> dict[str, int]:
        """|S| of each mapping."""
        sizes = {name: len(cal.data) for name, cal in self.calibrations.items()}
        return sizes | {name: len(cal.data) for name, cal in self.nd.calibrations.items()}

    def _raw(self, bound: _Bound, relative: bool = True) -> float:
        """The mapping's sensor combination, read now ``bound.samples`` times and averaged (``bound.mean``);
        ``relative``: less s_ref, the mapping's signal."""
        value = bound.mean()
        cal = bound.cal
        cal.observed(self.backend.time() + self.time_offset)  # (self.time(), inline: this runs on every reading)
        cal.stats.readings += bound.samples
        if not relative:
            return value
        s_ref = cal.s_ref
        assert s_ref is not None, "a bound mapping has its s_ref"
        return value - s_ref

    def signal(self, cal: Calibration) -> float:
        """The mapping's signal relative to s_ref, the trimmed mean of SAMPLES readings."""
        return self._raw(self._bound[cal.spec.name])

    def shared_reading(self, name: str, asker: str, read: Callable[[], Any]) -> tuple[Any, int]:
        """Case 2: the signal at the pose the robot stands at — one reading per correction, as in the paper.

        ``getCorrection`` and ``atReference`` (``asker``) each answer from the
        reading the other just took while the robot has not moved since, so
        the loop ``DO getCorrection; MOVE; WHILE NOT atReference`` and the
        loop ``getCorrection; WHILE NOT atReference DO MOVE; getCorrection``
        both read once per corrective motion. A reading serves each asker
        once: a session that stays put to read again gets a new reading.
        ``read`` reads mapping ``name``'s signal (an n-D one's: a vector).
        Returns the signal and the reading's number (the session sees each
        reading once).
        """
        pose = self.backend.pose()
        last = self._correction_reading.get(name)
        if last is not None and (last.pose is pose or last.pose == pose) and asker not in last.askers:
            last.askers.add(asker)
            return last.signal, last.number
        self._readings_taken += 1
        signal = read()
        self._correction_reading[name] = _CorrectionReading(pose, signal, self._readings_taken, {asker})
        return signal, self._readings_taken

    def frame(self, cal: Calibration) -> Pose:
        """The mapping's POSITION (p_ref)."""
        return self.frames[cal.spec.name]

    def get_correction(self, mapping: MappingValue) -> Pose:
        """Case 1: p_ref moved by x_est. Case 2: HERE moved by the session's next step."""
        return self.calls(mapping).get_correction()

    def update(self, mapping: MappingValue, pose: Pose) -> None:
        """Case 1: the program found the object at ``pose``; the tuple (x_change, s_act) joins S."""
        self.calls(mapping).update(pose)

    def at_reference(self, mapping: MappingValue) -> bool:
        """Case 2: is the signal within SNR of s_ref? Closes an open correction sequence."""
        return self.calls(mapping).at_reference()

    def calls(self, mapping: MappingValue) -> MappingCalls:
        """getCorrection, update and atReference with ``mapping`` bound, made once per mapping (see the module)."""
        calls = self._calls.get(mapping.spec.name)
        if calls is None:
            if mapping.spec.is_nd:
                nd = self.nd
                calls = MappingCalls(
                    partial(nd.get_correction, mapping), partial(nd.update, mapping), partial(nd.at_reference, mapping)
                )
            else:
                calls = self._bound_calls(mapping)
            self._calls[mapping.spec.name] = calls
        return calls

    def _bound_calls(self, mapping: MappingValue) -> MappingCalls:
        """A 1-D mapping's calls. Each binds it at its first use (:meth:`_ready`: s_ref obtained; a failure
        leaves it unbound, to try again at the next call), then runs from its :class:`_Bound`."""
        spec = mapping.spec
        name, kind, axis, modifies, truth = spec.name, spec.kind, spec.axis, spec.modifies, self._truth
        bound: _Bound | None = None

        signal: Callable[[], float] = _unbound  # what a Case 2 reading reads (:meth:`_raw`), set by ready()

        def ready() -> _Bound:
            nonlocal bound, signal
            bound = self._ready(mapping)
            assert bound is not None, "a 1-D mapping"
            signal = partial(self._raw, bound)  # (a call fewer a reading than a closure calling it)
            return bound

        # The execution's first look at a mapping records the truth, for reports (written out in estimate and
        # correct: a call each fewer).
        def estimate() -> Pose:  # Case 1
            b = bound if bound is not None else ready()
            cal, frame, axes = b.cal, b.frame, b.axes
            if truth is not None and cal.stats.signal is None:
                cal.stats.x_true = truth.truth(axes, kind, axis)
            signal = self._raw(b)
            x_est = cal.locate(signal)
            corrected = frame.moved(axes, kind, axis, x_est)
            if self.trace is not None:
                dead = cal.in_dead_band(signal)
                clamped = not dead and x_est != cal.estimate.inverse(signal)
                self._trace(
                    cal, "estimate", signal=signal, x_est=x_est, dead_band=dead, clamped=clamped, frame=spec.frame,
                    world_delta=_world_delta(frame, corrected),
                )  # fmt: skip
            return corrected

        def correct() -> Pose:  # Case 2
            b = bound if bound is not None else ready()
            cal, axes = b.cal, b.axes
            if truth is not None and cal.stats.signal is None:
                cal.stats.x_true = truth.truth(axes, kind, axis)
            shared, reading = self.shared_reading(name, "getCorrection", signal)
            value, before = float(shared), len(cal.data)
            try:
                step, done = cal.step(value, self.backend.time() + self.time_offset, reading)
            except CalibrationError as error:
                raise CalibrationUseError(str(error)) from None
            here = self.backend.pose()  # after the reading: one taken in a guarded motion (UNTIL) moved the tool
            corrected = here.moved(axes, kind, axis, step)
            if self.trace is not None:
                added, motion = len(cal.data) - before, cal.stats.corrections
                self._trace(
                    cal, "correction", signal=value, step=step, done=done, motion=motion, tuples_added=added,
                    frame=spec.frame, world_delta=_world_delta(here, corrected),
                )  # fmt: skip
            return corrected

        def update(pose: Pose) -> None:
            b = bound if bound is not None else ready()
            if modifies:
                raise CalibrationUseError(
                    f"update({name}, ...) is for mappings with MODIFIES FALSE; {name} learns from its corrective "
                    "motions by itself"
                )
            cal = b.cal
            x = pose.offset_along(b.axes, kind, axis, origin=b.frame)
            s_ref, before = cal.s_ref, len(cal.data)
            try:
                cal.update(x, self.backend.time() + self.time_offset)
            except CalibrationError as error:
                raise CalibrationUseError(str(error)) from None
            if self.trace is not None and cal.last_signal is not None:
                last = cal.last_signal
                self._trace(
                    cal, "update", x=x, signal=last, hit=cal.stats.hit, tolerance=cal.tolerance(last),
                    tuples_added=len(cal.data) - before,
                )  # fmt: skip
            if cal.s_ref != s_ref:  # REFERENCE TRACK moved it
                self._save_reference(cal)

        def at_reference() -> bool:
            b = bound if bound is not None else ready()
            cal = b.cal
            if modifies:
                shared, reading = self.shared_reading(name, "atReference", signal)
                value: float = float(shared)
            else:
                value, reading = self._raw(b), None
            before = len(cal.data)
            try:
                at = cal.settle(value, self.backend.time() + self.time_offset, reading)
            except CalibrationError as error:
                raise CalibrationUseError(str(error)) from None
            if self.trace is not None:  # closing a Case 2 session here adds its tuples
                self._trace(cal, "at_reference", signal=value, at=at, tuples_added=len(cal.data) - before)
            return at

        return MappingCalls(correct if modifies else estimate, update, at_reference)

    def _trace(self, cal: Calibration, decision: str, **details: Any) -> None:
        assert self.trace is not None
        spec = cal.spec
        self.trace({"event": "engine", "mapping": spec.name, "decision": decision, "unit": spec.unit, **details})

    def reference(self, mapping: MappingValue) -> None:
        """The program says the object is at the reference: read s_ref now, averaged (nothing measured before)."""
        if mapping.spec.is_nd:
            return self.nd.reference(mapping)
        bound = self._bind(mapping)
        if mapping.spec.reference_signal is not None:
            raise CalibrationUseError(reference_given(mapping.name))
        read = self._reference_bound.get(mapping.name)
        if read is None:  # its combination read REFERENCE_SAMPLES times (few programs say reference(M))
            mean = combination_mean(self.backend, bound.cal.spec.sensors.terms, REFERENCE_SAMPLES)
            read = self._reference_bound[mapping.name] = replace(bound, mean=mean, samples=REFERENCE_SAMPLES)
        try:
            s_ref = self._raw(read, relative=False)
        except BackendError as error:
            raise CalibrationUseError(reference_unread(mapping.name, error)) from None
        self._set_reference(bound.cal, s_ref, how="read here")
