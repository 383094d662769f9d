"""Estimates of an n-D change function f: R^n -> R^m, fitted to n-D data tuples (issue 17).

An n-D mapping's tuple is (x, s): the object's offset x over the n degrees
of freedom (mm or deg each) and the m relative signals s = s_act - s_ref (the
sensor expressions' units). As in :mod:`rplang.engine.changefn`, an estimate
is fitted once and evaluated by its methods: ``est.inverse(s)`` is the offset estimated for s, and
``est.jacobian(s)`` ds/dx near the offset that gives s (Broyden's initial
Jacobian, :mod:`rplang.engine.broyden`).

``local`` (the default, chosen by measurement: ``benchmarks/ndim.py``)
    A *local linear model*: the affine map s ≈ a + J·x fitted, by weighted
    least squares, to the :data:`NEIGHBOURS` tuples nearest the query in
    signal space (distances in SNRs, so every sensor counts by its noise),
    plus the root (0, 0) — by definition s is relative to s_ref — weighted
    as the :data:`REFERENCE_WEIGHT` readings s_ref is averaged from. J is
    pulled towards the initial Jacobian (INITIAL SLOPE k, or [k1, ...]: on the diagonal)
    by a ridge of :data:`PRIOR_WEIGHT` tuples, so with no tuple it *is* the
    initial line and with few it stays well posed. The inverse solves the
    local model in the least-squares sense, each signal weighted by 1/SNR
    (m > n sensor expressions: least squares, as the issue asks).
``rbf``
    Scattered-data interpolation of the inverse, x = g(s), by
    :class:`scipy.interpolate.RBFInterpolator` (thin-plate spline, a linear
    polynomial, so it extrapolates linearly outside the tuples' hull),
    smoothed so noise is averaged rather than interpolated; below
    ``m + 2`` tuples it is the local model. Its Jacobian is the local
    model's.

Both inverses are finite for every finite s; a clamp to RANGE is the
caller's (:class:`~rplang.engine.ndcalibration.NdCalibration`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from rplang.engine.changefn import REFERENCE_WEIGHT
from rplang.engine.dataset import FloatArray

#: Tuples (nearest in signal space) the local linear model is fitted to.
NEIGHBOURS = 24
#: The initial Jacobian counts as this many tuples at unit offset (a ridge towards it).
PRIOR_WEIGHT = 1.0
#: RBF smoothing per tuple, in (SNR-scaled) signal units squared: noise averaged, not interpolated.
RBF_SMOOTHING = 1.0
#: Singular values below this share of the largest count as zero when a local model is solved.
RCOND = 1e-9


def initial_jacobian(m: int, n: int, slopes: npt.ArrayLike) -> FloatArray:
    """INITIAL SLOPE as an m×n Jacobian: k (or k_j, one per dimension) on the diagonal — signal j sees
    dimension j — and 0 elsewhere."""
    diagonal = np.broadcast_to(np.asarray(slopes, dtype=float), (n,))
    jacobian: FloatArray = np.eye(m, n) * diagonal
    return jacobian


class LocalLinearEstimate:
    """f_est of an n-D mapping by a local linear model (see the module docstring).

    ``x``: (N, n) offsets (mm or deg); ``s``: (N, m) relative signals; ``snr``: (m,)
    signal units; ``prior``: the (m, n) initial Jacobian; ``weights``: (N,) or None.
    """

    kind = "local"

    def __init__(
        self,
        x: npt.ArrayLike,
        s: npt.ArrayLike,
        snr: npt.ArrayLike,
        prior: npt.ArrayLike,
        weights: npt.ArrayLike | None = None,
    ) -> None:
        self.prior = np.asarray(prior, dtype=float)
        m, n = self.prior.shape
        self.x = np.asarray(x, dtype=float).reshape(-1, n)
        self.s = np.asarray(s, dtype=float).reshape(-1, m)
        self.snr = np.asarray(snr, dtype=float).reshape(m)
        if len(self.x) != len(self.s) or not (np.isfinite(self.x).all() and np.isfinite(self.s).all()):
            raise ValueError("tuples must be finite pairs (x, s) of the mapping's shapes")
        if not (self.snr > 0).all() or not np.isfinite(self.prior).all():
            raise ValueError("the SNRs must be positive and the initial Jacobian finite")
        self.w = np.ones(len(self.x)) if weights is None else np.asarray(weights, dtype=float).reshape(-1)
        if self.w.shape != (len(self.x),) or not (self.w > 0).all():
            raise ValueError("weights must be positive, one per tuple")
        self._fit()

    def _fit(self) -> None:
        """What a subclass fits once (the local model is fitted per query)."""

    @property
    def shape(self) -> tuple[int, int]:
        """(m, n): signals by dimensions."""
        m, n = self.prior.shape
        return m, n

    def model(self, s: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
        """The local affine model (a, J) near the signal ``s``: s ≈ a + J·x there."""
        m, n = self.shape
        query = np.asarray(s, dtype=float).reshape(m) / self.snr
        x, sig, w = self.x, self.s, self.w
        if len(x) > NEIGHBOURS:
            distance = np.linalg.norm(sig / self.snr - query, axis=1)
            nearest = np.argpartition(distance, NEIGHBOURS)[:NEIGHBOURS]
            x, sig, w = x[nearest], sig[nearest], w[nearest]
        x = np.vstack([x, np.zeros((1, n))])  # the root, as s_ref's readings
        sig = np.vstack([sig, np.zeros((1, m))])
        w = np.append(w, REFERENCE_WEIGHT)
        design = np.hstack([np.ones((len(x), 1)), x])  # [1, x]: the intercept a and the Jacobian J
        ridge = PRIOR_WEIGHT * np.diag([0.0, *np.ones(n)])
        theta0 = np.vstack([np.zeros((1, m)), self.prior.T])
        lhs = design.T @ (w[:, None] * design) + ridge
        rhs = design.T @ (w[:, None] * sig) + ridge @ theta0
        theta = np.linalg.lstsq(lhs, rhs, rcond=RCOND)[0]
        return theta[0], theta[1:].T

    def jacobian(self, s: npt.ArrayLike) -> FloatArray:
        """ds/dx (m×n, signal units per mm or deg) near the offset that gives ``s``."""
        return self.model(s)[1]

    def inverse(self, s: npt.ArrayLike) -> FloatArray:
        """x_est (n,) for the relative signal ``s`` (m,): the local model solved, signals weighted by 1/SNR."""
        signal = np.asarray(s, dtype=float).reshape(self.shape[0])
        a, jac = self.model(signal)
        return solve(jac, signal - a, self.snr)


class RbfEstimate(LocalLinearEstimate):
    """f_est of an n-D mapping whose inverse is an RBF interpolant of x over s (see the module docstring)."""

    kind = "rbf"

    def _fit(self) -> None:
        m, n = self.shape
        self._rbf: Any = None
        if len(self.x) >= m + 2:
            from scipy.interpolate import RBFInterpolator  # only an rbf mapping pays the import

            points = np.vstack([self.s / self.snr, np.zeros((1, m))])
            values = np.vstack([self.x, np.zeros((1, n))])
            smoothing = np.append(RBF_SMOOTHING / self.w, RBF_SMOOTHING / REFERENCE_WEIGHT)
            try:
                self._rbf = RBFInterpolator(points, values, kernel="thin_plate_spline", degree=1, smoothing=smoothing)
            except (np.linalg.LinAlgError, ValueError):  # tuples on one line or plane: the local model serves
                self._rbf = None

    def inverse(self, s: npt.ArrayLike) -> FloatArray:
        if self._rbf is None:
            return super().inverse(s)
        query = np.asarray(s, dtype=float).reshape(1, self.shape[0]) / self.snr
        result = np.asarray(self._rbf(query), dtype=float).reshape(self.shape[1])
        return result if np.isfinite(result).all() else super().inverse(s)


ND_ESTIMATES: dict[str, type[LocalLinearEstimate]] = {"local": LocalLinearEstimate, "rbf": RbfEstimate}


def fit_nd(
    kind: str,
    x: npt.ArrayLike,
    s: npt.ArrayLike,
    snr: npt.ArrayLike,
    prior: npt.ArrayLike,
    weights: npt.ArrayLike | None = None,
) -> LocalLinearEstimate:
    """Fit the n-D estimator ``kind`` (``local`` or ``rbf``; the 1-D default name means ``local``)."""
    return ND_ESTIMATES.get(kind, LocalLinearEstimate)(x, s, snr, prior, weights)


def solve(jacobian: npt.ArrayLike, signal: npt.ArrayLike, snr: npt.ArrayLike) -> FloatArray:
    """The x (n,) with J·x ≈ signal, each signal row weighted by 1/SNR (least squares; minimum norm if singular)."""
    jac, sig, scale = (np.asarray(v, dtype=float) for v in (jacobian, signal, snr))
    x: FloatArray = np.linalg.lstsq(jac / scale[:, None], sig / scale, rcond=RCOND)[0]
    return np.where(np.isfinite(x), x, 0.0)
