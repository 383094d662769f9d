"""Estimates f_est of the change function, fitted to a view of the data set S.

An estimate is fitted once and evaluated by calling it: ``est(x)`` is the
signal expected at offset x (mm or deg), ``est.inverse(s)`` the offset
estimated for a signal s relative to s_ref. Four kinds, chosen by the
mapping's ``ESTIMATOR`` row:

``linear``
    The paper's own: linear interpolation over all tuples. Tuples with equal
    signals are averaged, so the inverse is a function of s even for noisy,
    non-monotone data — but noise then makes it wiggle. Kept incrementally
    (:meth:`LinearEstimate.extend`, O(log |S|) a tuple), bit-identical to a refit.
``isotonic``
    A monotone least-squares fit (PAVA: :func:`pava`, the arithmetic of
    ``scipy.optimize.isotonic_regression`` without its 0.3 s import) of s
    over x, tied offsets pooled first, its direction taken from the data;
    linear through the means of the fitted blocks. Noise is averaged away
    instead of interpolated.
``pchip``
    A monotone cubic (``scipy.interpolate.PchipInterpolator``) through the
    isotonic knots: smooth, and it never overshoots. Its inverse solves that
    cubic, so f_est(f_est⁻¹(s)) = s.
``hybrid``
    A two-parameter rational curve s = a·x/(1 + b·x) or the isotonic fit,
    whichever predicts held-out tuples' offsets better (cross-validation): a
    monotone, smooth prior that learns from three tuples and averages the
    noise of all, and gives way to the data where it is wrong. The
    cross-validation costs FOLDS fits of each kind, so a live calibration
    makes that choice only when |S| reaches a size of :func:`hybrid_schedule`
    (every size up to 8, then four a doubling, then every 256th), from the
    prefix of S of that size, and refits only the chosen model in between:
    a pure function of S, so a run continued from the store decides as one
    that never stopped.

Every estimate passes through the change function's one known point, the
root (0, 0) — by definition s is relative to s_ref — weighted for
``isotonic`` and ``pchip`` as the :data:`REFERENCE_WEIGHT` readings s_ref is
averaged from (for ``linear``, as one tuple: the paper's). Outside the knots
the outer segment's slope extends the estimate; with no tuple at all it is
the initial line s = k·x (k = 1 is the paper's bisecting line). The inverse
is always defined, single-valued and finite; for ``isotonic`` and ``pchip``
it is monotone.
"""

from __future__ import annotations

import bisect
import functools
import math
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable
from typing import Self, cast

import numpy as np
import numpy.typing as npt

from rplang.engine.dataset import FloatArray, IntArray
from rplang.engine.rational import (
    RationalKnots,
    fit_curve,
    fit_curves,
    fit_rational,
    rational_inverse,
    rational_knots,
)
from rplang.engine.signalgroups import OffsetOrder, SignalGroups

#: The root (0, 0) counts as this many tuples: s_ref is the mean of as many readings.
REFERENCE_WEIGHT = 10.0
#: Fits of at most this many distinct offsets run :func:`pava` in Python until scipy.optimize is imported; larger
#: ones, and all after that, scipy's (the same figures, 6x faster a point, but a 0.3 s import a short run never pays).
PAVA_IN_PYTHON_UP_TO = 64
#: Signals (and offsets) closer than this are one knot: a spacing near zero would make slopes overflow.
KNOT_RESOLUTION = 1e-9
#: A signal this close to a knot, relative to its magnitude (at least 1), is on it where a slope is read: the
#: rounding of a block's mean (< n·2⁻⁵³ relative for n tuples) is far below it, the knots' spacing far above.
KNOT_TIE = 2.0**-36
#: ``hybrid``'s cross-validation holds each tuple out alone below this many tuples (1-2 ms at 19 tuples) ...
LEAVE_ONE_OUT = 20
#: ... and from there on this many interleaved folds: a fit then costs FOLDS isotonic and rational fits.
FOLDS = 10
#: ... and its two error sums decide at once unless they lie within this share of their bound (Σw · the cap) times
#: the folds' reach (the cap over the smallest fold's max|x|): the last bits of the folds' curves fitted together,
#: magnified where a held-out tuple lies far outside its fold (:func:`_isotonic_predicts_better`); closer, fold by fold.
CLOSE = 1e-9
#: :func:`hybrid_schedule`: every |S| up to this is a decision size ...
DECIDE_EVERY_UP_TO = 8
#: ... and from the decision sizes' step reaching this on, every multiple of it (the cross-validation's cost
#: spread over this many tuples: about 4 µs a tuple on the FORGET window's 454, ~1 ms a cross-validation).
DECIDE_STEP_AT_MOST = 256


class Estimate(ABC):
    """A fitted f_est with its inverse. Subclasses build the knots."""

    kind: str

    def __init__(
        self,
        x: npt.ArrayLike,
        s: npt.ArrayLike,
        initial_slope: float = 1.0,
        weights: npt.ArrayLike | None = None,
        *,
        checked: bool = False,
        order: IntArray | None = None,
    ) -> None:
        """``checked``: x, s (and weights) are 1-D float arrays of one length, finite, weights > 0 — a
        :class:`~rplang.engine.dataset.DataSet` view and its FORGET weights — so they are not checked again.
        ``order``: the stable order by offset of x and the root after it (``np.argsort(np.append(x, 0.0),
        kind="stable")``: :meth:`~rplang.engine.dataset.DataSet.by_offset`'s), so an isotonic fit does not sort."""
        if initial_slope == 0 or not math.isfinite(initial_slope):
            raise ValueError("initial_slope must be finite and non-zero")
        self.initial_slope = initial_slope
        xa, sa = np.asarray(x, dtype=float), np.asarray(s, dtype=float)
        if checked:
            wa = np.ones(len(xa)) if weights is None else np.asarray(weights, dtype=float)
        else:
            xa, sa = xa.reshape(-1), sa.reshape(-1)
            if xa.shape != sa.shape or not (np.isfinite(xa).all() and np.isfinite(sa).all()):
                raise ValueError("tuples must be finite pairs (x, s)")
            wa = np.ones(len(xa)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
            if wa.shape != xa.shape or not (np.isfinite(wa).all() and (wa > 0).all()):
                raise ValueError("weights must be positive, one per tuple")
        self.count = len(xa)  # tuples fitted, the root not counted
        self._fit(xa, sa, wa, order)

    @abstractmethod
    def _fit(self, x: FloatArray, s: FloatArray, w: FloatArray, order: IntArray | None) -> None:
        """Fit to the tuples (validated, finite); ``w`` weighs them; ``order`` as :class:`Estimate` says (or
        None). Knots include the root."""

    def _set_knots(self, xk: FloatArray, sk: FloatArray, increasing: bool | None = None) -> None:
        """Keep f_est's knots (x ascending) and the inverse's (the same, by increasing s).

        ``increasing``: the signals are strictly monotone that way (isotonic knots), so sorting them
        is keeping or reversing them; None sorts.
        """
        self._knots_x, self._knots_s = xk, sk
        self._arrays_made = True
        self._knots_lists: tuple[list[float], list[float]] | None = None
        self._increasing = increasing
        if increasing is None:
            order = np.argsort(sk, kind="stable")
            self._inv_s, self._inv_x = sk[order], xk[order]
        else:
            step = 1 if increasing else -1
            self._inv_s, self._inv_x = sk[::step], xk[::step]
        # The inverse reads plain floats: bisect on a list is several times cheaper a call than numpy's.
        self._inv_s_list: list[float] = self._inv_s.tolist()
        self._inv_x_list: list[float] = self._inv_x.tolist()

    @classmethod
    def from_knots(
        cls, xk: list[float], sk: list[float], increasing: bool, count: int, initial_slope: float = 1.0
    ) -> Self:
        """An estimate through knots fitted already (:class:`~rplang.engine.sliding.SlidingIsotonic`'s), copied.

        ``xk`` ascending, ``sk`` strictly monotone the way ``increasing`` says; ``count`` tuples fitted. Plain
        floats in, plain floats kept: the arrays :attr:`knots_x` and :attr:`knots_s` are made only if asked.
        """
        estimate = cls.__new__(cls)
        estimate.initial_slope, estimate.count = initial_slope, count
        estimate._from_knots()
        step = 1 if increasing else -1
        estimate._arrays_made = False
        estimate._knots_lists = None
        estimate._increasing = increasing
        estimate._inv_s_list, estimate._inv_x_list = sk[::step], xk[::step]
        return estimate

    def _from_knots(self) -> None:
        """What a subclass sets, besides the knots, when made by :meth:`from_knots` (it fits nothing)."""
        raise TypeError(f"a {self.kind} estimate is not made from isotonic knots")

    def _make_arrays(self) -> None:
        """The knots as arrays, from the inverse's lists (an estimate made by :meth:`from_knots`)."""
        step = 1 if self._increasing else -1
        self._inv_s, self._inv_x = np.array(self._inv_s_list), np.array(self._inv_x_list)
        self._knots_x, self._knots_s = self._inv_x[::step], self._inv_s[::step]
        self._arrays_made = True

    @property
    def knots_x(self) -> FloatArray:
        """f_est's knots' offsets, ascending (mm or deg)."""
        if not self._arrays_made:
            self._make_arrays()
        return self._knots_x

    @property
    def knots_s(self) -> FloatArray:
        """f_est's knots' signals, in the order of :attr:`knots_x`."""
        if not self._arrays_made:
            self._make_arrays()
        return self._knots_s

    @property
    def fitted(self) -> bool:
        """False while the estimate is still the initial line."""
        return len(self._inv_s_list) >= 2

    def __call__(self, x: float) -> float:
        """f_est(x): the signal expected at offset x."""
        if not self.fitted:
            return self.initial_slope * x
        return _finite(self._forward(x), self.initial_slope * x)

    def inverse(self, s: float) -> float:
        """f_est⁻¹(s): the offset estimated for signal s."""
        if not self.fitted:
            return s / self.initial_slope
        return _finite(self._backward(s), s / self.initial_slope)

    def inverse_slope(self, s: float) -> float:
        """dx/ds of the inverse at signal s (a secant step's fallback slope)."""
        if not self.fitted:
            return 1.0 / self.initial_slope
        ts, vs = self._inv_s_list, self._inv_x_list
        # An isotonic fit's knots (block means) snap a reading on them to the right-hand segment; sampled curves'
        # knots are read as they lie (RationalKnots reads them one by one, bit for bit as these).
        i = _slope_segment(ts, s, ties=self._increasing is not None)
        return _chord_slope(ts[i], ts[i + 1], vs[i], vs[i + 1], ts[0], ts[-1], vs[0], vs[-1], self.initial_slope)

    def _forward(self, x: float) -> float:
        if self._knots_lists is None:  # built on the first call: only REFERENCE TRACK and plots call it
            if self._increasing is None:
                self._knots_lists = (self._knots_x.tolist(), self._knots_s.tolist())
            elif self._increasing:  # the inverse's lists are the knots' own (never written: shared, not copied)
                self._knots_lists = (self._inv_x_list, self._inv_s_list)
            else:  # ... or reversed: no second tolist
                self._knots_lists = (self._inv_x_list[::-1], self._inv_s_list[::-1])
        return _interp_list(x, *self._knots_lists)

    def _backward(self, s: float) -> float:
        return _interp_list(s, self._inv_s_list, self._inv_x_list)


class LinearEstimate(Estimate):
    """The paper's estimate: linear interpolation over every tuple (equal signals averaged).

    Kept incrementally: :meth:`extend` adds tuples at O(log |S|) each, so a
    refit after an execution does not grow with S. The inverse reads the
    groups of equal signals, sorted by signal; the forward curve f_est(x)
    reads the same groups sorted by mean offset, an order built on the first
    forward call (only REFERENCE TRACK and plots make one) and kept from then on.
    """

    kind = "linear"

    def _fit(self, x: FloatArray, s: FloatArray, w: FloatArray, order: IntArray | None) -> None:
        # Group by signal (the inverse must be a function of s), averaging x; the root is a tuple too.
        s_all = np.append(_signal_keys(s), 0.0)
        x_all = np.append(x, 0.0)
        w_all = np.append(w, 1.0)
        keys, where = np.unique(s_all, return_inverse=True)
        sum_wx = np.asarray(np.bincount(where, weights=w_all * x_all), dtype=float)
        sum_w = np.asarray(np.bincount(where, weights=w_all), dtype=float)
        self._groups = SignalGroups(keys, sum_wx, sum_w)
        self._by_offset: OffsetOrder | None = None

    def extend(self, x: npt.ArrayLike, s: npt.ArrayLike) -> None:
        """Add tuples of weight 1 to the fit, as if it had been fitted to them too."""
        # Plain floats: one new tuple per execution is the common case, and numpy's per-call overhead dominates it.
        xs = np.asarray(x, dtype=float).reshape(-1).tolist()
        ss = np.asarray(s, dtype=float).reshape(-1).tolist()
        if len(xs) != len(ss) or not all(math.isfinite(v) for v in (*xs, *ss)):
            raise ValueError("tuples must be finite pairs (x, s)")
        add, order = self._groups.add, self._by_offset
        for offset, signal in zip(xs, ss, strict=True):
            key = round(signal / KNOT_RESOLUTION) * KNOT_RESOLUTION  # as _signal_keys: half to even
            before, after = add(key, offset, 1.0)
            if order is not None:
                order.move(None if before is None else (before, key), (after, key))
        self.count += len(xs)

    @property
    def fitted(self) -> bool:
        return len(self._groups) >= 2

    @property
    def knots_x(self) -> FloatArray:
        return self._knots()[0]

    @property
    def knots_s(self) -> FloatArray:
        return self._knots()[1]

    def _knots(self) -> tuple[FloatArray, FloatArray]:
        """(mean offsets, signal keys) of every group, by offset (ties by signal): O(groups)."""
        keys, xk = self._groups.arrays()
        order = np.argsort(xk, kind="stable")
        return xk[order], keys[order]

    def _backward(self, s: float) -> float:
        (t0, v0), (t1, v1) = self._groups.bracket(s)
        return _lerp(s, t0, t1, v0, v1)

    def inverse_slope(self, s: float) -> float:
        if not self.fitted:
            return 1.0 / self.initial_slope
        (t0, v0), (t1, v1) = self._groups.bracket(s)
        (first_s, first_x), (last_s, last_x) = self._groups.first(), self._groups.last()
        return _chord_slope(t0, t1, v0, v1, first_s, last_s, first_x, last_x, self.initial_slope)

    def _forward(self, x: float) -> float:
        if self._by_offset is None:
            xk, sk = self._knots()
            self._by_offset = OffsetOrder(list(zip(xk.tolist(), sk.tolist(), strict=True)), KNOT_RESOLUTION)
        order = self._by_offset
        if not order.close:
            (t0, v0), (t1, v1) = order.bracket(x)
            return _lerp(x, t0, t1, v0, v1)
        # Offsets closer than KNOT_RESOLUTION are one knot, with their signals' mean (the slope would overflow).
        rounded = order.rounded_bracket(x)
        if rounded is None:
            return self.initial_slope * x
        (t0, v0), (t1, v1) = rounded
        return _lerp(x, t0, t1, v0, v1)


class IsotonicEstimate(Estimate):
    """A monotone least-squares fit of s over x; linear through the block means."""

    kind = "isotonic"

    def _fit(self, x: FloatArray, s: FloatArray, w: FloatArray, order: IntArray | None) -> None:
        self._set_knots(*_isotonic_knots(x, s, w, self.initial_slope, order))

    def _from_knots(self) -> None:
        pass

    def inverse(self, s: float) -> float:
        """f_est⁻¹(s): :meth:`Estimate.inverse` in two calls, not five (the default engine asks ~4 an execution)."""
        ts = self._inv_s_list
        if len(ts) < 2:
            return s / self.initial_slope
        value = _interp_list(s, ts, self._inv_x_list)
        return value if math.isfinite(value) else s / self.initial_slope

    def __call__(self, x: float) -> float:
        """f_est(x): :meth:`Estimate.__call__` likewise (REFERENCE TRACK asks it at every update)."""
        if len(self._inv_s_list) < 2:
            return self.initial_slope * x
        lists = self._knots_lists
        value = _interp_list(x, *lists) if lists is not None else self._forward(x)
        return value if math.isfinite(value) else self.initial_slope * x


class PchipEstimate(Estimate):
    """A monotone cubic through the isotonic knots; linear beyond the outer knots.

    The inverse solves the forward cubic, so f_est(f_est⁻¹(s)) = s to
    rounding: a separate interpolant of x over s (a different curve) missed
    by up to 8.5 ADC counts on the GP2D12 table.
    """

    kind = "pchip"

    def _fit(self, x: FloatArray, s: FloatArray, w: FloatArray, order: IntArray | None) -> None:
        xk, sk, increasing = _isotonic_knots(x, s, w, self.initial_slope, order)
        self._set_knots(xk, sk, increasing)
        if len(xk) >= 3:
            from scipy.interpolate import PchipInterpolator

            self._f = PchipInterpolator(xk, sk, extrapolate=False)
            self._df = self._f.derivative()
            # Per piece i, f(x) = ((c3·t + c2)·t + c1)·t + c0 with t = x - xk[i]: plain floats solve fastest.
            self._pieces: list[list[float]] = self._f.c.T.tolist()

    def _inside(self, x: float) -> bool:
        return len(self.knots_x) >= 3 and self.knots_x[0] <= x <= self.knots_x[-1]

    def _forward(self, x: float) -> float:
        if not self._inside(x):
            return _interp(x, self.knots_x, self.knots_s)
        return float(self._f(x))

    def _backward(self, s: float) -> float:
        if len(self._inv_s) < 3 or not self._inv_s[0] <= s <= self._inv_s[-1]:
            return _interp(s, self._inv_s, self._inv_x)
        # The knots' signals are strictly monotone in x, so s lies on one cubic piece, monotone there.
        j = _segment(self._inv_s, s)
        start = min(float(self._inv_x[j]), float(self._inv_x[j + 1]))
        i = min(int(np.searchsorted(self.knots_x, start)), len(self.knots_x) - 2)
        c3, c2, c1, c0 = self._pieces[i]
        width = float(self.knots_x[i + 1] - self.knots_x[i])
        return float(self.knots_x[i]) + _monotone_cubic_root(c3, c2, c1, c0 - s, width)

    def inverse_slope(self, s: float) -> float:
        """dx/ds = 1/f_est'(x) at x = f_est⁻¹(s); the knots' chords where the cubic is flat or outside."""
        x = self.inverse(s)
        if self._inside(x):
            slope = float(self._df(x))
            if slope != 0 and abs(1.0 / slope) >= KNOT_RESOLUTION:
                return 1.0 / slope
        return super().inverse_slope(s)


class HybridEstimate(Estimate):
    """The rational curve or the isotonic fit, whichever predicts held-out offsets better (cross-validation).

    Two candidates are fitted to the same tuples: the rational curve
    s = a·x/(1 + b·x) (:mod:`rplang.engine.rational`: exact for a
    1/distance sensor, a line when b = 0; two parameters average the noise of
    every tuple) and the isotonic fit (any monotone shape). The one that
    predicts the offsets of tuples it was not fitted to better is used —
    each tuple left out in turn while there are fewer than
    :data:`LEAVE_ONE_OUT`, then :data:`FOLDS` interleaved folds. The error is
    in x (mm or deg), the quantity a correction gets wrong. The prior thus
    gives way to the data wherever the data say it is wrong, at any |S|.
    """

    kind = "hybrid"

    def __init__(
        self,
        x: npt.ArrayLike,
        s: npt.ArrayLike,
        initial_slope: float = 1.0,
        weights: npt.ArrayLike | None = None,
        isotonic: bool | None = None,
        *,
        checked: bool = False,
        order: IntArray | None = None,
    ) -> None:
        """``isotonic``: the model chosen already (:func:`hybrid_prefers_isotonic`); None cross-validates here."""
        self._isotonic = isotonic
        super().__init__(x, s, initial_slope, weights, checked=checked, order=order)

    #: The rational curve's knots read one by one (:class:`~rplang.engine.rational.RationalKnots`), or None.
    _curve: RationalKnots | None = None

    def _fit(self, x: FloatArray, s: FloatArray, w: FloatArray, order: IntArray | None) -> None:
        self.uses_prior = False
        isotonic = self._isotonic
        if isotonic is None:
            isotonic = hybrid_prefers_isotonic(x, s, w, self.initial_slope)
        if isotonic:
            self._set_knots(*_isotonic_knots(x, s, w, self.initial_slope, order))
            return
        rational = fit_curve(x, s, w)
        if rational is None:  # no tuple off the root: the initial line
            self._set_knots(np.zeros(1), np.zeros(1))
            return
        self.uses_prior = True
        if RationalKnots.applies(*rational):  # not sampled: each question computes the knots it reads
            self._curve = RationalKnots(*rational)
            self._arrays_made = False
        else:
            self._set_knots(*rational_knots(*rational))

    def _from_knots(self) -> None:
        self._isotonic, self.uses_prior = True, False

    def _make_arrays(self) -> None:
        if self._curve is None:
            super()._make_arrays()
        else:  # the knots sampled as before: the same floats the one-by-one reading computes
            curve = self._curve
            self._set_knots(*rational_knots(curve.a, curve.b, curve.span))

    @property
    def fitted(self) -> bool:
        return self._curve is not None or len(self._inv_s_list) >= 2

    def inverse_slope(self, s: float) -> float:
        curve = self._curve
        if curve is None:
            return super().inverse_slope(s)
        i, last = curve.segment(s), len(curve.grid) - 1
        signal, offset = curve.signal, curve.offset
        return _chord_slope(
            signal(i), signal(i + 1), offset(i), offset(i + 1),
            signal(0), signal(last), offset(0), offset(last), self.initial_slope,
        )  # fmt: skip

    def _forward(self, x: float) -> float:
        curve = self._curve
        if curve is None:
            return super()._forward(x)
        i, grid, at = curve.forward_segment(x), curve.grid, curve.at
        return _lerp(x, grid[i], grid[i + 1], at(grid[i]), at(grid[i + 1]))

    def _backward(self, s: float) -> float:
        curve = self._curve
        if curve is None:
            return super()._backward(s)
        i = curve.segment(s)
        return _lerp(s, curve.signal(i), curve.signal(i + 1), curve.offset(i), curve.offset(i + 1))


ESTIMATORS: dict[str, type[Estimate]] = {
    "linear": LinearEstimate,
    "isotonic": IsotonicEstimate,
    "pchip": PchipEstimate,
    "hybrid": HybridEstimate,
}


def fit(
    kind: str,
    x: npt.ArrayLike,
    s: npt.ArrayLike,
    initial_slope: float = 1.0,
    weights: npt.ArrayLike | None = None,
    isotonic: bool | None = None,
    *,
    checked: bool = False,
    order: IntArray | None = None,
) -> Estimate:
    """Fit the estimator called ``kind`` to tuples (x, s), optionally weighted (forgetting).

    ``isotonic`` is the ``hybrid``'s model, chosen already (None: cross-validated on these tuples); other
    kinds ignore it. ``checked``: the tuples are known finite and well formed; ``order``: their stable
    order by offset, the root last among its ties (both as :class:`Estimate` says).
    """
    if kind == "hybrid":
        return HybridEstimate(x, s, initial_slope, weights, isotonic, checked=checked, order=order)
    return ESTIMATORS[kind](x, s, initial_slope, weights, checked=checked, order=order)


def hybrid_schedule(size: int) -> int:
    """The largest decision size of the ``hybrid``'s choice at most ``size`` (|S|): where the choice is made.

    Every size up to :data:`DECIDE_EVERY_UP_TO`; then four a doubling (10, 12, 14, 16, 20, 24, 28, 32, 40,
    …), the step growing with the size; once the step reaches :data:`DECIDE_STEP_AT_MOST`, every multiple
    of it. The first tuples, where the choice matters most, are decided one by one; a large S, where
    the cross-validation costs most, rarely.
    """
    if size <= DECIDE_EVERY_UP_TO:
        return max(size, 0)
    step = 1 << (size.bit_length() - 3)  # a quarter of the power of two at or below size
    step = min(step, DECIDE_STEP_AT_MOST)
    return size - size % step


def hybrid_prefers_isotonic(x: FloatArray, s: FloatArray, w: FloatArray, initial_slope: float = 1.0) -> bool:
    """The ``hybrid``'s choice for tuples (x, s) weighted ``w``: True for the isotonic fit, False for the curve."""
    return len(x) >= 3 and _isotonic_predicts_better(x, s, w, initial_slope)


# ---- helpers ---------------------------------------------------------------------------


def isotonic_fit(
    x: FloatArray,
    s: FloatArray,
    weights: FloatArray,
    increasing: bool,
    order: IntArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The weighted isotonic least-squares fit of s over x, tied offsets pooled first.

    Tuples whose offsets lie within :data:`KNOT_RESOLUTION` of each other are
    one point (their weighted mean signal, their summed weight) before PAVA,
    as ``sklearn.isotonic.IsotonicRegression`` does: otherwise PAVA would fit
    tied points separately and give them different values at one offset.
    Returns ``(offsets, fitted signals, weights)``, one entry per distinct
    offset, offsets ascending; the fitted signals are monotone in the given
    direction. ``x`` is not empty (every caller's holds the root, (0, 0)).

    The hot path of every refit: each step is the cheapest numpy call that gives the same floats
    (``a[1:] - a[:-1]`` is ``np.diff``; with no tied offsets, pooling is the identity and
    ``add.reduceat`` over one-element groups their elements; :func:`_pava_compiled`
    is ``isotonic_regression`` without its wrapper). ``order``: the tuples to fit, by offset — the stable
    order of x (``np.argsort(x, kind="stable")``, None sorts here), or of a subset of them (the
    cross-validation sorts once for all its folds; a sliding window keeps its order: ``DataSet.by_offset``).
    """
    if order is None:
        order = np.argsort(x, kind="stable")
    xs, ss, w = x[order], s[order], weights[order]
    # The groups' starts: flatnonzero, less its wrappers (and the count of them says whether all are apart: no
    # ndarray.all, a Python function around logical_and.reduce).
    starts = np.concatenate((_TRUE, xs[1:] - xs[:-1] > KNOT_RESOLUTION)).nonzero()[0]
    if len(starts) == len(xs):  # every offset distinct: each group is one tuple
        wsum, xu, su = w, w * xs / w, w * ss / w
    else:
        wsum = np.add.reduceat(w, starts)
        xu = np.add.reduceat(w * xs, starts) / wsum
        su = np.add.reduceat(w * ss, starts) / wsum
    if len(su) > PAVA_IN_PYTHON_UP_TO or "scipy.optimize" in sys.modules:
        return xu, _pava_compiled(su, wsum, increasing, scratch=True), wsum  # su is this call's own: overwritten
    fitted = pava(su.tolist(), wsum.tolist()) if increasing else pava(su[::-1].tolist(), wsum[::-1].tolist())[::-1]
    return xu, np.asarray(fitted, dtype=float), wsum


def _pava_compiled(y: FloatArray, w: FloatArray, increasing: bool, scratch: bool = False) -> FloatArray:
    """``scipy.optimize.isotonic_regression(y, weights=w, increasing=increasing).x``, w > 0: the same kernel.

    Its import (0.3 s) pays off on fits this large; the kernel is called as the public function calls it,
    without that function's checks and result object (two thirds of its time on a FORGET window's 455 points).
    ``scratch``: ``y`` is a contiguous float64 array the caller no longer needs, so an increasing fit is
    written over it (the kernel's input is a copy of it, bit for bit: the same figures) rather than copied.
    """
    kernel = _pava_kernel()
    if kernel is None:  # a SciPy that moved its kernel: the public function, the same figures
        from scipy.optimize import isotonic_regression

        public: FloatArray = isotonic_regression(y, weights=w, increasing=increasing).x
        return public
    step = 1 if increasing else -1
    values = y if scratch and increasing else np.array(y[::step], order="C", dtype=np.float64, copy=True)
    weights = np.array(w[::step], order="C", dtype=np.float64, copy=True)
    fitted: FloatArray = kernel(values, weights, _unset_blocks(len(y) + 1))[0]
    return fitted[::step]


_UNSET = np.full(512, -1, dtype=np.intp)


def _unset_blocks(n: int) -> IntArray:
    """``np.full(n, -1, dtype=np.intp)``, the kernel's block array, as a slice of a kept one copied (np.full is a
    Python function around ``empty`` and ``copyto``: a microsecond of a refit's ~50)."""
    global _UNSET
    unset = _UNSET  # read once: a thread that grew it meanwhile leaves this one its own, long enough
    if n > len(unset):
        unset = _UNSET = np.full(2 * n, -1, dtype=np.intp)
    return unset[:n].copy()


@functools.cache
def _pava_kernel() -> Callable[..., tuple[FloatArray, ...]] | None:
    """scipy's compiled PAVA kernel, looked up once (an import statement per refit costs a dictionary walk)."""
    try:
        from scipy.optimize._pava_pybind import pava as kernel
    except ImportError:
        return None
    return cast("Callable[..., tuple[FloatArray, ...]]", kernel)


def pava(y: list[float], w: list[float]) -> list[float]:
    """The weighted least-squares non-decreasing fit to ``y`` (weights ``w`` > 0), one pass.

    Busing's (2022) PAVA, the algorithm and the order of the floating-point
    operations of ``scipy.optimize.isotonic_regression`` (tested equal to
    1e-12; the decisions built on it are unchanged), in plain Python: the
    first fits of a run are small, and importing ``scipy.optimize`` alone
    took longer than a whole ``rp run -n 1`` (see :data:`PAVA_IN_PYTHON_UP_TO`).
    Blocks are pooled while the previous one is not below the current one
    (``>=``), so equal values share a block.
    """
    n = len(y)
    if n == 0:
        return []
    x, wb_all = list(y), list(w)  # block means and weights, written over the front as blocks form
    ends = [0] * (n + 1)  # ends[k + 1]: one past the last point of block k
    ends[1] = 1
    b, x_prev, w_prev = 0, x[0], wb_all[0]
    i = 1
    while i < n:
        b += 1
        xb, wb = x[i], wb_all[i]
        if x_prev >= xb:
            b -= 1
            sb = w_prev * x_prev + wb * xb
            wb += w_prev
            xb = sb / wb
            while i < n - 1 and xb >= x[i + 1]:  # the next points are below the pooled mean: take them in
                i += 1
                sb += wb_all[i] * x[i]
                wb += wb_all[i]
                xb = sb / wb
            while b > 0 and x[b - 1] >= xb:  # the earlier blocks are now above it: pool them too
                b -= 1
                sb += wb_all[b] * x[b]
                wb += wb_all[b]
                xb = sb / wb
        x[b] = x_prev = xb
        wb_all[b] = w_prev = wb
        ends[b + 1] = i + 1
        i += 1
    fitted = [0.0] * n
    for k in range(b + 1):
        fitted[ends[k] : ends[k + 1]] = [x[k]] * (ends[k + 1] - ends[k])
    return fitted


def _isotonic_knots(
    x: FloatArray,
    s: FloatArray,
    weights: FloatArray,
    initial_slope: float,
    order: IntArray | None = None,
) -> tuple[FloatArray, FloatArray, bool]:
    """The isotonic fit's knots (offsets ascending, signals) and its direction (True: increasing).

    The knots' signals are strictly monotone that way: blocks are more than :data:`KNOT_RESOLUTION` apart.
    ``order``: the stable order by offset of x and the root after it (None sorts).
    """
    xs = np.concatenate((x, _ROOT))
    ss = np.concatenate((s, _ROOT))
    w = _rooted_weights(weights)
    increasing = _increasing(float(np.dot(w * xs, ss)), initial_slope)
    return (*_block_knots(*isotonic_fit(xs, ss, w, increasing, order), increasing), increasing)


def _rooted_weights(weights: FloatArray) -> FloatArray:
    """``np.concatenate((weights, _ROOT_WEIGHT))``, the root's weight after the tuples', kept for the last weights
    that no one can write (an array of its own, read-only; its owner never makes it writable again): a
    calibration's FORGET weights are one such array for every refit once its window is full
    (``Calibration._weights``), so the shipped task's Case 2 refit concatenates them once. Only the last array is
    kept: two Case 2 FORGET mappings refitting in turn concatenate at each refit, as before."""
    global _ROOTED
    last, rooted = _ROOTED  # read once: a thread that replaced it meanwhile leaves this one a pair that matches
    if last is weights:
        return rooted
    rooted = np.concatenate((weights, _ROOT_WEIGHT))
    if weights.base is None and not weights.flags.writeable:
        rooted.flags.writeable = False
        _ROOTED = (weights, rooted)
    return rooted


def _increasing(trend: float, initial_slope: float) -> bool:
    """The isotonic fit's direction: the sign of Σw·x·s (the least-squares slope through the root's), else the
    initial slope's."""
    return trend > 0 if trend != 0 else initial_slope > 0


def _block_knots(xu: FloatArray, fitted: FloatArray, wu: FloatArray, increasing: bool) -> tuple[FloatArray, FloatArray]:
    """The knots of an isotonic fit (:func:`isotonic_fit`'s distinct offsets, fitted signals and weights, and the
    direction it was fitted in)."""
    # Blocks are runs of equal fitted values (within KNOT_RESOLUTION): one knot each, at the block's weighted mean
    # offset. The offsets are distinct, so the blocks' means are too. The fit is monotone that way, so each step
    # taken in that direction is its abs (a - b is -(b - a) bit for bit): one numpy call fewer.
    steps = fitted[1:] - fitted[:-1] if increasing else fitted[:-1] - fitted[1:]
    starts = np.concatenate((_TRUE, steps > KNOT_RESOLUTION)).nonzero()[0]
    xk = np.add.reduceat(wu * xu, starts) / np.add.reduceat(wu, starts)
    return xk, fitted[starts]


def _read_folds(
    knots: list[tuple[FloatArray, FloatArray]], held_s: FloatArray, bounds: list[int], initial_slope: float
) -> FloatArray:
    """The offsets read for the held-out signals of every fold on its isotonic knots, all at once.

    ``knots``: fold k's (signals strictly ascending, offsets); its held-out signals are
    ``held_s[bounds[k]:bounds[k + 1]]``. The knots of every fold are put one after the other and each
    signal's segment moved to its fold's: the same floats as reading fold by fold (the tests' reference,
    ``tests/fold_by_fold.py``), with a tenth of the numpy calls. A fold of fewer than two knots reads the
    initial line.
    """
    signals, offsets, segments, lasts, starts, start = [], [], [], [], [], 0
    initial_line = []
    for k, (ts, vs) in enumerate(knots):
        if len(ts) < 2:  # a stand-in, its readings replaced below
            initial_line.append(k)
            ts = vs = _TWO_KNOTS
        signals.append(ts)
        offsets.append(vs)
        segments.append(np.searchsorted(ts, held_s[bounds[k] : bounds[k + 1]], side="right"))
        lasts.append(len(ts) - 2)
        starts.append(start)
        start += len(ts)
    held_count = np.diff(bounds)
    i = np.minimum(np.maximum(np.concatenate(segments) - 1, 0), np.repeat(lasts, held_count))
    i += np.repeat(starts, held_count)
    after = i + 1
    ts, vs = np.concatenate(signals), np.concatenate(offsets)
    t0, v0 = ts[i], vs[i]
    read: FloatArray = v0 + (vs[after] - v0) * (held_s - t0) / (ts[after] - t0)
    for k in initial_line:
        read[bounds[k] : bounds[k + 1]] = held_s[bounds[k] : bounds[k + 1]] / initial_slope
    return read


def _isotonic_predicts_better(x: FloatArray, s: FloatArray, w: FloatArray, initial_slope: float) -> bool:
    """Cross-validation: does the isotonic fit predict held-out tuples' offsets better than the rational curve?

    Weighted absolute errors in x, each capped at twice the offsets' span (a
    guess beyond it, or past the rational curve's pole, is as wrong as any).
    Absolute, not squared: a held-out tuple on a flat stretch of the curve is
    far off in x for any fit, and squared it outvotes all others (with squares,
    noisy tuples of a sigmoid chose the rational curve in 6 of 10 draws of 60,
    five times worse against the true curve; absolutely, in none). Each tuple is held out alone below
    :data:`LEAVE_ONE_OUT` tuples; from there on tuple i is in fold i mod
    :data:`FOLDS`, so the work is at most FOLDS fits of each kind.

    The folds' curves are fitted at once (:func:`~rplang.engine.rational.fit_curves`, issue 20), whose floats
    differ from a fold's own :func:`~rplang.engine.rational.fit_curve` in their last bits; where the two
    errors lie within :meth:`_Folds.rational_error`'s margin the curves' error is summed again fold by fold,
    as before (the same floats as every version before), so the choice is the fold-by-fold fits' one
    wherever that margin holds. It is measured, not proven (see :meth:`_Folds.rational_error`).
    """
    held_out = _Folds(x, s, w, initial_slope)
    isotonic_error, (rational_error, margin) = held_out.isotonic_error(), held_out.rational_error()
    if abs(isotonic_error - rational_error) <= margin:
        rational_error = held_out.rational_error_fold_by_fold()
    return isotonic_error < rational_error


class _Folds:
    """The cross-validation's folds of tuples (x, s) weighted ``w``, and the held-out errors of each kind of fit.

    An error is Σ w·|x̂ − x| over every tuple, read on the fit of the fold that held it out, each capped at
    :attr:`cap` (a guess past the curve's pole: nan, also capped). Offsets in mm or deg.
    """

    __slots__ = ("cap", "count", "fold", "initial_slope", "s", "w", "x")

    def __init__(self, x: FloatArray, s: FloatArray, w: FloatArray, initial_slope: float) -> None:
        self.x, self.s, self.w, self.initial_slope = x, s, w, initial_slope
        n = len(x)
        self.count = n if n < LEAVE_ONE_OUT else FOLDS
        self.fold = np.arange(n) % self.count  # tuple i is in fold i mod count
        self.cap = 2.0 * float(np.max(np.abs(x))) + 1.0

    def isotonic_error(self) -> float:
        """The held-out error of the folds' isotonic fits (each fold's knots those of :func:`_isotonic_knots`)."""
        x, s, w, initial_slope, count = self.x, self.s, self.w, self.initial_slope, self.count
        # Sorted once: a fold's stable order by offset is the whole one's without the held-out tuples (ties keep
        # their order by index either way, the root last), so each fold's isotonic fit gets the very same arrays.
        xe, se, we = np.concatenate((x, _ROOT)), np.concatenate((s, _ROOT)), np.concatenate((w, _ROOT_WEIGHT))
        order = np.argsort(xe, kind="stable")
        fold_by_offset = np.append(self.fold, -1)[order]  # the root is in no fold
        trends = self._trends()
        # The folds' tuples one fold after the other (fold k: tuples k, k + count, …): each a contiguous slice,
        # which np.dot sums as the masked copies before (a strided view it would sum in another order).
        by_fold = np.argsort(self.fold, kind="stable")
        bounds = np.searchsorted(self.fold[by_fold], np.arange(count + 1)).tolist()
        xf, sf, wf = x[by_fold], s[by_fold], w[by_fold]
        knots = []
        for k in range(count):
            kept = order[fold_by_offset != k]
            increasing = _increasing(self._trend(k) if math.isnan(trends[k]) else trends[k], initial_slope)
            xk, sk = _block_knots(*isotonic_fit(xe, se, we, increasing, kept), increasing)
            step = 1 if increasing else -1  # the knots' signals are strictly monotone: by signal as is, or reversed
            knots.append((sk[::step], xk[::step]))
        missed = np.minimum(np.abs(_read_folds(knots, sf, bounds, initial_slope) - xf), self.cap)
        error = 0.0
        for k in range(count):  # fold by fold, in order: the sum's floats as before
            held = slice(bounds[k], bounds[k + 1])
            error += float(np.dot(wf[held], missed[held]))
        return error

    def _trends(self) -> FloatArray:
        """Each fold's Σw·x·s, whose sign is its isotonic fit's direction, at once; nan where its sign could be
        another than :func:`_isotonic_knots`' sum's (within the two sums' rounding bounds of 0: :meth:`_trend`)."""
        terms = self.w * self.x * self.s
        trends = float(np.sum(terms)) - np.bincount(self.fold, weights=terms, minlength=self.count)
        # Each sum is within γ·Σ|terms| of exact (γ = (n + 3)·2^-52 over-counts n terms and their products'
        # rounding): beyond 8γ·Σ|terms| both have the sign of the exact sum.
        sure = 8 * (len(terms) + 3) * 2.0**-52 * float(np.sum(np.abs(terms)))
        return np.where(np.abs(trends) > sure, trends, math.nan)

    def _trend(self, k: int) -> float:
        """Fold k's Σw·x·s as :func:`_isotonic_knots` sums it (the same floats)."""
        keep = self.fold != k
        xs, ss = np.concatenate((self.x[keep], _ROOT)), np.concatenate((self.s[keep], _ROOT))
        return float(np.dot(np.concatenate((self.w[keep], _ROOT_WEIGHT)) * xs, ss))

    def rational_error(self) -> tuple[float, float]:
        """(the held-out error of the folds' rational curves fitted at once (:func:`.rational.fit_curves`), the
        margin within which :meth:`rational_error_fold_by_fold` may differ from it).

        The margin is :data:`CLOSE` · cap · Σw · cap / min_k span_k (span_k: fold k's max|x|, over the folds with
        a curve). Why it scales so: with fold k's curve off by Δa = α·a and Δb = β, a held-out guess
        x̂ = s/(a − b·s) moves by x̂·(α·(1 + b·x̂) − β·x̂), and |b| ≤ 0.9/span_k, so a guess that counts (|x̂| below
        cap plus max|x|: beyond it both are capped) moves by up to ~cap · (cap/span_k) · (α + β·span_k) — a
        held-out tuple far outside its fold's offsets magnifies the curves' last bits by cap/span_k. With the
        property tests' bounds on fit_curves' rows (α ≤ 1e-12, β·span_k ≤ 1e-11·|b|·span_k + 1e-15) that is
        ~3e-11 of cap · cap/span_k a tuple, the sums' order adding ~n·2⁻⁵³ of cap · Σw: CLOSE (1e-9) is some
        thirty times above. Those bounds are measured, not proven (on 3,000 draws of a fold clustered within
        ±1e-6 and one tuple held out 10-300 away, the worst difference was 8.5e-8 of this margin; on ordinary
        data the factor is ~2). A fold with no curve reads the initial line both ways: it adds nothing.
        """
        x, s, w, fold = self.x, self.s, self.w, self.fold
        a, b, span = fit_curves(x, s, np.where(fold == np.arange(self.count)[:, None], 0.0, w))
        cap = self.cap
        margin = CLOSE * cap * float(np.sum(w)) * cap / float(np.min(span, where=~np.isnan(a), initial=cap))
        a, b = a[fold], b[fold]  # each tuple's fold's curve
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            guess = np.where(np.isnan(a), s / self.initial_slope, rational_inverse(a, b, s))
        return float(np.dot(w, self._missed(guess, x))), margin

    def rational_error_fold_by_fold(self) -> float:
        """:meth:`rational_error` with each fold's curve fitted on its own (:func:`.rational.fit_rational`)."""
        x, s, w, fold = self.x, self.s, self.w, self.fold
        error = 0.0
        for k in range(self.count):
            out = fold == k
            keep = ~out
            curve = fit_rational(x[keep], s[keep], w[keep])
            held_x, held_s = x[out], s[out]
            guess = rational_inverse(*curve, held_s) if curve is not None else held_s / self.initial_slope
            error += float(np.dot(w[out], self._missed(guess, held_x)))
        return error

    def _missed(self, guess: FloatArray, x: FloatArray) -> FloatArray:
        """|guess − x|, capped (nan, the pole: the cap)."""
        return np.where(np.isfinite(guess), np.minimum(np.abs(guess - x), self.cap), self.cap)


_ROOT = np.zeros(1)
_ROOT_WEIGHT = np.full(1, REFERENCE_WEIGHT)
_TRUE = np.ones(1, dtype=bool)
#: The last weights :func:`_rooted_weights` kept, and theirs with the root's.
_ROOTED: tuple[FloatArray | None, FloatArray] = (None, _ROOT_WEIGHT)
_TWO_KNOTS = np.array([0.0, 1.0])  # a stand-in for a fold of fewer knots (_read_folds)


def _segment(ts: FloatArray, t: float) -> int:
    """Index i of the segment [ts[i], ts[i+1]] used for t (outer segments extend)."""
    i = int(np.searchsorted(ts, t, side="right")) - 1
    return min(max(i, 0), len(ts) - 2)


def _slope_segment(ts: list[float], t: float, ties: bool) -> int:
    """:func:`_segment` on plain floats for a piecewise-constant reading (a slope); ``ties``: a ``t`` within a tie
    of a knot is on it.

    A slope jumps at a knot, so its segment must not hang on the knot's last bits. Signals are whole ADC counts,
    and a reading often lies on an isotonic knot: a block of tuples read at that count, whose weighted mean is
    the count in exact arithmetic and 17.000000000000004 or 17.0 as the sums were rounded (a batch refit's PAVA
    against the sliding fit's fsum; ``ESTIMATOR isotonic``, seed 2, execution 722 took the other segment and 2
    corrections became 4). On an exact tie ``bisect_right`` takes the right-hand segment; with ``ties`` so does a
    knot just above ``t``, within :data:`KNOT_TIE`·max(1, |t|) (2⁻³⁶: a block mean's rounding stays below
    n·2⁻⁵³ relative for n ≤ 10⁵ tuples) and at most KNOT_RESOLUTION / 4, so never two knots (they are
    > KNOT_RESOLUTION apart). A knot just below ``t`` is its left end already. A knot that is not the reading's
    own count lies that close to it by a chance of ~10⁻¹¹. Continuous readings (the inverse, f_est) keep
    ``bisect_right``'s segment: at a knot either segment gives the knot's value, to rounding.
    """
    i = bisect.bisect_right(ts, t)
    if ties and i < len(ts) and ts[i] - t <= min(KNOT_TIE * max(1.0, abs(t)), KNOT_RESOLUTION / 4):
        i += 1  # t is on knot i: bisect_right(ts, ts[i])
    return min(max(i - 1, 0), len(ts) - 2)


def _interp_list(t: float, ts: list[float], vs: list[float]) -> float:
    """:func:`_interp` on plain floats (the same segment: ``bisect_right`` is ``searchsorted(side="right")``), at
    least two knots; :func:`_lerp`'s line written out (the inverse's hot path: a call fewer)."""
    last = len(ts) - 2
    i = bisect.bisect_right(ts, t) - 1
    i = 0 if i < 0 else last if i > last else i
    t0, t1 = ts[i], ts[i + 1]
    return vs[i] if t1 - t0 <= 0 else vs[i] + (vs[i + 1] - vs[i]) * (t - t0) / (t1 - t0)


def _interp(t: float, ts: FloatArray, vs: FloatArray) -> float:
    """Piecewise-linear through (ts, vs), ts ascending, extended by the outer segments."""
    i = _segment(ts, t)
    return _lerp(t, float(ts[i]), float(ts[i + 1]), float(vs[i]), float(vs[i + 1]))


def _lerp(t: float, t0: float, t1: float, v0: float, v1: float) -> float:
    """The line through (t0, v0) and (t1, v1) at t; v0 if the segment is empty."""
    if t1 - t0 <= 0:
        return v0
    return v0 + (v1 - v0) * (t - t0) / (t1 - t0)


def _chord_slope(
    t0: float, t1: float, v0: float, v1: float, t_first: float, t_last: float, v_first: float, v_last: float,
    initial_slope: float,
) -> float:  # fmt: skip
    """dv/dt of the segment (t0, v0)–(t1, v1); where flat, the overall chord's; else 1/initial_slope."""
    local = (v1 - v0) / (t1 - t0) if t1 != t0 else math.nan
    if not math.isfinite(local) or abs(local) < KNOT_RESOLUTION:
        # A flat piece (noisy tuples at one offset) would make a step of zero: take the overall slope.
        local = (v_last - v_first) / (t_last - t_first) if t_last != t_first else math.nan
    if not math.isfinite(local) or abs(local) < KNOT_RESOLUTION:
        return 1.0 / initial_slope
    return local


def _signal_keys(s: FloatArray) -> FloatArray:
    """Signals on the :data:`KNOT_RESOLUTION` grid: equal keys are one knot of the linear estimate."""
    return np.asarray(np.round(s / KNOT_RESOLUTION) * KNOT_RESOLUTION, dtype=float)


def _monotone_cubic_root(c3: float, c2: float, c1: float, c0: float, width: float) -> float:
    """The t in [0, width] where ((c3·t + c2)·t + c1)·t + c0 = 0, the cubic monotone there.

    Newton from the chord's root, kept inside a shrinking bracket (bisection
    when a step would leave it): it converges in a few steps and cannot escape.
    """

    def p(t: float) -> float:
        return ((c3 * t + c2) * t + c1) * t + c0

    low, high, f_low = 0.0, width, c0
    f_high = p(width)
    if f_low == 0 or f_low * f_high > 0:  # at the knot, or (rounding) no sign change: the nearer end
        return 0.0 if abs(f_low) <= abs(f_high) else width
    t = width * f_low / (f_low - f_high)
    for _ in range(64):
        value = p(t)
        if value == 0:
            return t
        if (value > 0) == (f_low > 0):
            low, f_low = t, value
        else:
            high = t
        slope = (3 * c3 * t + 2 * c2) * t + c1
        step = t - value / slope if slope != 0 else math.nan
        if not low < step < high:
            step = (low + high) / 2
        if abs(step - t) <= 1e-13 * max(1.0, width):
            return step
        t = step
    return t


def _finite(value: float, fallback: float) -> float:
    return value if math.isfinite(value) else fallback
