"""The hybrid estimator: a rational prior for small S that gives way to the isotonic fit (engine/rational.py)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fold_by_fold import read_on_knots
from rplang.engine.calibration import Calibration
from rplang.engine.changefn import (
    DECIDE_EVERY_UP_TO,
    DECIDE_STEP_AT_MOST,
    LEAVE_ONE_OUT,
    HybridEstimate,
    fit,
    hybrid_prefers_isotonic,
    hybrid_schedule,
)
from rplang.engine.rational import POLE_MARGIN, fit_rational, rational_inverse
from rplang.engine.spec import Symbol, build_spec


def one_over_distance(x: np.ndarray | float) -> np.ndarray | float:
    """A GP2D12-like change function in counts: s = k/(d0 + x) - k/d0, d0 = 360 mm."""
    return 60000.0 / (360.0 + x) - 60000.0 / 360.0


def test_the_rational_fit_is_exact_on_a_one_over_distance_curve() -> None:
    x = np.array([-150.0, 40.0, 200.0])
    s = np.asarray(one_over_distance(x))
    fitted = fit_rational(x, s, np.ones(3))
    assert fitted is not None
    a, b = fitted
    assert a == pytest.approx(-60000.0 / 360.0**2) and b == pytest.approx(1 / 360.0)
    assert rational_inverse(a, b, float(one_over_distance(120.0))) == pytest.approx(120.0)


def test_one_offset_fits_a_line_and_none_fits_nothing() -> None:
    assert fit_rational(np.array([10.0, 10.0]), np.array([20.0, 22.0]), np.ones(2)) == (2.1, 0.0)
    assert fit_rational(np.array([0.0]), np.array([3.0]), np.ones(1)) is None


def test_the_pole_stays_outside_the_data() -> None:
    # A curve bending faster than any pole margin allows: b is held so that |b·x| ≤ POLE_MARGIN.
    x = np.array([-100.0, -50.0, 50.0, 100.0])
    s = np.array([-1.0, -0.9, 5.0, 300.0])
    fitted = fit_rational(x, s, np.ones(4))
    assert fitted is not None
    assert abs(fitted[1]) * 100.0 <= POLE_MARGIN + 1e-12


def test_three_tuples_of_a_one_over_distance_sensor_give_its_curve_where_isotonic_cannot() -> None:
    x = np.array([-150.0, 40.0, 200.0])
    s = np.asarray(one_over_distance(x))
    hybrid, isotonic = fit("hybrid", x, s), fit("isotonic", x, s)
    assert isinstance(hybrid, HybridEstimate) and hybrid.uses_prior
    probe = np.linspace(-200.0, 200.0, 41)
    hybrid_error = max(abs(hybrid.inverse(float(one_over_distance(p))) - p) for p in probe)
    isotonic_error = max(abs(isotonic.inverse(float(one_over_distance(p))) - p) for p in probe)
    assert hybrid_error < 1.0 < 10.0 < isotonic_error


def test_the_prior_gives_way_on_a_sigmoid_sensor() -> None:
    # Not 1/distance: the leave-one-out error in x picks the isotonic fit.
    x = np.linspace(-220.0, 220.0, 12)
    s = -80.0 * np.tanh(x / 90.0)
    hybrid = fit("hybrid", x, s)
    assert isinstance(hybrid, HybridEstimate) and not hybrid.uses_prior
    assert np.array_equal(hybrid.knots_x, fit("isotonic", x, s).knots_x)


@pytest.mark.parametrize("n", [LEAVE_ONE_OUT - 1, 60])
def test_cross_validation_keeps_the_prior_on_its_curve_and_drops_it_on_another(n: int) -> None:
    # Below LEAVE_ONE_OUT each tuple is held out alone, from it on in FOLDS folds: the same choice either way.
    rng = np.random.default_rng(5)
    x = rng.uniform(-240.0, 240.0, n)
    noisy = np.asarray(one_over_distance(x)) + rng.normal(0.0, 1.0, n)  # 1 count (at 2, 7 seeds of 10 keep it)
    on_its_curve = fit("hybrid", x, noisy)
    assert isinstance(on_its_curve, HybridEstimate) and on_its_curve.uses_prior
    sigmoid = -80.0 * np.tanh(x / 90.0) + rng.normal(0.0, 2.0, n)
    elsewhere, isotonic = fit("hybrid", x, sigmoid), fit("isotonic", x, sigmoid)
    assert isinstance(elsewhere, HybridEstimate) and not elsewhere.uses_prior
    assert np.array_equal(elsewhere.knots_x, isotonic.knots_x) and np.array_equal(elsewhere.knots_s, isotonic.knots_s)


def test_the_prior_averages_the_noise_the_isotonic_fit_keeps() -> None:
    # 60 noisy tuples of a 1/distance curve: two parameters beat blocks of a few tuples each, in x.
    rng = np.random.default_rng(9)
    x = rng.uniform(-240.0, 240.0, 60)
    s = np.asarray(one_over_distance(x)) + rng.normal(0.0, 2.0, 60)
    probe = np.linspace(-220.0, 220.0, 45)
    errors = {
        kind: float(np.mean([abs(fit(kind, x, s).inverse(float(one_over_distance(p))) - p) for p in probe]))
        for kind in ("hybrid", "isotonic")
    }
    assert errors["hybrid"] < 0.5 * errors["isotonic"]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(-240, 240, allow_nan=False), st.floats(-500, 500, allow_nan=False)), min_size=1, max_size=25
    )
)
def test_the_hybrid_inverse_is_finite_and_monotone(pairs: list[tuple[float, float]]) -> None:
    x = np.array([p[0] for p in pairs])
    s = np.array([p[1] for p in pairs])
    est = fit("hybrid", x, s)
    probe = np.linspace(-600.0, 600.0, 121)
    xs = [est.inverse(float(v)) for v in probe]
    assert all(math.isfinite(v) for v in xs)
    steps = np.diff(xs)
    assert (steps >= -1e-9).all() or (steps <= 1e-9).all()


def test_the_hybrid_decides_at_every_size_first_then_ever_more_rarely() -> None:
    sizes = [hybrid_schedule(n) for n in range(20_000)]
    assert sizes[: DECIDE_EVERY_UP_TO + 1] == list(range(DECIDE_EVERY_UP_TO + 1))
    assert all(0 <= m <= n and hybrid_schedule(m) == m for n, m in enumerate(sizes))  # a decision size is its own
    assert all(a <= b for a, b in itertools.pairwise(sizes))
    decided = sorted(set(sizes))
    assert decided[DECIDE_EVERY_UP_TO + 1 : DECIDE_EVERY_UP_TO + 9] == [10, 12, 14, 16, 20, 24, 28, 32]
    steps = [b - a for a, b in itertools.pairwise(decided)]
    assert max(steps) == DECIDE_STEP_AT_MOST and steps[-1] == DECIDE_STEP_AT_MOST
    # The cross-validations a run of 10^6 tuples makes: a few thousand, not a million.
    assert len({hybrid_schedule(n) for n in range(0, 10**6, 64)}) < 10**6 // DECIDE_STEP_AT_MOST + 60


def _calibration(forget: float = 0.97) -> Calibration:
    rows = {
        "POSITION": (Symbol("p"),), "DIMENSION": (Symbol("TRANSLATION"), Symbol("X")), "SENSORS": (Symbol("S1"),),
        "SNR": (5.0,), "MODIFIES": (False,), "RANGE": ([-240.0, 240.0],), "ESTIMATOR": (Symbol("hybrid"),),
        "FORGET": (forget,),
    }  # fmt: skip
    return Calibration(build_spec("M", rows))  # type: ignore[arg-type]


@pytest.mark.parametrize("forget", [1.0, 0.97])
def test_a_live_hybrid_chooses_on_the_prefix_of_s_so_a_restored_s_fits_the_same_bits(forget: float) -> None:
    rng = np.random.default_rng(3)
    live = _calibration(forget)
    for n in range(1, 121):
        # A 1/distance sensor that turns sigmoid after 40 tuples: the choice changes along the run.
        x = float(rng.uniform(-240, 240))
        s = float(one_over_distance(x) if n <= 40 else 80.0 * math.tanh(x / 60.0)) + float(rng.normal(0, 4.0))
        live.add(x, s, float(n), "update")
        estimate = live.estimate
        assert isinstance(estimate, HybridEstimate)
        # The model is the cross-validation's on S as it was at the last decision size ...
        size = hybrid_schedule(n)
        tuples = live.tuples[:size]
        window = tuples[-454:] if forget < 1 else tuples
        px, ps = np.array([t.x for t in window]), np.array([t.s for t in window])
        weights = forget ** np.arange(len(window) - 1, -1, -1, dtype=float)
        assert estimate.uses_prior == (not hybrid_prefers_isotonic(px, ps, weights))
        if n % 3:
            continue
        # ... so a calibration given the same S afresh (a run continued from the store) fits the same bits.
        restored = _calibration(forget)
        restored.data.extend(live.tuples)
        again = restored.estimate
        assert isinstance(again, HybridEstimate) and again.uses_prior == estimate.uses_prior
        assert np.array_equal(again.knots_x, estimate.knots_x) and np.array_equal(again.knots_s, estimate.knots_s)


def _sampled(estimate: HybridEstimate, x: np.ndarray, s: np.ndarray, w: np.ndarray) -> HybridEstimate:
    """The same curve with its knots sampled and sorted as every refit did before issue 20's lazy knots."""
    from rplang.engine.rational import fit_curve, rational_knots

    curve = fit_curve(x, s, w)
    assert curve is not None
    reference = HybridEstimate.__new__(HybridEstimate)
    reference.initial_slope, reference.count, reference._isotonic, reference.uses_prior = 1.0, len(x), False, True
    reference._set_knots(*rational_knots(*curve))  # sorted by argsort, as then
    return reference


@settings(max_examples=200, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 60),
    st.sampled_from((-1.0, 1.0)),
    st.floats(-1 / 300, 1 / 300),
    st.sampled_from((0.0, 0.5, 5.0, 50.0)),
    st.sampled_from((1.0, 10.0, 240.0, 1e4)),
)
def test_the_curve_read_knot_by_knot_answers_as_its_sampled_knots(
    seed: int, n: int, sign: float, b: float, noise: float, reach: float
) -> None:
    """inverse, inverse_slope and f_est of the curve read one knot at a time: bit for bit the sampled knots'."""
    from rplang.engine.changefn import _interp

    rng = np.random.default_rng(seed)
    x = np.round(rng.uniform(-reach, reach, n), 1 if seed % 3 else 0)
    s = sign * 0.4 * x / (1 + b * x * 240 / reach) + rng.normal(0, noise, n)
    s = np.round(s) if seed % 5 == 0 else s  # whole counts: signals on a knot are likely
    w = 0.97 ** np.arange(n - 1, -1, -1, dtype=float)
    estimate = fit("hybrid", x, s, 1.0, w, False)
    assert isinstance(estimate, HybridEstimate)
    if not estimate.uses_prior:
        return
    reference = _sampled(estimate, x, s, w)
    inv_s, inv_x = reference._inv_s, reference._inv_x
    knots = [*inv_s.tolist(), *(0.5 * (inv_s[1:] + inv_s[:-1])).tolist()]
    probes = [*knots, *rng.uniform(-3 * reach, 3 * reach, 30).tolist(), *s.tolist(), -1e300, 1e300, 0.0, -0.0]
    for signal in probes:
        assert estimate.inverse(signal) == reference.inverse(signal) == _interp(signal, inv_s, inv_x)
        assert estimate.inverse_slope(signal) == reference.inverse_slope(signal)
    assert math.isnan(estimate._backward(math.nan)) == math.isnan(reference._backward(math.nan))
    for offset in [*reference.knots_x.tolist(), *rng.uniform(-3 * reach, 3 * reach, 30).tolist(), -1e300, 1e300, 0.0]:
        assert estimate(offset) == reference(offset)
    # The arrays, when asked (plots), are the sampled ones; the answers stay the same after.
    assert estimate.knots_x.tobytes() == reference.knots_x.tobytes()
    assert estimate.knots_s.tobytes() == reference.knots_s.tobytes()
    assert estimate._inv_s.tobytes() == inv_s.tobytes() and estimate._inv_x.tobytes() == inv_x.tobytes()
    assert all(estimate.inverse(signal) == reference.inverse(signal) for signal in probes)


def _draw(seed: int, n: int, shape: str, ties: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n tuples of a 1/distance curve, a sigmoid or a flat stretch, noisy, FORGET-weighted; offsets tie if asked."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-240.0, 240.0, n)
    if ties:
        x = np.round(x / 40.0) * 40.0
    clean = {"curve": one_over_distance(x), "sigmoid": -80.0 * np.tanh(x / 90.0), "flat": np.full(n, 3.0)}[shape]
    s = np.round(np.asarray(clean) + rng.normal(0.0, 2.0, n))
    return x, s, 0.97 ** np.arange(n - 1, -1, -1, dtype=float)


def _draws(test: Callable[[int, int, str, bool], None]) -> Callable[[], None]:
    """The property tests of the folds: over _draw's seeds, sizes (leave-one-out and 10 folds), shapes and ties."""
    given_draws = given(
        st.integers(0, 2**32 - 1), st.integers(3, 470), st.sampled_from(("curve", "sigmoid", "flat")), st.booleans()
    )
    return settings(max_examples=150, deadline=None)(given_draws(test))  # type: ignore[no-any-return]


@_draws
def test_the_folds_curves_fitted_at_once_are_each_folds_own(seed: int, n: int, shape: str, ties: bool) -> None:
    """fit_curves' rows: fit_curve's (a, b) of each fold but for the last bits (b as fit_curve's against exact:
    1e-11), nan where it finds no curve."""
    from rplang.engine.rational import fit_curve, fit_curves

    x, s, w = _draw(seed, n, shape, ties)
    folds = n if n < LEAVE_ONE_OUT else 10
    fold = np.arange(n) % folds
    a, b, _ = fit_curves(x, s, np.where(fold == np.arange(folds)[:, None], 0.0, w))
    for k in range(folds):
        keep = fold != k
        own = fit_curve(x[keep], s[keep], w[keep])
        if own is None:
            assert math.isnan(a[k]) and math.isnan(b[k])
        else:
            # b·x over the data within 1e-15 besides: exactly linear tuples give b = 0 here and ±5e-19 by fit_curve
            assert a[k] == pytest.approx(own[0], rel=1e-12) and b[k] == pytest.approx(
                own[1], rel=1e-11, abs=1e-15 / own[2]
            )


def _isotonic_error_fold_by_fold(x: np.ndarray, s: np.ndarray, w: np.ndarray) -> float:
    """The folds' isotonic error as the cross-validation summed it before issue 20's batching: fold by fold."""
    from rplang.engine.changefn import FOLDS, _isotonic_knots

    n = len(x)
    folds = n if n < LEAVE_ONE_OUT else FOLDS
    fold, cap, error = np.arange(n) % folds, 2.0 * float(np.max(np.abs(x))) + 1.0, 0.0
    for k in range(folds):
        out, keep = fold == k, fold != k
        xk, sk, increasing = _isotonic_knots(x[keep], s[keep], w[keep], 1.0)
        step = 1 if increasing else -1
        monotone = read_on_knots(s[out], sk[::step], xk[::step]) if len(xk) >= 2 else s[out]
        error += float(np.dot(w[out], np.minimum(np.abs(monotone - x[out]), cap)))
    return error


@_draws
def test_the_choice_is_the_fold_by_fold_fits_one(seed: int, n: int, shape: str, ties: bool) -> None:
    """The folds read at once choose as each fitted and read on its own (every version before): the isotonic
    error bit for bit, the curves' error within the margin that sends a close choice back to fold by fold."""
    from rplang.engine.changefn import CLOSE, _Folds

    x, s, w = _draw(seed, n, shape, ties)
    folds = _Folds(x, s, w, 1.0)
    isotonic, fold_by_fold = _isotonic_error_fold_by_fold(x, s, w), folds.rational_error_fold_by_fold()
    assert folds.isotonic_error() == isotonic
    batched, margin = folds.rational_error()
    assert abs(batched - fold_by_fold) <= 1e-3 * CLOSE * folds.cap * float(np.sum(w)) < margin
    assert hybrid_prefers_isotonic(x, s, w) == (isotonic < fold_by_fold)


def _far_draw(seed: int, n: int, width: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n tuples clustered within ``width`` of the root but one 10-300 away, its signal unrelated: every fold but
    that tuple's holds a cluster alone, and the far tuple read on it extrapolates (the reviewer's draws)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-width, width, n) if seed % 2 else rng.uniform(0.0, width, n)
    x[0] = rng.choice([-1.0, 1.0]) * rng.uniform(10.0, 300.0)
    b = rng.uniform(-0.9, 0.9) / float(np.max(np.abs(x)))
    s = rng.uniform(-3.0, 3.0) * x / (1 + b * x) + rng.normal(0.0, rng.choice([0.0, 1e-6, 1.0, 5.0]), n)
    s[0] = rng.normal(0.0, 100.0)
    return x, s, 0.97 ** np.arange(n - 1, -1, -1, dtype=float)


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(3, 40), st.sampled_from((1e-6, 1e-3)))
def test_a_held_out_tuple_far_outside_its_fold_keeps_the_fold_by_fold_choice(seed: int, n: int, width: float) -> None:
    """Extrapolated to a far held-out tuple, the curves' last bits grow by cap / the fold's max|x|: the margin
    grows with it (the reviewer's worst of 3,000 such draws: 8.5e-8 of it), so the choice stays the fold-by-fold one."""
    from rplang.engine.changefn import _Folds

    x, s, w = _far_draw(seed, n, width)
    folds = _Folds(x, s, w, 1.0)
    with np.errstate(all="ignore"):
        (batched, margin), fold_by_fold = folds.rational_error(), folds.rational_error_fold_by_fold()
        assert abs(batched - fold_by_fold) <= 1e-3 * margin
        assert hybrid_prefers_isotonic(x, s, w) == (folds.isotonic_error() < fold_by_fold)


def test_the_reviewers_flip_is_decided_fold_by_fold() -> None:
    """Ten offsets within ±1e-6 and one at 264 mm: the curves fitted at once and fold by fold differ by 2.1 times
    the old margin (CLOSE · cap · Σw), the isotonic error between them; 0b048f3, fold by fold, chose isotonic."""
    from rplang.engine.changefn import CLOSE, _Folds

    x = np.array([
        264.3580149308102, 3.430334394067128e-07, -1.9450383670692538e-07, -3.46872146586902e-07,
        4.968669969766616e-07, -2.1491568717302426e-07, -9.62021036582936e-08, 2.241346161815487e-07,
        9.959019438084873e-07, 6.220498129706701e-07, 2.7286963997120273e-07,
    ])  # fmt: skip
    s = np.array([
        -266.59157072601937, 7.466598880407934e-08, -4.2336459506899946e-08, -7.550153685030294e-08,
        1.0814999750663524e-07, -4.677938205227502e-08, -2.093972300897561e-08, 4.8786009834015563e-08,
        2.1677187906712685e-07, 1.3539777466862015e-07, 5.9393864115756726e-08,
    ])  # fmt: skip
    w = 0.97 ** np.arange(10, -1, -1, dtype=float)
    folds = _Folds(x, s, w, 1.0)
    (batched, margin), fold_by_fold, isotonic = (
        folds.rational_error(),
        folds.rational_error_fold_by_fold(),
        folds.isotonic_error(),
    )
    assert abs(batched - fold_by_fold) > 2 * CLOSE * folds.cap * float(np.sum(w))  # beyond the old margin
    assert min(batched, fold_by_fold) < isotonic < max(batched, fold_by_fold) and abs(batched - isotonic) <= margin
    assert hybrid_prefers_isotonic(x, s, w) is True


def test_a_close_choice_is_summed_fold_by_fold(monkeypatch: pytest.MonkeyPatch) -> None:
    """Within CLOSE of a tie, the curves' error is the fold-by-fold sum (the same floats as before issue 20)."""
    from rplang.engine import changefn

    calls: list[float] = []
    fold_by_fold = changefn._Folds.rational_error_fold_by_fold

    def counted(self: changefn._Folds) -> float:
        calls.append(error := fold_by_fold(self))
        return error

    monkeypatch.setattr(changefn._Folds, "rational_error_fold_by_fold", counted)
    x, s, w = _draw(3, 60, "curve", False)
    choice = hybrid_prefers_isotonic(x, s, w)
    assert not calls  # far from a tie: decided at once
    monkeypatch.setattr(changefn, "CLOSE", math.inf)  # every choice close
    assert hybrid_prefers_isotonic(x, s, w) == choice and len(calls) == 1


@pytest.mark.parametrize(
    ("x", "s"),
    [
        ([-10.0, -9.56521739130435, 8.695652173913118], [-23.0, -22.0, 20.0]),  # Rotation's first tuples, seed 3
        ([3.0, -7.0, 9.0, 1.0], [1.5, -3.5, 4.5, 0.5]),  # on a line
    ],
)
def test_tuples_on_both_fits_are_a_close_choice(x: list[float], s: list[float]) -> None:
    """Tuples both fits pass through leave errors of rounding alone (~1e-14), which the folds fitted at once
    and fold by fold round differently: the choice is then the fold-by-fold one."""
    from rplang.engine.changefn import CLOSE, _Folds

    xa, sa = np.array(x), np.array(s)
    w = 0.97 ** np.arange(len(xa) - 1, -1, -1, dtype=float)
    folds = _Folds(xa, sa, w, 1.0)
    isotonic, fold_by_fold = folds.isotonic_error(), folds.rational_error_fold_by_fold()
    batched, margin = folds.rational_error()
    assert abs(isotonic - batched) <= CLOSE * folds.cap * float(np.sum(w)) < margin  # close: summed again
    assert max(isotonic, fold_by_fold) < 1e-12
    assert hybrid_prefers_isotonic(xa, sa, w) == (isotonic < fold_by_fold)


def test_a_fold_of_one_knot_reads_the_initial_line() -> None:
    """Tuples all at the root's offset pool into one knot a fold: the held-out tuples read on the initial line."""
    from rplang.engine.changefn import _Folds

    rng = np.random.default_rng(4)
    for n in (3, 25):
        x, s, w = np.zeros(n), rng.normal(0.0, 3.0, n), 0.97 ** np.arange(n - 1, -1, -1, dtype=float)
        x[: n // 2] = 1e-10  # within KNOT_RESOLUTION of the root: one offset
        assert _Folds(x, s, w, 1.0).isotonic_error() == _isotonic_error_fold_by_fold(x, s, w)
