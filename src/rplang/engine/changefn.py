"""Estimates f_est of the change function, fitted to the data set S.

An estimate is fitted once from tuples (x, s) — x the object's offset from
the reference (mm or deg), s the signal relative to s_ref — and evaluated by
calling it: ``est(x)`` gives s, ``est.inverse(s)`` gives x.

:class:`LinearEstimate` is the paper's own: linear interpolation over all
tuples, with the change function's one known point, the root (0, 0),
always included. Tuples with equal signals are averaged, so the inverse is a
function of s even for noisy, non-monotone data. Outside the data the outer
segment's slope extends the estimate; with no tuples it is the initial line
s = k·x (the paper starts from the bisecting line, k = 1).
"""

from __future__ import annotations

from bisect import bisect_right
from collections.abc import Iterable


class LinearEstimate:
    """Piecewise-linear f_est through (0, 0) and the tuples; its inverse by interpolation in s."""

    def __init__(self, tuples: Iterable[tuple[float, float]], initial_slope: float = 1.0) -> None:
        if initial_slope == 0:
            raise ValueError("initial_slope must be non-zero")
        self.initial_slope = initial_slope
        by_signal: dict[float, list[float]] = {0.0: [0.0]}
        for x, s in tuples:
            # Signals closer than 1e-9 count as equal: a knot spacing near zero would
            # make the inverse's slope overflow.
            by_signal.setdefault(round(float(s), 9) + 0.0, []).append(float(x))
        self._s = sorted(by_signal)
        self._x = [sum(by_signal[s]) / len(by_signal[s]) for s in self._s]
        order = sorted(range(len(self._s)), key=lambda i: self._x[i])
        self._fx = [self._x[i] for i in order]
        self._fs = [self._s[i] for i in order]

    @property
    def size(self) -> int:
        """Number of knots, the root included."""
        return len(self._s)

    def __call__(self, x: float) -> float:
        """f_est(x): the signal expected at offset x."""
        if len(self._fx) < 2:
            return self.initial_slope * x
        return _interp(x, self._fx, self._fs)

    def inverse(self, s: float) -> float:
        """f_est⁻¹(s): the offset estimated for signal s."""
        if len(self._s) < 2:
            return s / self.initial_slope
        return _interp(s, self._s, self._x)

    def slope_at(self, s: float) -> float:
        """dx/ds of the inverse at signal s (used when a secant step is degenerate)."""
        if len(self._s) < 2:
            return 1.0 / self.initial_slope
        i = min(max(bisect_right(self._s, s) - 1, 0), len(self._s) - 2)
        ds = self._s[i + 1] - self._s[i]
        return (self._x[i + 1] - self._x[i]) / ds


def _interp(t: float, ts: list[float], vs: list[float]) -> float:
    """Linear interpolation with linear extrapolation by the outer segments; ts ascending."""
    n = len(ts)
    i = bisect_right(ts, t) - 1
    i = min(max(i, 0), n - 2)
    t0, t1 = ts[i], ts[i + 1]
    if t1 == t0:
        return vs[i]
    return vs[i] + (vs[i + 1] - vs[i]) * (t - t0) / (t1 - t0)
