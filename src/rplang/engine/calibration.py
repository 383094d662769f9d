"""One mapping's live calibration: s_ref, the data set S, and the two cases.

Case 1 (MODIFIES FALSE): :meth:`Calibration.locate` estimates where the
object is, x_est = f_est⁻¹(s_act), with a dead band (|s_act| ≤ SNR → 0) and
the RANGE clamp; after the program's search, :meth:`Calibration.update` adds
the tuple (x_change, s_act) — the signal has not changed during the search.

Case 2 (MODIFIES TRUE): :meth:`Calibration.step` drives a
:class:`~rplang.engine.secant.CorrectionSession`; when the signal is back
within SNR the session's stack becomes one tuple per motion.

Bookkeeping per execution (:class:`ExecutionStats`), the paper's Figures 8
and 9: a *hit* is an estimate that was right — in Case 1 the update happened
at the estimate's pose (the robot did not move away from x_est to find the
object: within :data:`REPEATABILITY`), any other update is a *search*; in
Case 2 the reference reached with at most one motion. The older, lenient
judgement "update's offset within TOLERANCE of x_est" is kept beside it as
``within_tolerance`` (a search that succeeds on its first probe can pass it).

Signals given to this module are relative (s - s_ref) and in the sensor's
unit; offsets are in mm or degrees; times are seconds of the backend's clock.
"""

from __future__ import annotations

import math

import numpy as np

from rplang.engine.bookkeeping import Bookkeeping
from rplang.engine.changefn import (
    REFERENCE_WEIGHT,
    Estimate,
    HybridEstimate,
    IsotonicEstimate,
    LinearEstimate,
    fit,
    hybrid_prefers_isotonic,
    hybrid_schedule,
)
from rplang.engine.dataset import DataSet
from rplang.engine.errors import CalibrationError
from rplang.engine.record import DataTuple, ExecutionStats
from rplang.engine.secant import CorrectionSession, SessionError
from rplang.engine.sliding import SlidingIsotonic
from rplang.engine.spec import MappingSpec

__all__ = ["Calibration", "CalibrationError", "DataTuple", "ExecutionStats"]


#: With FORGET λ, tuples older than this weight (λ^n < 1e-6: 454 tuples at λ = 0.97) are left out of the fit.
FORGOTTEN = 1e-6
#: REFERENCE TRACK: updates the residual is smoothed over, tuples needed before it starts, and the share
#: of the SNR the smoothed residual must exceed to move s_ref.
TRACK_MEMORY = 16.0
TRACK_AFTER = 40
TRACK_THRESHOLD = 0.35
#: Case 1: an update within this distance (mm or deg) of x_est happened at the estimate's pose — a hit. It is
#: a robot's repeatability: far below the 20 mm of a search probe, far above the rounding of a pose's offset.
REPEATABILITY = 0.1
#: The isotonic fit of a window of at most this many tuples is kept as it slides (:class:`SlidingIsotonic`), and
#: in Case 2 its order by offset (:meth:`~rplang.engine.dataset.DataSet.by_offset`).
SLIDES_UP_TO = 100_000


class Calibration(Bookkeeping[float]):
    """S, s_ref and the correction logic of one mapping."""

    def __init__(self, spec: MappingSpec) -> None:
        super().__init__(spec)
        self.data = DataSet()
        for x, s in spec.initial_table:
            self.data.append(x, s, 0.0, "initial", 0)
        self._estimate: Estimate | None = None
        self._fitted_version = -1
        self._fitted_count = 0  # |S| at the last fit
        self._fitted_data: DataSet | None = None  # the S it was (a replaced S is refitted)
        self._hybrid_key: tuple[DataSet, int, int] | None = None  # ESTIMATOR hybrid: the S prefix it chose on ...
        self._hybrid_isotonic = False  # ... and its choice
        self._weights_for: tuple[int, np.ndarray | None] = (-1, None)  # FORGET's weights of the last view size
        self.session: CorrectionSession | None = None
        self._window = self._fitted_window(spec)
        self._ageless = spec.age is None  # AGE's view moves with the clock: refitted at every ask
        self._slides = slides = self._slide_window(spec, self._window)
        self._sliding = None if slides is None else self._sliding_fit(spec, slides)

    @staticmethod
    def _slide_window(spec: MappingSpec, window: int | None) -> int | None:
        """The window a fit sees where what is kept of it may slide with it (else None): one of at most
        :data:`SLIDES_UP_TO` tuples (that state grows with it), not under AGE (its view follows the clock)."""
        return window if window is not None and window <= SLIDES_UP_TO and spec.age is None else None

    @staticmethod
    def _sliding_fit(spec: MappingSpec, window: int) -> SlidingIsotonic | None:
        """The isotonic fit kept as FORGET's (or WINDOW's) window slides, where the estimate may be isotonic.

        Only in Case 1 (MODIFIES FALSE). Case 2 (MODIFIES TRUE) was made to slide too (branch case2, with
        :meth:`~rplang.engine.changefn.Estimate.inverse_slope`'s tie rule so that a last bit cannot choose the
        secant's segment) and every decision held, but it did not pay: whole-count signals make blocks of
        7.5 tuples on average, and a step re-pushes ~38 points through Python, ~60-65 µs against the batch
        refit's ~70 (benchmarks/README.md). There the batch refit stays, with its exact floats.
        Only for a window that slides (:meth:`_slide_window`; without one S is unbounded: the batch refit; the
        state keeps five lists of Python floats, ~160 B a tuple).
        """
        if spec.modifies or spec.estimator not in ("isotonic", "hybrid"):
            return None
        return SlidingIsotonic(spec.forget_factor, window, REFERENCE_WEIGHT, spec.initial_slope)

    @staticmethod
    def _fitted_window(spec: MappingSpec) -> int | None:
        """How many of the newest tuples a fit sees: WINDOW, and FORGET's memory (None: all)."""
        factor, window = spec.forget_factor, spec.window
        if factor < 1.0:  # tuples weighing less than FORGOTTEN change nothing: a refit then costs O(1), not O(|S|)
            memory = math.ceil(math.log(FORGOTTEN) / math.log(factor))
            window = memory if window is None else min(window, memory)
        return window

    @property
    def tuples(self) -> list[DataTuple]:
        return list(self.data)

    # -- the estimate
    @property
    def estimate(self) -> Estimate:
        """f_est over the tuples the drift rows let it see, refitted lazily after S changed."""
        estimate = self._estimate
        if estimate is not None and self._fitted_version == self.data.version and self._ageless:
            return estimate  # the common case (4.6 asks an execution, 1.6 refits): one comparison
        return self._refit()

    def _refit(self) -> Estimate:
        """Fit f_est to S as it is now (or take the new tuples into the paper's estimate), and keep it."""
        spec = self.spec
        window = self._window
        appended = len(self.data) - self._fitted_count
        if (
            isinstance(self._estimate, LinearEstimate)
            and self._fitted_data is self.data
            and window is None
            and spec.age is None
            and appended == self.data.version - self._fitted_version >= 0  # S only grew: no clear
        ):  # the paper's estimate over all of S takes the new tuples in O(log |S|) each, not a refit
            new = self.data.view(appended)
            self._estimate.extend(new.x, new.s)
        else:
            isotonic = self._hybrid_choice(window) if spec.estimator == "hybrid" else None
            sliding = self._sliding
            if sliding is not None and window is not None and (isotonic or spec.estimator == "isotonic"):
                # The window's isotonic fit repaired where the new tuples changed it, not refitted.
                kind = HybridEstimate if isotonic else IsotonicEstimate
                count = min(len(self.data), window)
                self._estimate = kind.from_knots(*sliding.knots(self.data), count, spec.initial_slope)
            else:
                view = self.data.view(window, spec.age, self.now)
                # An isotonic fit's order by offset, kept as the window slides (DataSet.by_offset: a list of
                # floats and a buffer, ~50 B a tuple: only where it slides), the root's offset after the tuples.
                uses_order = isotonic or spec.estimator in ("isotonic", "pchip")
                order = self.data.by_offset(window) if uses_order and self._slides is not None else None
                self._estimate = fit(
                    spec.estimator, view.x, view.s, spec.initial_slope, self._weights(len(view)), isotonic,
                    checked=True, order=order,
                )  # fmt: skip
        self._fitted_version, self._fitted_count, self._fitted_data = self.data.version, len(self.data), self.data
        return self._estimate

    def _weights(self, n: int) -> np.ndarray | None:
        """FORGET's weights of a view of ``n`` tuples: the newest weighs 1, one k tuples older λ^k (None: all 1).

        Kept for the last ``n`` asked (read-only): once S outgrows FORGET's window every refit asks the same.
        """
        if n == self._weights_for[0]:
            return self._weights_for[1]
        factor = self.spec.forget_factor
        weights = None
        if factor < 1.0 and n:
            weights = factor ** np.arange(n - 1, -1, -1, dtype=float)
            weights.flags.writeable = False
        self._weights_for = (n, weights)
        return weights

    def _hybrid_choice(self, window: int | None) -> bool:
        """ESTIMATOR hybrid's model (True: isotonic), cross-validated on S's prefix at the last decision size.

        A pure function of S (:func:`~rplang.engine.changefn.hybrid_schedule`): the prefix's view is what
        the estimate saw when S had that size, AGE counted back from the prefix's newest tuple, so a run
        continued from the store chooses as one that never stopped. Kept until |S| reaches the next size.
        """
        data, spec = self.data, self.spec
        size = hybrid_schedule(len(data))
        key = (data, data.generation, size)
        if self._hybrid_key != key:
            newest = data.time_at(size - 1) if size else None
            view = data.view(window, spec.age, newest, end=size)
            weights = self._weights(len(view))
            w = np.ones(len(view)) if weights is None else weights
            self._hybrid_isotonic = hybrid_prefers_isotonic(view.x, view.s, w, spec.initial_slope)
            self._hybrid_key = key
        return self._hybrid_isotonic

    def add(self, x: float, s: float, time: float, source: str) -> None:
        self.data.append(x, s, time, source, self.execution)
        self.stats.tuples_added += 1

    def in_dead_band(self, signal: float) -> bool:
        return abs(signal) <= self.spec.snr

    def tolerance(self, signal: float) -> float:
        """The tolerance of ``within_tolerance`` (not of a hit): TOLERANCE, else the offsets the SNR hides here.

        A signal change within SNR is not recognised, so the estimate cannot be
        judged finer than the offsets whose estimated signals lie within SNR of
        this one: half of |f_est⁻¹(s + SNR) − f_est⁻¹(s − SNR)|. At least 1 (mm
        or deg), at most a tenth of RANGE's width.
        """
        if self.spec.tolerance is not None:
            return self.spec.tolerance
        low, high = self.spec.range
        inverse, snr = self.estimate.inverse, self.spec.snr
        hidden = abs(inverse(signal + snr) - inverse(signal - snr)) / 2
        return min(max(1.0, hidden), (high - low) / 10)

    # -- Case 1
    def locate(self, signal: float) -> float:
        """Case 1: x_est for the relative signal: dead band, inverse, clamp."""
        if not math.isfinite(signal):
            raise CalibrationError(f"{self.spec.name}: the signal is not a number ({signal})")
        self._last_signal = signal
        x_est = 0.0 if self.in_dead_band(signal) else self.spec.clamp(self.estimate.inverse(signal))
        self._last_estimate = x_est
        if self.stats.signal is None:
            self.stats.signal, self.stats.x_est = signal, x_est
        return x_est

    def update(self, x_change: float, time: float) -> None:
        """Case 1: the object was found at ``x_change``; add (x_change, s_act).

        A hit when ``x_change`` is the estimate's pose (within
        :data:`REPEATABILITY`): the program did not have to search.
        """
        if self._last_signal is None or self._last_estimate is None:
            name = self.spec.name
            raise CalibrationError(f"update({name}, ...) needs a getCorrection({name}) before it in the same execution")
        self.stats.updates += 1
        signal = self._last_signal
        error = abs(x_change - self._last_estimate)
        hit = error <= REPEATABILITY
        self.stats.record_hit(hit)
        self.stats.record_within_tolerance(error <= self.tolerance(signal))
        if not hit:
            self.stats.searches += 1
        if self.spec.reference_mode == "track":
            signal = self._track(x_change, signal)
        # A tuple inside the dead band says nothing about f beyond the root; skip it when it agrees.
        if not (hit and self.in_dead_band(signal)):
            self.add(x_change, signal, time, "update")

    def _track(self, x: float, signal: float) -> float:
        """REFERENCE TRACK: follow an additive drift of s_ref; returns the signal relative to the s_ref now.

        An update is a known offset with its signal: the residual against the
        current estimate, smoothed over about :data:`TRACK_MEMORY` updates, is
        how far s_ref has moved since the data was gathered. Once it exceeds
        half the SNR, s_ref moves by it (old tuples keep their values: they
        were relative to the s_ref of their time).
        """
        if self.s_ref is None or len(self.data) < TRACK_AFTER:
            return signal
        residual = signal - self.estimate(x)
        self.track_drift += (residual - self.track_drift) / TRACK_MEMORY
        if abs(self.track_drift) > TRACK_THRESHOLD * self.spec.snr:
            self.s_ref += self.track_drift
            signal -= self.track_drift
            self.track_drift = 0.0
        return signal

    # -- Case 2
    def step(self, signal: float, time: float, reading: int | None = None) -> tuple[float, bool]:
        """Case 2: the motion to make now, for the signal just read.

        Returns ``(step, done)``: move by ``step`` (mm or deg) along the
        dimension; ``done`` when the signal is within SNR (step is then 0).
        ``reading`` numbers the reading: one the session has seen already
        (atReference's, reused) is not counted twice.
        """
        self._settled = False
        session = self._session()
        before = session.correction
        if self.stats.signal is None and math.isfinite(signal):
            x_est = 0.0 if self.in_dead_band(signal) else self.estimate.inverse(signal)
            self.stats.signal, self.stats.x_est = signal, x_est
        try:
            if self._observe(session, signal, reading):
                self._close(time)
                return 0.0, True
            target = session.next_correction()
        except SessionError as error:
            self.session = None
            raise CalibrationError(str(error)) from None
        if target != before:  # not a pause to read again
            self.stats.corrections += 1
        return target - before, False

    def _session(self) -> CorrectionSession:
        """The open session, else a new one, which fits f_est only if it moves (one opening within SNR never does)."""
        if self.session is None:
            spec = self.spec
            self.session = CorrectionSession(
                lambda: self.estimate, spec.snr, spec.range, spec.max_corrections, spec.name
            )
        return self.session
