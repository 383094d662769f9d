"""The rational prior of the ``hybrid`` estimator: s = a·x / (1 + b·x), fitted to a few tuples.

Why this shape: a sensor that measures distance by triangulation (the
GP2D12) gives a signal proportional to 1/d, and a shift x of the object
changes d linearly, so s(x) = k/(d₀ + x) − k/d₀ = a·x/(1 + b·x) exactly; with
b = 0 it is a straight line through the root. Two parameters are learnt from
two or three tuples, where an isotonic fit needs many; any other monotone
sensor is left to the data (the hybrid drops the prior when it predicts
worse, see :func:`prefers_isotonic`).

The fit is linearised least squares, s = a·x − b·(x·s), then a refitted for
the b found (the linearised a is biased by the noise in s). ``b`` is held to
|b| ≤ :data:`POLE_MARGIN` / max|x|, which keeps the pole 1 + b·x = 0 outside
the data and the curve monotone across it.

The linearised b is found in closed form (:func:`_linearised_b`), not by LAPACK's least squares as
before issue 20: the same b but for its last bits (within 1e-11 relative of ``lstsq``'s in a
property test), so the curve's knots — and a correction made from them — may differ from an
earlier version's in their last bits. The one other place the engine moves floats is the sliding isotonic
fit of Case 1 (:mod:`rplang.engine.sliding`).

The cross-validation's folds are fitted together (:func:`fit_curves`: one (folds, n) array per step of
the formulas above, a held-out tuple weighing 0), not one :func:`fit_curve` a fold: the same a and b but
for their last bits (another order of summation). Only the hybrid's choice reads them, and it is made
with a margin: where the two held-out errors are close, the curves' error is summed fold by fold with
:func:`fit_curve`, as before (:func:`~rplang.engine.changefn.hybrid_prefers_isotonic`). The margin is
measured, not proven: it holds while the rows' a and b stay within the property tests' bounds of
:func:`fit_curve`'s (below). No estimate's float moves.

A live refit on the curve does not sample it (issue 20, Rotation's refit): :class:`RationalKnots` holds
(a, b) and the :data:`GRID` offsets, and computes a knot's signal only when a question reads it — the
inverse's segment is found from the exact inverse x = s/(a − b·s), then checked against the knots
beside it. Every answer is the one the sampled knots gave, bit for bit: a knot's signal is the same
three IEEE operations as numpy's elementwise ``a * xk / (1.0 + b * xk)``, and the knots are strictly
monotone (|b·x| ≤ 0.9 on the grid, so adjacent knots differ by at least a·h/3.61, far beyond rounding),
so the local search ends on the segment ``bisect`` finds in the sorted knots.
"""

from __future__ import annotations

import bisect
import functools
import math

import numpy as np
import numpy.typing as npt

from rplang.engine.dataset import FloatArray

#: |b·x| stays below this over the tuples' offsets: the pole at x = -1/b stays clear of the data.
POLE_MARGIN = 0.9
#: The closed-form b holds while −x·s keeps more than this share of its squared weighted norm off x (with its
#: second projection, b then stays within a few ulps of exact); below it the columns are nearly parallel and
#: lstsq solves.
PARALLEL = 1e-12
#: The curve is handed to the estimate as this many knots over [-max|x|, max|x|] (one every 6 mm at ±240 mm).
GRID = 81


def fit_rational(x: FloatArray, s: FloatArray, w: FloatArray) -> tuple[float, float] | None:
    """(a, b) of s = a·x/(1 + b·x) by weighted least squares; None when the tuples give no slope (:func:`fit_curve`)."""
    curve = fit_curve(x, s, w)
    return None if curve is None else curve[:2]


def fit_curve(x: FloatArray, s: FloatArray, w: FloatArray) -> tuple[float, float, float] | None:
    """(a, b, max|x|) of s = a·x/(1 + b·x) by weighted least squares; None when the tuples give no slope.

    ``x`` in mm or deg, ``s`` relative to s_ref, ``w`` positive weights (one
    per tuple). With a single offset only the line (b = 0) is fitted.
    Every refit of the ``hybrid`` on the prior runs this: each product is formed once, in the order
    of the formulas above (the same floats as forming it where it is used).
    """
    wx = w * x
    through_root = float(np.dot(wx, x))
    if through_root <= 0:
        return None
    line = float(np.dot(wx, s)) / through_root
    a, b = line, 0.0
    low, high = float(np.minimum.reduce(x)), float(np.maximum.reduce(x))  # x.min()'s floats, less its wrapper
    span = max(high, -low)  # max|x|: the same float as np.max(np.abs(x))
    if len(x) >= 2 and high - low > 0:
        limit = POLE_MARGIN / span
        b_fit = min(max(_linearised_b(x, s, w, through_root), -limit), limit)
        d = x / (1.0 + b_fit * x)
        wd = w * d
        a_fit = float(np.dot(wd, s)) / float(np.dot(wd, d))
        if math.isfinite(a_fit) and a_fit != 0 and math.isfinite(b_fit):
            a, b = a_fit, b_fit
    if not math.isfinite(a) or a == 0:
        return None
    return a, b, span


def _linearised_b(x: FloatArray, s: FloatArray, w: FloatArray, through_root: float) -> float:
    """b of the weighted least squares s ≈ a·x − b·(x·s), by projection: the part of −x·s orthogonal to x.

    The closed form of the two-column problem (lstsq's SVD cost 60-90 µs a fit, this about a tenth): with
    ⟨u, v⟩ = Σ w·u·v, the column u = −x·s less its projection on x, v = u − (⟨u, x⟩/⟨x, x⟩)·x, gives
    b = ⟨v, s⟩/⟨v, v⟩. Projecting (not the normal equations' determinant), and projecting v once more (what
    the first projection's rounding left along x would otherwise be a relative error of about ε over v's
    share of u: 4e-10 of b at a share of 2e-7 with two tuples close together), keeps b within a few ulps
    of the exact least squares — as close as LAPACK's or closer (tested against exact rational arithmetic).
    Where the columns are nearly parallel (v's share of u below :data:`PARALLEL`, e.g. equal signals),
    LAPACK's least squares decides, as it did for every fit before. b differs from LAPACK's in its last
    bits, so the curve's floats (and a correction's digits) may too.
    """
    # Formed as −u, −v (x·s, not −x·s: one numpy call fewer): rounding is symmetric, so every product and sum
    # below is the exact negative of the one formed from u and v, and b — the same float — takes the sign back.
    u = x * s
    wu = w * u
    along = float(np.dot(wu, x)) / through_root
    v = u - along * x
    v -= (float(np.dot(w * v, x)) / through_root) * x  # twice is enough: what rounding left along x goes too
    wv = w * v
    orthogonal = float(np.dot(wv, v))
    if orthogonal > PARALLEL * float(np.dot(wu, u)):
        return -float(np.dot(wv, s)) / orthogonal
    root_w = np.sqrt(w)
    design = np.empty((len(x), 2))
    np.multiply(x, root_w, out=design[:, 0])
    np.multiply(-u, root_w, out=design[:, 1])
    (_, b), *_ = np.linalg.lstsq(design, s * root_w, rcond=None)
    return float(b)


def fit_curves(x: FloatArray, s: FloatArray, w: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(a, b, max|x|) of :func:`fit_curve` for each row of weights ``w`` (shape (folds, n), 0 where a tuple is out).

    The cross-validation's folds (issue 20: ten :func:`fit_curve` calls were ~40 % of a cross-validation's
    cost): the same formulas — the line through the root, b by the part of x·s orthogonal to x projected
    twice, a refitted for b, b held within the pole margin of the row's own max|x| — on (folds, n) arrays,
    a tuple that is out weighing exactly 0 (its products are 0: the sums are the row's tuples' alone).
    **Not bit-identical** to :func:`fit_curve`: numpy sums a row in another order than ``np.dot`` a vector,
    so a and b differ in their last bits (as accurate: the same projections; in property tests a within 1e-12
    relative, b within 1e-11 relative or 1e-15/max|x| absolute — a b near 0 has no relative bound: exactly
    linear tuples give b = 0 here and ±5e-19 there). Only a decision made with a margin may rest on them
    (:func:`~rplang.engine.changefn.hybrid_prefers_isotonic`, whose margin grows with the cap over a row's
    max|x|). A row the closed form does not take as :func:`fit_curve` does (fewer than two distinct offsets,
    no slope, columns nearly parallel: :data:`PARALLEL`) is handed to :func:`fit_curve` itself. ``(nan, nan)``
    for a row with no curve (where :func:`fit_curve` gives None); its max|x| is its tuples' all the same.
    """
    kept = w > 0
    wx = w * x
    through_root = wx @ x
    u = x * s
    wu = w * u
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # rows the closed form leaves out: nan
        along = (wu @ x) / through_root
        v = u - along[:, None] * x
        v -= ((w * v @ x) / through_root)[:, None] * x
        wv = w * v
        orthogonal = np.einsum("ij,ij->i", wv, v)
        b = -(wv @ s) / orthogonal
        low = np.where(kept, x, math.inf).min(axis=1)
        high = np.where(kept, x, -math.inf).max(axis=1)
        span = np.maximum(high, -low)
        limit = POLE_MARGIN / span
        b = np.minimum(np.maximum(b, -limit), limit)
        d = x / (1.0 + b[:, None] * x)
        wd = w * d
        a = (wd @ s) / np.einsum("ij,ij->i", wd, d)
    closed = (
        (through_root > 0)
        & (np.count_nonzero(kept, axis=1) >= 2)
        & (high - low > 0)
        & (orthogonal > PARALLEL * (wu @ u))
        & np.isfinite(a)
        & (a != 0)
        & np.isfinite(b)
    )
    for row in np.flatnonzero(~closed):  # as fit_curve decides it
        keep = kept[row]
        curve = fit_curve(x[keep], s[keep], w[row][keep])
        a[row], b[row] = (math.nan, math.nan) if curve is None else curve[:2]
    return a, b, span


def rational_knots(a: float, b: float, span: float) -> tuple[FloatArray, FloatArray]:
    """The curve sampled as :data:`GRID` knots over [-span, span] (x ascending, the root among them)."""
    xk = _grid(span)
    return xk, a * xk / (1.0 + b * xk)


@functools.lru_cache(maxsize=8)
def _grid(span: float) -> FloatArray:
    """The knots' offsets for ``span`` (read-only): S's largest |x| changes seldom, so refits reuse them."""
    xk = np.linspace(-span, span, GRID)
    xk.flags.writeable = False
    return xk


@functools.lru_cache(maxsize=8)
def _grid_list(span: float) -> tuple[float, ...]:
    """:func:`_grid`'s offsets as plain floats (the same floats: ``tolist`` converts exactly)."""
    return tuple(_grid(span).tolist())


#: :class:`RationalKnots` reads the curve's knots one by one while a and the grid's span lie in this band of
#: magnitudes (no product underflows or overflows: the knots are then provably strictly monotone) ...
SAFE_MAGNITUDE = (1e-100, 1e100)
#: ... and the pole stays this far off the grid (|b·x| ≤ POLE_MARGIN on it, a few ulps given).
SAFE_POLE = POLE_MARGIN * (1 + 1e-12)


class RationalKnots:
    """The :data:`GRID` knots of s = a·x/(1 + b·x) over [-span, span], each signal computed when read.

    The knots in the inverse's order (signals ascending) are ``signal(k)``, ``offset(k)`` for k in
    0…GRID−1; :meth:`segment` is ``bisect_right`` on those signals less one, clamped to a segment, as
    the sampled knots' inverse finds it. Made only where :meth:`applies` (else the knots are sampled).
    """

    __slots__ = ("_guess", "a", "b", "grid", "increasing", "span")

    def __init__(self, a: float, b: float, span: float) -> None:
        self.a, self.b, self.span = a, b, span
        self.grid = _grid_list(span)
        self.increasing = a > 0
        self._guess = (GRID - 1) / (2.0 * span)  # grid steps per unit of offset

    @staticmethod
    def applies(a: float, b: float, span: float) -> bool:
        """The knots are strictly monotone, so read one by one they answer as the sampled ones do."""
        low, high = SAFE_MAGNITUDE
        return low < abs(a) < high and low < span < high and abs(b) * span <= SAFE_POLE

    def offset(self, k: int) -> float:
        """The offset of the inverse's k-th knot."""
        return self.grid[k if self.increasing else GRID - 1 - k]

    def signal(self, k: int) -> float:
        """The signal of the inverse's k-th knot: numpy's ``a * xk / (1.0 + b * xk)`` at it, the same floats."""
        x = self.grid[k if self.increasing else GRID - 1 - k]
        return self.a * x / (1.0 + self.b * x)

    def segment(self, s: float) -> int:
        """i of the inverse's segment for signal s: the largest with signal(i) ≤ s, clamped to 0…GRID−2."""
        if s != s:  # nan: bisect_right runs off the end
            return GRID - 2
        a, b, grid = self.a, self.b, self.grid
        denominator = a - b * s
        place = (s / denominator + grid[-1]) * self._guess if denominator != 0 else math.inf  # the exact inverse's
        last = GRID - 2
        j = last if place >= last else (int(place) if place > 0 else 0)  # nan (inf - inf): 0, then searched
        i = j if self.increasing else last - j
        signal = self.signal
        while i > 0 and signal(i) > s:
            i -= 1
        while i < last and signal(i + 1) <= s:
            i += 1
        return i

    def forward_segment(self, x: float) -> int:
        """i of f_est's segment [grid[i], grid[i+1]] for offset x (``bisect_right`` on the grid, clamped)."""
        return min(max(bisect.bisect_right(self.grid, x) - 1, 0), GRID - 2)

    def at(self, x: float) -> float:
        """The curve's signal at the grid's offset x (as :meth:`signal`)."""
        return self.a * x / (1.0 + self.b * x)


def rational_inverse(a: float | FloatArray, b: float | FloatArray, s: npt.ArrayLike) -> FloatArray:
    """x = s / (a − b·s), the offsets of signals s on the curve (nan at the pole, inf near it), shaped as ``s``."""
    signal = np.asarray(s, dtype=float)
    denominator = a - b * signal
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # beyond float: inf, judged as nan
        return np.where(denominator == 0, math.nan, signal / np.where(denominator == 0, 1.0, denominator))
