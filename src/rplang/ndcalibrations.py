"""The n-D mappings of one run, bound to the cell (issue 17): getCorrection, update, atReference on them.

:class:`~rplang.calibrations.Calibrations` hands every call on an n-D
mapping (``spec.is_nd``) to :class:`NdCalibrations`, which turns it into
sensor readings and :class:`~rplang.engine.ndcalibration.NdCalibration`
decisions — the 1-D binding's steps, a vector wide:

* the signal is one value per sensor expression, each the trimmed mean of
  SAMPLES readings (the sensors read once per sample, shared between
  expressions); s_ref (m,) is measured as in 1-D, the object presented at
  its reference, averaged over REFERENCE_SAMPLES readings;
* a correction moves the pose along (or about) every dimension of the
  mapping's frame (FRAME TOOL or WORLD) at once; translations and rotations
  about a frame's fixed axes commute, so the order does not matter;
* ``update(M, HERE)`` measures the offset along every dimension.

With a store, S and s_ref are restored and committed as for a 1-D mapping
(the store keeps n-D tuples in a table of their own, schema 6).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any, Protocol

from rplang.backends.base import Backend, BackendError, GroundTruth
from rplang.binding import (
    REFERENCE_SAMPLES,
    CalibrationStore,
    CalibrationUseError,
    Trace,
    reference_failed,
    reference_unread,
    task_axes,
    trimmed_mean,
)
from rplang.engine.errors import CalibrationError
from rplang.geometry import Pose
from rplang.values import MappingValue

if TYPE_CHECKING:
    from rplang.engine.ndcalibration import NdCalibration
    from rplang.engine.spec import MappingSpec


class Owner(Protocol):
    """What the n-D binding asks of the run's 1-D one (:class:`~rplang.calibrations.Calibrations`, which makes it):
    the backend and the store they share, the mappings' frames, the calibration clock, the trace, and the Case 2
    reading that getCorrection and atReference share."""

    backend: Backend
    store: CalibrationStore | None
    frames: dict[str, Pose]
    execution: int | None
    trace: Trace | None
    warn: Callable[[str], None]

    @property
    def truth_backend(self) -> GroundTruth | None: ...
    def time(self) -> float: ...
    def described(self, spec: MappingSpec) -> dict[str, dict[str, str]] | None: ...
    def stored_as(self, name: str, mapping_id: int, committed: int) -> None: ...
    def stored_id(self, name: str) -> int | None: ...
    def shared_reading(self, name: str, asker: str, read: Callable[[], Any]) -> tuple[Any, int]: ...


def _array(values: Any) -> Any:
    """numpy's array of ``values``: numpy is imported at an n-D mapping's first use, not whenever Calibrations
    are made (rp check makes them to evaluate a program's POSE constants)."""
    import numpy as np

    return np.array(values)


def moved(pose: Pose, axes: Pose, spec: MappingSpec, amounts: Any) -> Pose:
    """``pose`` moved by ``amounts`` (mm or deg, one per dimension) along/about the axes of ``axes``."""
    for (kind, axis), amount in zip(spec.dimensions, amounts, strict=True):
        pose = pose.moved(axes, kind, axis, float(amount))
    return pose


class NdCalibrations:
    """The n-D mappings of a run: an NdCalibration per mapping, read and moved through ``owner``'s backend."""

    def __init__(self, owner: Owner) -> None:
        self.owner = owner
        self.calibrations: dict[str, NdCalibration] = {}
        #: Makes a mapping's NdCalibration from its spec (None: a learning one); a study may fix S (an oracle's).
        self.make: Callable[[MappingSpec], NdCalibration] | None = None

    def calibration(self, mapping: MappingValue) -> NdCalibration:
        """The mapping's calibration, made (and restored from the store) on first use, s_ref measured now if
        neither the store nor reference(M) gave it (an n-D mapping's REFERENCE row cannot: the checker says so)."""
        cal = self._made(mapping)
        if cal.s_ref is None:
            self.measure_reference(cal)
        return cal

    def _made(self, mapping: MappingValue) -> NdCalibration:
        """The mapping's calibration, made and restored on first use; s_ref only if the store has it."""
        from rplang.engine.ndcalibration import NdCalibration  # numpy: only when a program runs

        make = self.make or NdCalibration
        cal = self.calibrations.get(mapping.name)
        if cal is None:
            assert mapping.frame is not None, "the checker makes sure POSITION names a pose"
            self.owner.frames[mapping.name] = mapping.frame
            cal = self.calibrations[mapping.name] = make(mapping.spec)
            if self.owner.execution is not None:
                cal.start_execution(self.owner.execution)
            if self.owner.store is not None:
                self._restore(cal, mapping.frame)
        return cal

    def _restore(self, cal: NdCalibration, frame: Pose) -> None:
        """S and s_ref from the store (as the 1-D binding restores them); the mapping's id for commits."""
        owner = self.owner
        assert owner.store is not None
        stored, warning = owner.store.open_mapping(cal.spec, frame, owner.described(cal.spec))
        if warning:
            owner.warn(warning)
        cal.data.extend(stored.nd_tuples)
        if stored.s_refs is not None:
            cal.set_reference(_array(stored.s_refs), stored.s_ref_time or 0.0)
        owner.stored_as(cal.spec.name, stored.id, len(cal.data))

    def _save_reference(self, cal: NdCalibration) -> None:
        owner, name = self.owner, cal.spec.name
        if owner.store is not None and cal.s_ref is not None and owner.stored_id(name) is not None:
            owner.store.save_references(owner.stored_id(name) or 0, cal.s_ref.tolist(), owner.time())

    def measure_reference(self, cal: NdCalibration) -> None:
        spec, owner = cal.spec, self.owner
        names = sorted({name for signal in spec.signals for name in signal.sensors})
        try:
            readings = owner.backend.measure_reference(names, REFERENCE_SAMPLES, owner.frames[spec.name])
        except BackendError as error:
            raise CalibrationUseError(reference_failed(spec.name, str(error))) from None
        s_ref = [sum(k * readings[name] for name, k in signal.terms) for signal in spec.signals]
        cal.set_reference(_array(s_ref), owner.time())
        self._save_reference(cal)
        self._trace(cal, "n-D reference", s_ref=s_ref, how="presented", frame=spec.frame)

    def raw(self, cal: NdCalibration, samples: int) -> Any:
        """Every sensor expression (m,), read ``samples`` times, each the trimmed mean of its readings."""
        spec, backend = cal.spec, self.owner.backend
        names = sorted({name for signal in spec.signals for name in signal.sensors})
        values: list[list[float]] = [[] for _ in spec.signals]
        for _ in range(samples):
            read = {name: backend.read(name) for name in names}
            for j, signal in enumerate(spec.signals):
                values[j].append(sum(k * read[name] for name, k in signal.terms))
        cal.observed(self.owner.time())
        cal.stats.readings += samples * len(spec.signals)
        return _array([trimmed_mean(v) for v in values])

    def signal(self, cal: NdCalibration) -> Any:
        """The signals (m,) relative to s_ref."""
        assert cal.s_ref is not None
        return self.raw(cal, cal.spec.samples) - cal.s_ref

    def _axes(self, cal: NdCalibration) -> Pose:
        return task_axes(cal.spec, self.owner.frames[cal.spec.name])

    def get_correction(self, mapping: MappingValue) -> Pose:
        """Case 1: p_ref moved by x_est (n,). Case 2: HERE moved by the Broyden session's next step."""
        cal = self.calibration(mapping)
        spec, owner = cal.spec, self.owner
        frame, axes = owner.frames[spec.name], self._axes(cal)
        truth = owner.truth_backend
        if cal.stats.x_true_all is None and truth is not None:  # the execution's first look: the truth, for reports
            true = [truth.truth(axes, kind, axis) for kind, axis in spec.dimensions]
            if all(v is not None for v in true):
                cal.stats.x_true_all = tuple(float(v) for v in true if v is not None)
                cal.stats.x_true = cal.stats.x_true_all[0]
        if not spec.modifies:
            signal = self.signal(cal)
            x_est = cal.locate(signal)
            dead = cal.in_dead_band(signal)
            self._trace(cal, "n-D estimate", signal=signal.tolist(), x_est=x_est.tolist(), dead_band=dead)
            return moved(frame, axes, spec, x_est)
        signal, reading = owner.shared_reading(spec.name, "getCorrection", lambda: self.signal(cal))
        before = len(cal.data)
        try:
            step, done = cal.step(signal, owner.time(), reading)
        except CalibrationError as error:
            raise CalibrationUseError(str(error)) from None
        self._trace(
            cal, "n-D correction", signal=signal.tolist(), step=step.tolist(), done=done, motion=cal.stats.corrections,
            tuples_added=len(cal.data) - before,
        )  # fmt: skip
        return moved(owner.backend.pose(), axes, spec, step)

    def update(self, mapping: MappingValue, pose: Pose) -> None:
        """Case 1: the program found the object at ``pose``; the n-D tuple (x_change, s_act) joins S."""
        cal = self.calibration(mapping)
        spec = cal.spec
        if spec.modifies:
            raise CalibrationUseError(
                f"update({mapping.name}, ...) is for mappings with MODIFIES FALSE; "
                f"{mapping.name} learns from its corrective motions by itself"
            )
        axes, origin = self._axes(cal), self.owner.frames[spec.name]
        x = _array([pose.offset_along(axes, kind, axis, origin=origin) for kind, axis in spec.dimensions])
        before = len(cal.data)
        try:
            cal.update(x, self.owner.time())
        except CalibrationError as error:
            raise CalibrationUseError(str(error)) from None
        self._trace(cal, "n-D update", x=x.tolist(), hit=cal.stats.hit, tuples_added=len(cal.data) - before)

    def at_reference(self, mapping: MappingValue) -> bool:
        """Is every signal within its SNR of s_ref? Closes an open Case 2 session."""
        cal = self.calibration(mapping)
        if cal.spec.modifies:  # one reading per correction, shared with getCorrection
            signal, reading = self.owner.shared_reading(mapping.name, "atReference", lambda: self.signal(cal))
        else:
            signal, reading = self.signal(cal), None
        before = len(cal.data)
        try:
            at = cal.settle(signal, self.owner.time(), reading)
        except CalibrationError as error:
            raise CalibrationUseError(str(error)) from None
        self._trace(cal, "n-D at reference", signal=signal.tolist(), at=at, tuples_added=len(cal.data) - before)
        return at

    def reference(self, mapping: MappingValue) -> None:
        """The program says the object is at the reference: read s_ref (m,) now, averaged."""
        cal = self._made(mapping)
        try:
            s_ref = self.raw(cal, REFERENCE_SAMPLES)
        except BackendError as error:
            raise CalibrationUseError(reference_unread(mapping.name, error)) from None
        cal.set_reference(s_ref, self.owner.time())
        self._save_reference(cal)
        self._trace(cal, "n-D reference", s_ref=s_ref.tolist(), how="read here")

    def start_execution(self, number: int) -> None:
        for cal in self.calibrations.values():
            cal.start_execution(number)

    def _trace(self, cal: NdCalibration, decision: str, **details: Any) -> None:
        if self.owner.trace is not None:
            spec = cal.spec
            self.owner.trace({
                "event": "engine", "mapping": spec.name, "decision": decision, "unit": list(spec.units), **details
            })  # fmt: skip
