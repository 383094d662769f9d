"""One n-D mapping's live calibration: s_ref (m,), the n-D data set S, and the two cases (issue 17).

The n-D twin of :mod:`rplang.engine.calibration`, with the same shape and
the same bookkeeping (:class:`~rplang.engine.record.ExecutionStats`):

Case 1 (MODIFIES FALSE): :meth:`NdCalibration.locate` estimates where the
object is, x_est = f_est⁻¹(s_act) (n,), with a dead band (every
|s_j| ≤ SNR_j → 0) and the RANGE clamp per dimension; after the program's
search, :meth:`NdCalibration.update` adds the n-D tuple (x_change, s_act).
A *hit* is an update at the estimate's pose (every dimension within
:data:`~rplang.engine.calibration.REPEATABILITY`).

Case 2 (MODIFIES TRUE): :meth:`NdCalibration.step` drives a
:class:`~rplang.engine.broyden.BroydenSession`; when every signal is back
within its SNR the session's stack becomes one n-D tuple per motion. A hit
is the reference reached with at most one motion.

Not (yet) for n-D mappings: REFERENCE TRACK (s_ref stays as measured),
INITIAL TABLE (the checker says so). WINDOW, AGE and FORGET restrict or
weigh the tuples as in 1-D.

Signals given to this module are relative (s - s_ref), one per sensor
expression; offsets are mm or degrees, one per dimension.
"""

from __future__ import annotations

import math

import numpy as np

from rplang.engine.bookkeeping import Bookkeeping
from rplang.engine.broyden import BroydenSession, SessionError
from rplang.engine.calibration import FORGOTTEN, REPEATABILITY
from rplang.engine.dataset import FloatArray
from rplang.engine.errors import CalibrationError
from rplang.engine.ndchangefn import LocalLinearEstimate, fit_nd, initial_jacobian
from rplang.engine.record import NdTuple
from rplang.engine.spec import MappingSpec

__all__ = ["NdCalibration"]


class NdCalibration(Bookkeeping[FloatArray]):
    """S, s_ref and the correction logic of one n-D mapping."""

    def __init__(self, spec: MappingSpec) -> None:
        if not spec.is_nd:
            raise ValueError(f"{spec.name} is a 1-D mapping: rplang.engine.calibration.Calibration serves it")
        super().__init__(spec)  # REFERENCE TRACK is 1-D only: track_drift stays 0
        self.n, self.m = len(spec.dimensions), len(spec.signals)
        self.snr = np.array(spec.snrs, dtype=float)
        self.ranges = np.array(spec.ranges, dtype=float)
        self.prior = initial_jacobian(self.m, self.n, spec.initial_slopes or spec.initial_slope)
        self.data: list[NdTuple] = []
        self.session: BroydenSession | None = None
        self._estimate: LocalLinearEstimate | None = None
        self._fitted = -1  # |S| at the last fit

    @property
    def tuples(self) -> list[NdTuple]:
        return list(self.data)

    # -- the estimate
    @property
    def estimate(self) -> LocalLinearEstimate:
        """f_est over the tuples WINDOW, AGE and FORGET let it see, refitted after S grew."""
        spec = self.spec
        if self._estimate is None or self._fitted != len(self.data) or spec.age is not None:
            tuples = self.data
            factor = spec.forget_factor if spec.forget is not None else 1.0  # n-D: forget only when asked
            window = spec.window
            if factor < 1.0:
                memory = math.ceil(math.log(FORGOTTEN) / math.log(factor))
                window = memory if window is None else min(window, memory)
            if window is not None:
                tuples = tuples[-window:]
            if spec.age is not None:
                tuples = [t for t in tuples if t.time >= self.now - spec.age]
            x = np.array([t.x for t in tuples], dtype=float).reshape(-1, self.n)
            s = np.array([t.s for t in tuples], dtype=float).reshape(-1, self.m)
            weights = factor ** np.arange(len(tuples) - 1, -1, -1, dtype=float) if factor < 1.0 else None
            self._estimate = fit_nd(spec.estimator, x, s, self.snr, self.prior, weights)
            self._fitted = len(self.data)
        return self._estimate

    def add(self, x: FloatArray, s: FloatArray, time: float, source: str) -> None:
        if not (np.isfinite(x).all() and np.isfinite(s).all()):
            raise ValueError(f"a data tuple must be finite, got ({x}, {s})")
        self.data.append(NdTuple(tuple(map(float, x)), tuple(map(float, s)), time, source, self.execution))
        self.stats.tuples_added += 1

    def set_reference(self, s_ref: FloatArray, time: float) -> None:
        super().set_reference(np.asarray(s_ref, dtype=float), time)

    def in_dead_band(self, signal: FloatArray) -> bool:
        return bool((np.abs(signal) <= self.snr).all())

    def clamp(self, correction: FloatArray) -> FloatArray:
        clamped: FloatArray = np.clip(correction, self.ranges[:, 0], self.ranges[:, 1])
        return clamped

    def tolerance(self, signal: FloatArray) -> FloatArray:
        """Per dimension: TOLERANCE, else the offsets a signal change of SNR hides here (|J⁺|·SNR), at least 1,
        at most a tenth of RANGE's width — the 1-D rule, through the local Jacobian."""
        width = self.ranges[:, 1] - self.ranges[:, 0]
        if self.spec.tolerance is not None:
            return np.full(self.n, self.spec.tolerance)
        jac = self.estimate.jacobian(signal)
        hidden = np.abs(np.linalg.pinv(jac / self.snr[:, None])).sum(axis=1)
        tolerance: FloatArray = np.minimum(np.maximum(1.0, hidden), width / 10)
        return tolerance

    def _first_look(self, signal: FloatArray, x_est: FloatArray) -> None:
        if self.stats.signal_all is None:
            self.stats.signal_all, self.stats.x_est_all = tuple(map(float, signal)), tuple(map(float, x_est))
            self.stats.signal, self.stats.x_est = float(signal[0]), float(x_est[0])

    # -- Case 1
    def locate(self, signal: FloatArray) -> FloatArray:
        """Case 1: x_est (n,) for the relative signals (m,): dead band, inverse, clamp."""
        signal = np.asarray(signal, dtype=float)
        if not np.isfinite(signal).all():
            raise CalibrationError(f"{self.spec.name}: a signal is not a number ({signal.tolist()})")
        self._last_signal = signal
        x_est = np.zeros(self.n) if self.in_dead_band(signal) else self.clamp(self.estimate.inverse(signal))
        self._last_estimate = x_est
        self._first_look(signal, x_est)
        return x_est

    def update(self, x_change: FloatArray, time: float) -> None:
        """Case 1: the object was found at ``x_change`` (n,); add (x_change, s_act)."""
        if self._last_signal is None or self._last_estimate is None:
            name = self.spec.name
            raise CalibrationError(f"update({name}, ...) needs a getCorrection({name}) before it in the same execution")
        x_change = np.asarray(x_change, dtype=float)
        self.stats.updates += 1
        signal = self._last_signal
        error = np.abs(x_change - self._last_estimate)
        hit = bool((error <= REPEATABILITY).all())
        self.stats.record_hit(hit)
        self.stats.record_within_tolerance(bool((error <= self.tolerance(signal)).all()))
        if not hit:
            self.stats.searches += 1
        if not (hit and self.in_dead_band(signal)):  # a tuple in the dead band that agrees says nothing new
            self.add(x_change, signal, time, "update")

    # -- Case 2
    def step(self, signal: FloatArray, time: float, reading: int | None = None) -> tuple[FloatArray, bool]:
        """Case 2: the motion (n,) to make now for the signals just read; ``done`` when all are within SNR."""
        self._settled = False
        signal = np.asarray(signal, dtype=float)
        session = self._session()
        before = session.correction
        if self.stats.signal_all is None and np.isfinite(signal).all():
            x_est = np.zeros(self.n) if self.in_dead_band(signal) else self.estimate.inverse(signal)
            self._first_look(signal, x_est)
        try:
            if self._observe(session, signal, reading):
                self._close(time)
                return np.zeros(self.n), True
            target = session.next_correction()
        except SessionError as error:
            self.session = None
            raise CalibrationError(str(error)) from None
        if not np.array_equal(target, before):  # not a pause to read again
            self.stats.corrections += 1
        return target - before, False

    def _session(self) -> BroydenSession:
        if self.session is None:
            spec = self.spec
            self.session = BroydenSession(lambda: self.estimate, self.snr, self.ranges, spec.max_corrections, spec.name)
        return self.session
