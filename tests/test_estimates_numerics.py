"""The estimates' numerics: isotonic against scikit-learn, PAVA against scipy, pchip's round trip, linear."""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fold_by_fold import read_on_knots
from rplang.engine.calibration import Calibration
from rplang.engine.changefn import (
    KNOT_RESOLUTION,
    PAVA_IN_PYTHON_UP_TO,
    REFERENCE_WEIGHT,
    _isotonic_knots,
    _pava_compiled,
    fit,
    isotonic_fit,
    pava,
)
from rplang.engine.spec import LinearCombination, MappingSpec

with warnings.catch_warnings():  # scikit-learn's own imports may warn; none of that is under test
    warnings.simplefilter("ignore")
    from sklearn.isotonic import IsotonicRegression


def _rational_case(
    seed: int, n: int, grid_mm: float, one_sided: bool, sigma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Noisy tuples of a GP2D12-like 1/distance curve, FORGET's weights: (x, s, w, ⟨x, x⟩ weighted)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0 if one_sided else -240, 240, n)
    if grid_mm:
        x = np.round(x / grid_mm) * grid_mm
    s = 60000 / (360 + x) - 60000 / 360 + rng.normal(0, sigma, n)
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float)
    return x, s, w, float(np.dot(w * x, x))


#: _rational_case's arguments for the tests against exact arithmetic: a few tuples close together, or many.
_RATIONAL_CASES = (
    st.integers(0, 2**32 - 1),
    st.sampled_from((2, 3, 4, 6, 10, 50)),
    st.sampled_from((0.0, 20.0)),
    st.booleans(),
    st.sampled_from((0.1, 4.0, 40.0)),
)


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 200),
    st.sampled_from((1.0, 1e-6, 1e6)),
    st.booleans(),
    st.booleans(),
)
def test_pava_matches_scipy_to_1e12(seed: int, n: int, scale: float, ties: bool, unit_weights: bool) -> None:
    """Our plain-Python PAVA (which spares a run scipy.optimize's import) gives scipy's fit, rounding included."""
    from scipy.optimize import isotonic_regression

    rng = np.random.default_rng(seed)
    y = (rng.normal(0, 1, n) + rng.normal(0, 0.05) * np.arange(n)) * scale
    if ties:  # equal values must share a block, as scipy's >= pools them
        y = np.round(y / scale, 1) * scale
    w = np.ones(n) if unit_weights else rng.uniform(0.05, 10.0, n)
    ours = np.array(pava(y.tolist(), w.tolist()))
    theirs = isotonic_regression(y, weights=w).x
    assert np.max(np.abs(ours - theirs)) <= 1e-12 * scale
    assert (np.diff(ours) >= 0).all()


def test_isotonic_fit_gives_the_same_figures_in_python_and_in_scipy() -> None:
    """Small fits run our PAVA, large ones scipy's: a fit straddling the threshold must not notice."""
    rng = np.random.default_rng(7)
    for n in (PAVA_IN_PYTHON_UP_TO, PAVA_IN_PYTHON_UP_TO + 1):
        x, s, w = rng.uniform(-240, 240, n), rng.normal(0, 8, n), rng.uniform(0.1, 2, n)
        for increasing in (True, False):
            _, fitted, _ = isotonic_fit(x, s, w, increasing)  # by ascending offset
            y, wy = s[np.argsort(x)], w[np.argsort(x)]  # offsets are distinct: nothing pooled
            expected = pava(y.tolist(), wy.tolist()) if increasing else pava(y[::-1].tolist(), wy[::-1].tolist())[::-1]
            np.testing.assert_allclose(fitted, expected, rtol=0, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 1200), st.booleans(), st.booleans())
def test_the_compiled_kernel_written_over_its_input_is_scipys_public_fit_bit_for_bit(
    seed: int, n: int, increasing: bool, ties: bool
) -> None:
    """``_pava_compiled`` (scratch: over its input; the kept block array copied) is scipy's isotonic_regression."""
    from scipy.optimize import isotonic_regression

    rng = np.random.default_rng(seed)
    y = np.round(rng.normal(0, 8, n)) if ties else rng.normal(0, 8, n)
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float)
    expected = isotonic_regression(y, weights=w, increasing=increasing).x
    for scratch in (False, True):
        assert _pava_compiled(y.copy(), w, increasing, scratch=scratch).tobytes() == expected.tobytes()
    given = y.tobytes()
    _pava_compiled(y, w, increasing)  # not scratch: the caller's signals are left as they were
    assert y.tobytes() == given


def _isotonic_knots_as_written_before(
    x: np.ndarray, s: np.ndarray, w: np.ndarray, initial_slope: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """The isotonic knots as ``_isotonic_knots`` computed them before its trims (the root's weight concatenated at
    every fit, ``ndarray.all`` for all offsets apart, the fitted steps' ``abs``): the reference they keep."""
    xs, ss, ws = np.concatenate((x, [0.0])), np.concatenate((s, [0.0])), np.concatenate((w, [REFERENCE_WEIGHT]))
    trend = float(np.dot(ws * xs, ss))
    increasing = trend > 0 if trend != 0 else initial_slope > 0
    order = np.argsort(xs, kind="stable")
    xo, so, wo = xs[order], ss[order], ws[order]
    apart = xo[1:] - xo[:-1] > KNOT_RESOLUTION
    if apart.all():
        wu, xu, su = wo, wo * xo / wo, wo * so / wo
    else:
        starts = np.flatnonzero(np.concatenate(([True], apart)))
        wu = np.add.reduceat(wo, starts)
        xu, su = np.add.reduceat(wo * xo, starts) / wu, np.add.reduceat(wo * so, starts) / wu
    if len(su) > PAVA_IN_PYTHON_UP_TO or "scipy.optimize" in sys.modules:
        fitted = _pava_compiled(su, wu, increasing)
    else:
        fitted = np.array(
            pava(su.tolist(), wu.tolist()) if increasing else pava(su[::-1].tolist(), wu[::-1].tolist())[::-1]
        )
    starts = np.flatnonzero(np.concatenate(([True], np.abs(fitted[1:] - fitted[:-1]) > KNOT_RESOLUTION)))
    return np.add.reduceat(wu * xu, starts) / np.add.reduceat(wu, starts), fitted[starts], increasing


@settings(max_examples=150, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 600),
    st.sampled_from((0.0, 1.0, 20.0)),
    st.sampled_from((1.0, -1.0)),
    st.booleans(),
)
def test_the_isotonic_knots_are_as_before_their_trims_bit_for_bit(
    seed: int, n: int, grid: float, slope: float, forget: bool
) -> None:
    """A Case 2 refit's knots (FORGET's read-only weights kept with the root's, no ``all``, no ``abs``) are the
    knots as written before, bit for bit: tied offsets or none, either direction, the weights kept or not."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-10, 10, n)
    if grid:
        x = np.round(x / grid * 4) * grid / 4
    s = np.round(slope * 3 * x + rng.normal(0, 4, n))  # whole counts, as Rotation's Sensor1 - Sensor2
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float) if forget else np.ones(n)
    w.flags.writeable = not forget  # FORGET's are read-only (kept with the root's); a writable array never is
    expected = _isotonic_knots_as_written_before(x, s, w, 1.0)
    for _ in range(2):  # the second time, read-only weights are the kept ones
        xk, sk, increasing = _isotonic_knots(x, s, w, 1.0)
        assert increasing == expected[2]
        assert xk.tobytes() == expected[0].tobytes() and sk.tobytes() == expected[1].tobytes()
    if not forget:
        w[:] = rng.uniform(0.1, 2.0, n)  # written in place: not a kept array, so the fit sees the new weights
        expected = _isotonic_knots_as_written_before(x, s, w, 1.0)
        assert _isotonic_knots(x, s, w, 1.0)[0].tobytes() == expected[0].tobytes()


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 60),
    st.booleans(),
    st.sampled_from((20.0, 5.0, 0.0)),
)
def test_isotonic_matches_scikit_learn_on_weighted_data_with_tied_offsets(
    seed: int, n: int, increasing: bool, grid_mm: float
) -> None:
    """Offsets on a grid tie (as the paper task's 20 mm probes do); sklearn pools ties before PAVA, so must we."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-240, 240, n)
    if grid_mm:
        x = np.round(x / grid_mm) * grid_mm
    s = -0.27 * x + rng.normal(0, 8, n)
    w = rng.uniform(0.05, 3.0, n)
    xu, fitted, wu = isotonic_fit(x, s, w, increasing)
    reference = IsotonicRegression(increasing=increasing, out_of_bounds="clip").fit(x, s, sample_weight=w)
    assert np.all(np.diff(xu) > 0)
    assert np.allclose(wu.sum(), w.sum(), rtol=1e-12)
    np.testing.assert_allclose(fitted, reference.predict(xu), rtol=0, atol=1e-9)


# ---- pchip: the inverse of its own forward curve ---------------------------------------

#: The GP2D12 data sheet table (d in cm, V in volts), read through a 10-bit ADC at 5 V.
GP2D12_TABLE = ((10, 2.45), (15, 1.76), (20, 1.38), (30, 0.974), (40, 0.76), (50, 0.63), (60, 0.54), (70, 0.47),
                (80, 0.425))  # fmt: skip
VOLTS_PER_COUNT = 5.0 / 1023


def gp2d12_tuples(reference_cm: float = 45.0) -> tuple[np.ndarray, np.ndarray]:
    """The table as data tuples: offsets (mm) from the reference distance, signals (counts) relative to it."""
    d = np.array([p[0] for p in GP2D12_TABLE], dtype=float)
    v = np.array([p[1] for p in GP2D12_TABLE])
    v_ref = float(np.interp(reference_cm, d, v))
    return (d - reference_cm) * 10.0, (v - v_ref) / VOLTS_PER_COUNT


def test_pchip_round_trip_is_within_half_a_count_on_the_gp2d12_table() -> None:
    x, s = gp2d12_tuples()
    est = fit("pchip", x, s)
    signals = np.linspace(s.min() - 40, s.max() + 40, 4001)
    round_trip = np.array([est(est.inverse(float(v))) for v in signals]) - signals
    assert np.max(np.abs(round_trip)) <= 0.5
    offsets = np.linspace(x.min(), x.max(), 1001)
    back = np.array([est.inverse(est(float(v))) for v in offsets]) - offsets
    assert np.max(np.abs(back)) <= 1e-6  # mm: the forward is strictly monotone, so its inverse is exact


@settings(max_examples=100, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 80), st.sampled_from((0.0, 2.0, 8.0)))
def test_pchip_round_trip_holds_on_noisy_gp2d12_data(seed: int, n: int, sigma_counts: float) -> None:
    rng = np.random.default_rng(seed)
    x_table, s_table = gp2d12_tuples()
    x = rng.uniform(x_table.min(), x_table.max(), n)
    s = (
        np.interp(x, x_table, s_table) + rng.normal(0, sigma_counts, n)
        if sigma_counts
        else np.interp(x, x_table, s_table)
    )
    est = fit("pchip", x, s)
    signals = np.linspace(est.knots_s.min() - 20, est.knots_s.max() + 20, 301)
    assert max(abs(est(est.inverse(float(v))) - float(v)) for v in signals) <= 0.5
    assert all(math.isfinite(est.inverse_slope(float(v))) and est.inverse_slope(float(v)) != 0 for v in signals)


# ---- the paper's linear estimate, kept incrementally -----------------------------------


class BatchLinear:
    """The linear estimate as it was before it became incremental (commit 26bd974), refitted from all of S.

    Frozen here as the yardstick: the incremental estimate must agree with it.
    """

    def __init__(self, x: np.ndarray, s: np.ndarray) -> None:
        s_all = np.append(np.round(s / 1e-9) * 1e-9, 0.0)
        x_all = np.append(x, 0.0)
        w_all = np.ones(len(x_all))
        keys, where = np.unique(s_all, return_inverse=True)
        xk = np.bincount(where, weights=w_all * x_all) / np.bincount(where, weights=w_all)
        order = np.argsort(xk, kind="stable")
        self.xk, self.sk = xk[order], keys[order]
        back = np.argsort(self.sk, kind="stable")
        self.inv_s, self.inv_x = self.sk[back], self.xk[back]

    def inverse(self, s: float) -> float:
        return self._interp(s, self.inv_s, self.inv_x)

    def __call__(self, x: float) -> float:
        xk, sk = self.xk, self.sk
        if np.any(np.diff(xk) <= 1e-9):
            keys, where = np.unique(np.round(xk / 1e-9) * 1e-9, return_inverse=True)
            sk, xk = np.bincount(where, weights=sk) / np.bincount(where), keys
            if len(xk) < 2:
                return x  # the initial line, slope 1
        return self._interp(x, xk, sk)

    @staticmethod
    def _interp(t: float, ts: np.ndarray, vs: np.ndarray) -> float:
        i = min(max(int(np.searchsorted(ts, t, side="right")) - 1, 0), len(ts) - 2)
        t0, t1, v0, v1 = float(ts[i]), float(ts[i + 1]), float(vs[i]), float(vs[i + 1])
        return v0 if t1 - t0 <= 0 else v0 + (v1 - v0) * (t - t0) / (t1 - t0)


def random_tuples(rng: np.random.Generator, n: int, quantised: bool) -> tuple[np.ndarray, np.ndarray]:
    """GP2D12-like tuples: offsets anywhere or on a 20 mm grid, signals raw or in whole ADC counts."""
    x = rng.uniform(-240, 240, n)
    s = -0.27 * x + rng.normal(0, 2, n)
    if quantised:
        x, s = np.round(x / 20) * 20, np.round(s) - 0.3  # counts relative to a mean-of-readings s_ref
    return x, s


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 3000), st.booleans())
def test_the_incremental_linear_estimate_is_the_batch_one(seed: int, n: int, quantised: bool) -> None:
    rng = np.random.default_rng(seed)
    x, s = random_tuples(rng, n, quantised)
    incremental = fit("linear", x[:1], s[:1])
    cut = [*sorted(rng.integers(1, n + 1, 3).tolist()), n]
    done = 1
    for end in cut:  # several extensions, one tuple or many at a time
        for i in range(done, min(end, done + 5)):
            incremental.extend(x[i : i + 1], s[i : i + 1])
        incremental.extend(x[min(end, done + 5) : end], s[min(end, done + 5) : end])
        done = max(done, end)
        batch = BatchLinear(x[:done], s[:done])
        signals = np.concatenate((rng.uniform(-120, 120, 200), s[:done][:50], [-1e4, 1e4]))
        assert [incremental.inverse(float(v)) for v in signals] == [batch.inverse(float(v)) for v in signals]
        offsets = np.concatenate((rng.uniform(-300, 300, 50), x[:done][:20]))
        assert [incremental(float(v)) for v in offsets] == [batch(float(v)) for v in offsets]
        assert incremental.count == done


def test_an_incremental_fit_crosses_chunk_splits_in_order() -> None:
    """Enough distinct signals to split the sorted groups many times, inserted in every order."""
    rng = np.random.default_rng(7)
    x, s = random_tuples(rng, 20_000, quantised=False)
    for order in (np.argsort(s), np.argsort(-s), rng.permutation(len(s))):
        est = fit("linear", [], [])
        est.extend(x[order], s[order])
        batch = BatchLinear(x[order], s[order])
        keys = np.sort(np.append(s, 0.0))
        probes = np.concatenate((keys, (keys[1:] + keys[:-1]) / 2))
        assert all(est.inverse(float(v)) == batch.inverse(float(v)) for v in probes[::7])
        whole = fit("linear", x[order], s[order])  # built at once, in many chunks
        assert all(whole.inverse(float(v)) == batch.inverse(float(v)) for v in probes[::7])
        for mid in probes[len(keys) :: 997]:  # between two knots: the slope is that segment's chord
            i = int(np.searchsorted(batch.inv_s, mid)) - 1
            chord = (batch.inv_x[i + 1] - batch.inv_x[i]) / (batch.inv_s[i + 1] - batch.inv_s[i])
            assert est.inverse_slope(float(mid)) == pytest.approx(chord, rel=1e-12)


def linear_spec() -> MappingSpec:
    """A Case 1 mapping with the paper's estimator (so no WINDOW, AGE or FORGET: all of S is fitted)."""
    return MappingSpec(
        name="M", position="p", kind="TRANSLATION", axis="X", sensors=LinearCombination((("S1", 1.0),)),
        snr=5.0, modifies=False, range=(-240.0, 240.0), estimator="linear",
    )  # fmt: skip


def test_a_calibration_extends_its_linear_estimate_and_refits_after_a_clear() -> None:
    spec = linear_spec()
    cal = Calibration(spec)
    rng = np.random.default_rng(3)
    x, s = random_tuples(rng, 400, quantised=True)
    first = None
    for i in range(len(x)):
        cal.add(float(x[i]), float(s[i]), float(i), "update")
        first = first or cal.estimate
        assert cal.estimate is first  # extended in place, never refitted
        assert cal.estimate.inverse(-20.0) == BatchLinear(x[: i + 1], s[: i + 1]).inverse(-20.0)
    cal.data.clear()
    cal.add(10.0, -3.0, 0.0, "update")
    assert cal.estimate is not first and cal.estimate.count == 1
    assert cal.estimate.inverse(-3.0) == pytest.approx(10.0)


@pytest.mark.parametrize("quantised", [False, True])
def test_the_incremental_forward_curve_is_the_batch_one_after_every_tuple(quantised: bool) -> None:
    """f_est(x) kept by offset while tuples join groups (REFERENCE TRACK reads it at every update)."""
    rng = np.random.default_rng(11)
    x, s = random_tuples(rng, 1500, quantised)
    est = fit("linear", x[:1], s[:1])
    tied = False
    for i in range(1, len(x)):
        est.extend(x[i : i + 1], s[i : i + 1])
        batch = BatchLinear(x[: i + 1], s[: i + 1])
        tied = tied or bool(np.any(np.diff(batch.xk) <= 1e-9))
        probes = [float(x[i]), float(rng.uniform(-300, 300)), 20.0 * rng.integers(-13, 13) + 1e-10]
        assert [est(v) for v in probes] == [batch(v) for v in probes]
    assert tied == quantised  # on a grid, groups share mean offsets: the rounded branch was taken


def test_a_replaced_data_set_is_refitted_not_extended() -> None:
    spec = linear_spec()
    cal = Calibration(spec)
    cal.add(10.0, -3.0, 0.0, "update")
    assert cal.estimate.inverse(-3.0) == pytest.approx(10.0)
    other = Calibration(spec)
    other.add(40.0, -3.0, 0.0, "update")
    other.add(80.0, -20.0, 0.0, "update")
    cal.data = other.data  # as long as S only grew, versions alone could not tell
    assert cal.estimate.inverse(-3.0) == pytest.approx(40.0)


# ---- the refit's fast paths (issue 20): each gives the very floats of the plain computation it replaces


def _isotonic_fit_plain(
    x: np.ndarray, s: np.ndarray, w: np.ndarray, increasing: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """isotonic_fit as written before the fast paths: np.diff, pooling always, scipy's public function."""
    from scipy.optimize import isotonic_regression

    order = np.argsort(x, kind="stable")
    xs, ss, ws = x[order], s[order], w[order]
    starts = np.flatnonzero(np.concatenate(([True], np.diff(xs) > 1e-9)))
    wsum = np.add.reduceat(ws, starts)
    xu = np.add.reduceat(ws * xs, starts) / wsum
    su = np.add.reduceat(ws * ss, starts) / wsum
    return xu, isotonic_regression(su, weights=wsum, increasing=increasing).x, wsum


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 500),
    st.booleans(),
    st.sampled_from((0.0, 0.5, 20.0)),
    st.booleans(),
)
def test_the_refits_fast_isotonic_fit_gives_the_same_floats(
    seed: int, n: int, increasing: bool, grid_mm: float, forget: bool
) -> None:
    """Bit for bit, not to a tolerance: the robot's decisions rest on these figures."""
    import scipy.optimize  # noqa: F401 — with it imported every size runs the compiled kernel

    rng = np.random.default_rng(seed)
    x = rng.uniform(-240, 240, n)
    if grid_mm:  # tied offsets: pooled before PAVA
        x = np.round(x / grid_mm) * grid_mm
    s = 60000 / (360 + x) - 60000 / 360 + rng.normal(0, 6, n)
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float) if forget else rng.uniform(0.05, 3.0, n)
    for ours, plain in zip(isotonic_fit(x, s, w, increasing), _isotonic_fit_plain(x, s, w, increasing), strict=True):
        assert ours.tobytes() == plain.tobytes()


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 300), st.sampled_from(("isotonic", "hybrid", "pchip")))
def test_the_inverse_on_plain_floats_is_the_numpy_interpolation(seed: int, n: int, kind: str) -> None:
    """The inverse's (and the forward curve's) bisect on lists finds numpy's segment: the same floats, ends too."""
    from rplang.engine.changefn import _interp

    rng = np.random.default_rng(seed)
    x = rng.uniform(-240, 240, n)
    s = (1 if seed % 2 else -1) * 0.3 * x + rng.normal(0, 5, n)
    est = fit(kind, x, s, 1.0, 0.97 ** np.arange(n - 1, -1, -1, dtype=float))
    order = np.argsort(est.knots_s, kind="stable")
    inv_s, inv_x = est.knots_s[order], est.knots_x[order]
    assert inv_s.tobytes() == est._inv_s.tobytes() and inv_x.tobytes() == est._inv_x.tobytes()
    if kind == "pchip":  # its own inverse solves the cubic; only the knots' order is shared
        return
    probes = [*est.knots_s.tolist(), *rng.uniform(-400, 400, 40).tolist(), -1e9, 1e9, 0.0]
    for signal in probes:
        assert est.inverse(signal) == _interp(signal, inv_s, inv_x)
    for offset in [*est.knots_x.tolist(), *rng.uniform(-400, 400, 40).tolist(), -1e6, 1e6, 0.0]:
        assert est(offset) == _interp(offset, est.knots_x, est.knots_s)  # the forward curve likewise


def test_forget_weights_are_kept_per_view_size_and_cannot_be_written() -> None:
    spec = MappingSpec(
        name="D", position="p", kind="TRANSLATION", axis="X", sensors=LinearCombination((("Sensor1", 1.0),)),
        snr=5.0, modifies=False, range=(-240.0, 240.0), estimator="isotonic",
    )  # fmt: skip
    cal = Calibration(spec)
    for n in (5, 454, 454, 3, 454):
        weights = cal._weights(n)
        assert weights is not None and not weights.flags.writeable
        assert weights.tobytes() == (spec.forget_factor ** np.arange(n - 1, -1, -1, dtype=float)).tobytes()
    assert cal._weights(0) is None


def _linearised_b_plain(x: np.ndarray, s: np.ndarray, w: np.ndarray) -> float:
    """The rational curve's linearised b as fit_rational found it before its closed form: LAPACK's lstsq."""
    root_w = np.sqrt(w)
    design = np.column_stack((x * root_w, -x * s * root_w))
    return float(np.linalg.lstsq(design, s * root_w, rcond=None)[0][1])


@settings(max_examples=300, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(2, 500),
    st.sampled_from((0.0, 20.0)),
    st.booleans(),
    st.sampled_from((0.1, 4.0, 40.0)),
)
def test_the_closed_form_linearised_b_is_lapacks_least_squares(
    seed: int, n: int, grid_mm: float, one_sided: bool, sigma: float
) -> None:
    """Not bit for bit (floats may move in their last bits here): within 1e-11 of lstsq's b."""
    from rplang.engine.rational import _linearised_b

    x, s, w, through_root = _rational_case(seed, n, grid_mm, one_sided, sigma)
    if np.ptp(x) == 0 or through_root <= 0:
        return
    assert _linearised_b(x, s, w, through_root) == pytest.approx(_linearised_b_plain(x, s, w), rel=1e-11)


def _linearised_b_exact(x: np.ndarray, s: np.ndarray, w: np.ndarray) -> float | None:
    """b of the weighted least squares s ≈ a·x − b·(x·s), in exact rational arithmetic (the normal equations);
    None where the columns are exactly parallel (no single b)."""
    from fractions import Fraction

    xs, ss, ws = ([Fraction(float(v)) for v in column] for column in (x, s, w))
    us = [-a * b for a, b in zip(xs, ss, strict=True)]

    def dot(p: list[Fraction], q: list[Fraction]) -> Fraction:
        return sum((wi * pi * qi for wi, pi, qi in zip(ws, p, q, strict=True)), Fraction(0))

    xx, xu, uu, xs_, us_ = dot(xs, xs), dot(xs, us), dot(us, us), dot(xs, ss), dot(us, ss)
    determinant = xx * uu - xu * xu
    return float((xx * us_ - xu * xs_) / determinant) if determinant else None


@settings(max_examples=200, deadline=None)
@given(*_RATIONAL_CASES)
def test_the_closed_form_linearised_b_is_within_1e_11_of_exact(
    seed: int, n: int, grid_mm: float, one_sided: bool, sigma: float
) -> None:
    """Against exact rational arithmetic, not LAPACK (whose own error reaches 8e-12 here): a few tuples close
    together make x and −x·s nearly parallel, and with one projection b was up to 4e-8 off (2e-12 now)."""
    from rplang.engine.rational import PARALLEL, _linearised_b

    x, s, w, through_root = _rational_case(seed, n, grid_mm, one_sided, sigma)
    u = -x * s
    v = u - float(np.dot(w * u, x)) / through_root * x
    exact = _linearised_b_exact(x, s, w)
    if np.ptp(x) == 0 or through_root <= 0 or exact is None or np.dot(w * v, v) <= PARALLEL * np.dot(w * u, u):
        return  # nearly parallel columns are LAPACK's (test_parallel_columns_are_left_to_lapack)
    assert _linearised_b(x, s, w, through_root) == pytest.approx(exact, rel=1e-11, abs=1e-300)


def test_two_tuples_close_together_seed_2182() -> None:
    """The case the property test against lstsq (within 1e-11) found: 4e-10 off with one projection."""
    from rplang.engine.rational import _linearised_b

    x, s, w, through_root = _rational_case(2182, 2, 0.0, True, 0.1)
    exact = _linearised_b_exact(x, s, w)
    assert _linearised_b(x, s, w, through_root) == pytest.approx(exact, rel=1e-13)
    assert _linearised_b_plain(x, s, w) == pytest.approx(exact, rel=1e-11)


@settings(max_examples=200, deadline=None)
@given(*_RATIONAL_CASES)
def test_the_folds_curves_b_is_within_1e_11_of_exact(
    seed: int, n: int, grid_mm: float, one_sided: bool, sigma: float
) -> None:
    """fit_curves (the cross-validation's folds at once, summed in another order): b as near exact as fit_curve's."""
    from rplang.engine.rational import PARALLEL, POLE_MARGIN, fit_curve, fit_curves

    x, s, w, _ = _rational_case(seed, n, grid_mm, one_sided, sigma)
    rows = np.vstack((w, np.where(np.arange(n) == 0, 0.0, w)))  # every tuple; every tuple but the first
    a, b, span = fit_curves(x, s, rows)
    for row in range(2):
        keep = rows[row] > 0
        xr, sr, wr = x[keep], s[keep], w[keep]
        own = fit_curve(xr, sr, wr)
        if own is None:
            assert math.isnan(a[row]) and math.isnan(b[row])
            continue
        assert span[row] == own[2]
        u = -xr * sr
        v = u - float(np.dot(wr * u, xr)) / float(np.dot(wr * xr, xr)) * xr
        exact = _linearised_b_exact(xr, sr, wr) if len(xr) >= 2 and np.ptp(xr) > 0 else None
        closed = exact is not None and np.dot(wr * v, v) > PARALLEL * np.dot(wr * u, u)
        if closed and exact is not None and abs(exact) * own[2] < POLE_MARGIN:  # unclamped: b is the closed form's
            assert b[row] == pytest.approx(exact, rel=1e-11, abs=1e-300)
        assert b[row] == pytest.approx(own[1], rel=1e-11, abs=1e-15 / own[2]) and a[row] == pytest.approx(
            own[0], rel=1e-12
        )


@pytest.mark.parametrize("signal", [7.0, -3.0])
def test_parallel_columns_are_left_to_lapack(signal: float) -> None:
    """Equal signals make −x·s parallel to x: the projection is rounding alone, so lstsq's answer is kept."""
    from rplang.engine.rational import _linearised_b

    x = np.array([-120.0, -10.0, 35.0, 200.0])
    s, w = np.full(4, signal), 0.97 ** np.arange(3, -1, -1, dtype=float)
    wx = w * x
    assert _linearised_b(x, s, w, float(np.dot(wx, x))) == _linearised_b_plain(x, s, w)


def test_a_view_of_s_is_read_only_and_follows_appends_growth_and_copies() -> None:
    """Views are slices of read-only views of the columns (issue 20): they must still see S as it is now."""
    import copy
    import pickle

    from rplang.engine.dataset import DataSet

    data = DataSet(capacity=2)
    for i in range(5):  # grows twice
        data.append(float(i), -2.0 * i, 0.1 * i, "update", i)
        view = data.view(3)
        assert view.x.tolist() == [float(k) for k in range(max(0, i - 2), i + 1)]
        assert not (view.x.flags.writeable or view.s.flags.writeable or view.time.flags.writeable)
    assert data.view(age=0.25, now=0.4).s.tolist() == [-4.0, -6.0, -8.0]
    for again in (copy.deepcopy(data), pickle.loads(pickle.dumps(data))):
        again.append(9.0, -18.0, 0.9, "update", 5)
        assert again.view(2).x.tolist() == [4.0, 9.0] and data.view(2).x.tolist() == [3.0, 4.0]
        assert not again.view().x.flags.writeable


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(3, 500),
    st.sampled_from((0.0, 20.0, 240.0)),
    st.booleans(),
)
def test_a_folds_isotonic_fit_sorted_once_gives_the_same_floats(seed: int, n: int, grid_mm: float, zeros: bool) -> None:
    """The cross-validation sorts S once; each fold's knots must be those of sorting the fold itself, bit for bit.

    Offsets on a grid tie (a 240 mm grid: three offsets, ties everywhere), and offsets at 0 tie with the root.
    """
    from rplang.engine.changefn import _ROOT, _ROOT_WEIGHT, FOLDS, LEAVE_ONE_OUT, _block_knots, _interp, _isotonic_knots

    rng = np.random.default_rng(seed)
    x = rng.uniform(-240, 240, n)
    if grid_mm:
        x = np.round(x / grid_mm) * grid_mm
    if zeros:
        x[rng.integers(0, n, max(1, n // 10))] = rng.choice([0.0, -0.0])
    s = 60000 / (360 + x) - 60000 / 360 + rng.normal(0, 6, n)
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float)
    folds = n if n < LEAVE_ONE_OUT else FOLDS
    fold = np.arange(n) % folds
    xe, se, we = np.concatenate((x, _ROOT)), np.concatenate((s, _ROOT)), np.concatenate((w, _ROOT_WEIGHT))
    order = np.argsort(xe, kind="stable")
    for k in {0, int(rng.integers(0, folds)), folds - 1}:
        keep = fold != k
        kept = order[np.append(fold, -1)[order] != k]
        xk, sk, increasing = _isotonic_knots(x[keep], s[keep], w[keep], 1.0)
        sorted_x, sorted_s = _block_knots(*isotonic_fit(xe, se, we, increasing, kept), increasing)  # as _Folds fits
        assert sorted_x.tobytes() == xk.tobytes() and sorted_s.tobytes() == sk.tobytes()
        # The fold's held-out tuples read on its knots: the tests' unguarded reference (knots' signals strictly
        # ascending) gives the guarded _interp's floats.
        if len(xk) >= 2:
            step = 1 if increasing else -1
            held = np.concatenate((s[~keep], sk, [-1e300, 1e300, 0.0]))
            reference = read_on_knots(held, sk[::step], xk[::step])
            assert reference.tolist() == [_interp(t, sk[::step], xk[::step]) for t in held.tolist()]
