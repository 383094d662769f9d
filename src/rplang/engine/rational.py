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
earlier version's in their last bits. Nothing else in the engine moves floats.
"""

from __future__ import annotations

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
    """(a, b) of s = a·x/(1 + b·x) by weighted least squares; None when the tuples give no slope.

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
    low, high = float(x.min()), float(x.max())
    if len(x) >= 2 and high - low > 0:
        limit = POLE_MARGIN / max(high, -low)  # max|x|
        b_fit = min(max(_linearised_b(x, s, w, wx, through_root), -limit), limit)
        d = x / (1.0 + b_fit * x)
        wd = w * d
        a_fit = float(np.dot(wd, s)) / float(np.dot(wd, d))
        if math.isfinite(a_fit) and a_fit != 0 and math.isfinite(b_fit):
            a, b = a_fit, b_fit
    if not math.isfinite(a) or a == 0:
        return None
    return a, b


def _linearised_b(x: FloatArray, s: FloatArray, w: FloatArray, wx: FloatArray, through_root: float) -> float:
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
    u = -x * s
    wu = w * u
    along = float(np.dot(wu, x)) / through_root
    v = u - along * x
    v -= (float(np.dot(w * v, x)) / through_root) * x  # twice is enough: what rounding left along x goes too
    wv = w * v
    orthogonal = float(np.dot(wv, v))
    if orthogonal > PARALLEL * float(np.dot(wu, u)):
        return float(np.dot(wv, s)) / orthogonal
    root_w = np.sqrt(w)
    design = np.empty((len(x), 2))
    np.multiply(x, root_w, out=design[:, 0])
    np.multiply(u, root_w, out=design[:, 1])
    (_, b), *_ = np.linalg.lstsq(design, s * root_w, rcond=None)
    return float(b)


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


def rational_inverse(a: float, b: float, s: npt.ArrayLike) -> FloatArray:
    """x = s / (a − b·s), the offsets of signals s on the curve (nan at the pole, inf near it), shaped as ``s``."""
    signal = np.asarray(s, dtype=float)
    denominator = a - b * signal
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # beyond float: inf, judged as nan
        return np.where(denominator == 0, math.nan, signal / np.where(denominator == 0, 1.0, denominator))
