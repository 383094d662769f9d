"""The engine: mapping schema, the estimates, Case 1 and the Case 2 bookkeeping."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from changefns import ChangeFunction, change_functions
from rplang.engine.calibration import Calibration, CalibrationError
from rplang.engine.changefn import fit
from rplang.engine.spec import LinearCombination, MappingSpec, SpecError, Symbol, build_spec, replace_rows, validate_row

ROWS = {
    "POSITION": (Symbol("p"),),
    "DIMENSION": (Symbol("translation"), Symbol("x")),
    "SENSORS": (Symbol("S1"),),
    "SNR": (5.0,),
    "MODIFIES": (False,),
    "RANGE": ([-240.0, 240.0],),
}


def spec(**rows: tuple[object, ...]) -> MappingSpec:
    return build_spec("M", {**ROWS, **rows})  # type: ignore[dict-item]


def test_a_complete_mapping_builds() -> None:
    s = spec()
    assert (s.position, s.kind, s.axis, s.snr, s.modifies) == ("p", "TRANSLATION", "X", 5.0, False)
    assert s.range == (-240, 240)
    assert s.sensors == LinearCombination((("S1", 1.0),))
    assert (s.estimator, s.initial_slope, s.max_corrections) == ("isotonic", 1.0, 20)


@pytest.mark.parametrize(
    ("key", "values", "fragment", "index"),
    [
        ("SNR", (-1.0,), "positive", 0),
        ("SNR", (1.0, 2.0), "one positive number", 1),
        ("DIMENSION", (Symbol("SIDEWAYS"), Symbol("X")), "TRANSLATION", 0),
        ("RANGE", ([1.0, 2.0],), "low < 0 < high", 0),
        ("MODIFIES", (1.0,), "TRUE or FALSE", 0),
        ("INITIAL", (Symbol("SLOPE"), 0.0), "non-zero", 1),
        ("INITIAL", (Symbol("TABLE"), [(1.0,)]), "pair", 1),
        ("SAMPLES", (2.5,), "whole number", 0),
        ("ESTIMATOR", (Symbol("magic"),), "one of", 0),
    ],
)
def test_rows_are_validated_with_the_offending_value(
    key: str, values: tuple[object, ...], fragment: str, index: int
) -> None:
    with pytest.raises(SpecError) as info:
        validate_row(key, values)  # type: ignore[arg-type]
    assert fragment in info.value.message
    assert info.value.index == index


def test_a_replaced_row_that_is_wrong_is_named_and_a_rule_between_rows_is_not() -> None:
    with pytest.raises(SpecError) as info:
        replace_rows(spec(), {"ESTIMATOR": [Symbol("isotonic")], "FORGET": [2.0]})
    assert info.value.row == "FORGET" and "factor" in info.value.message
    with pytest.raises(SpecError) as info:
        replace_rows(spec(), {"ESTIMATOR": [Symbol("linear")], "FORGET": [0.9]})
    assert info.value.row is None and "FORGET weighs tuples" in info.value.message


def test_missing_rows_are_named() -> None:
    with pytest.raises(SpecError, match="RANGE"):
        build_spec("M", {k: v for k, v in ROWS.items() if k != "RANGE"})  # type: ignore[misc]


# ---- estimates -------------------------------------------------------------------

KINDS = ("linear", "isotonic", "pchip", "hybrid")


def test_the_papers_linear_estimate_matches_a_hand_computation() -> None:
    # S = {(-20, 30), (10, -12), (40, -30)} plus the root (0, 0). By hand:
    #   s = 15 lies between (0, 0) and (-20, 30): x = -20 * 15/30 = -10
    #   s = -21 lies between (10, -12) and (40, -30): x = 10 + 30 * 9/18 = 25
    #   s = -48, beyond the last knot, extends that segment: x = 40 + 30 * 18/18 = 70
    #   x = 5 lies between (0, 0) and (10, -12): s = -6
    est = fit("linear", [-20.0, 10.0, 40.0], [30.0, -12.0, -30.0])
    assert est.inverse(15.0) == pytest.approx(-10.0)
    assert est.inverse(-21.0) == pytest.approx(25.0)
    assert est.inverse(-48.0) == pytest.approx(70.0)
    assert est(5.0) == pytest.approx(-6.0)
    assert est.inverse(0.0) == 0.0


@pytest.mark.parametrize("kind", KINDS)
def test_no_tuples_is_the_initial_line(kind: str) -> None:
    est = fit(kind, [], [], initial_slope=2.0)
    assert not est.fitted
    assert est(10) == 20 and est.inverse(20) == 10 and est.inverse_slope(7.0) == 0.5


@pytest.mark.parametrize("kind", KINDS)
def test_one_tuple_and_the_root_make_a_line(kind: str) -> None:
    est = fit(kind, [10.0], [20.0])
    assert est.inverse(40.0) == pytest.approx(20.0)
    assert est.inverse(-40.0) == pytest.approx(-20.0)


def test_equal_signals_are_averaged_by_the_linear_estimate() -> None:
    est = fit("linear", [10.0, 20.0], [5.0, 5.0])
    assert est.inverse(5.0) == pytest.approx(15.0)


def test_isotonic_pools_noisy_tuples_instead_of_interpolating_them() -> None:
    # True slope 1; the middle pair is out of order, as noise makes it.
    x = [10.0, 20.0, 21.0, 30.0]
    s = [10.0, 22.0, 19.0, 30.0]
    linear, isotonic = fit("linear", x, s), fit("isotonic", x, s)
    assert linear.inverse(20.0) < linear.inverse(19.5)  # the paper's inverse turns back
    assert isotonic.inverse(20.5) == pytest.approx(20.5)  # one block at the pair's mean
    assert isotonic.inverse(19.5) <= isotonic.inverse(20.0) <= isotonic.inverse(20.5)


@given(
    st.sampled_from(KINDS),
    st.floats(0.05, 50.0) | st.floats(-50.0, -0.05),
    st.lists(st.floats(-200, 200).filter(lambda v: abs(v) > 1e-3), min_size=1, max_size=30, unique=True),
    st.floats(-1e4, 1e4),
)
def test_exact_linear_data_is_reproduced_exactly(kind: str, k: float, xs: list[float], s: float) -> None:
    est = fit(kind, xs, [k * x for x in xs])
    assert est.inverse(s) == pytest.approx(s / k, rel=1e-6, abs=1e-6)
    assert est(s) == pytest.approx(k * s, rel=1e-6, abs=1e-6)


def _is_monotone(values: list[float]) -> bool:
    diffs = np.diff(values)
    return bool(np.all(diffs >= -1e-9) or np.all(diffs <= 1e-9))


@given(
    st.sampled_from(KINDS),
    change_functions(),
    st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=40),
    st.sampled_from((0.0, 0.02, 0.2)),
    st.integers(0, 2**32 - 1),
)
def test_every_inverse_is_monotone_and_finite(
    kind: str, f: ChangeFunction, where: list[float], noise: float, seed: int
) -> None:
    """Over a monotone change function, noise-free, every estimate's inverse is monotone;
    with noise, the monotone fits' inverses still are (the paper's need not be)."""
    rng = np.random.default_rng(seed)
    xs = [w * f.scale for w in where]
    size = noise * abs(f(f.scale) - f(-f.scale))
    s = [f(x) + (rng.normal(0.0, size) if size else 0.0) for x in xs]
    est = fit(kind, xs, s)
    grid = np.linspace(-3, 3, 121) * max(abs(f(f.scale)), abs(f(-f.scale)))
    inverse = [est.inverse(float(v)) for v in grid]
    assert all(math.isfinite(v) for v in inverse)
    assert all(math.isfinite(est.inverse_slope(float(v))) for v in grid)
    if kind != "linear" or noise == 0:
        assert _is_monotone(inverse)


@given(
    st.sampled_from(KINDS),
    st.lists(st.tuples(st.floats(-200, 200), st.floats(-500, 500)), max_size=30),
    st.floats(-600, 600),
)
def test_the_inverse_is_always_defined_and_finite(kind: str, tuples: list[tuple[float, float]], s: float) -> None:
    est = fit(kind, [x for x, _ in tuples], [v for _, v in tuples])
    assert math.isfinite(est.inverse(s)) and math.isfinite(est(s)) and math.isfinite(est.inverse_slope(s))


@pytest.mark.parametrize("kind", KINDS)
def test_repeated_identical_tuples_do_not_break_a_fit(kind: str) -> None:
    est = fit(kind, [5.0] * 50, [7.0] * 50)
    assert est.inverse(7.0) == pytest.approx(5.0, rel=0.3)
    assert math.isfinite(est.inverse(1e6)) and math.isfinite(est.inverse_slope(0.0))


@pytest.mark.parametrize("kind", KINDS)
def test_non_finite_tuples_are_refused(kind: str) -> None:
    with pytest.raises(ValueError, match="finite"):
        fit(kind, [1.0, math.nan], [1.0, 2.0])


def test_pchip_is_smooth_where_linear_has_corners() -> None:
    f = ChangeFunction("gp2d12", -2.0, 100.0)
    xs = [-90.0, -40.0, 30.0, 90.0]
    pchip, linear = fit("pchip", xs, [f(x) for x in xs]), fit("linear", xs, [f(x) for x in xs])
    probe = [-65.0, -20.0, 15.0, 60.0]
    err_p = max(abs(pchip(x) - f(x)) for x in probe)
    err_l = max(abs(linear(x) - f(x)) for x in probe)
    assert err_p < err_l


# ---- Case 1 and Case 2 ---------------------------------------------------------------


def test_case1_dead_band_clamp_and_update() -> None:
    cal = Calibration(spec(RANGE=([-20.0, 20.0],)))
    cal.start_execution(1)
    assert cal.locate(4.0) == 0.0
    assert cal.locate(100.0) == 20.0
    cal.update(60.0, time=1.0)
    assert [(t.x, t.s, t.source) for t in cal.tuples] == [(60.0, 100.0, "update")]
    assert cal.stats.hit is False


def test_case1_update_needs_a_correction_first() -> None:
    cal = Calibration(spec())
    cal.start_execution(1)
    with pytest.raises(CalibrationError, match="getCorrection"):
        cal.update(1.0, time=0.0)


def test_case2_secant_converges_and_leaves_one_tuple_per_motion() -> None:
    cal = Calibration(spec(MODIFIES=(True,), SNR=(0.5,), RANGE=([-90.0, 90.0],)))
    cal.start_execution(1)

    def f_real(x: float) -> float:  # the object's true signal: steeper than the guess
        return 3.0 * x + 0.02 * x**3

    x0, c, offsets = 7.0, 0.0, []
    while True:
        offsets.append(x0 + c)
        step, done = cal.step(f_real(x0 + c), time=0.0)
        if done:
            assert step == 0.0
            break
        c += step
    assert abs(f_real(x0 + c)) <= 0.5
    motions = len(offsets) - 1
    assert motions >= 2 and cal.stats.corrections == motions and cal.stats.hit is False
    assert [t.source for t in cal.tuples] == ["secant"] * motions
    for t, true_offset in zip(cal.tuples, offsets, strict=False):
        assert t.x == pytest.approx(true_offset - offsets[-1])
        assert abs(t.x - true_offset) <= 0.5 / 3.0  # the residual the SNR hides at the root
        assert t.s == pytest.approx(f_real(true_offset))


def test_case1_an_update_at_the_estimates_pose_is_a_hit_and_adds_a_tuple() -> None:
    cal = Calibration(spec(TOLERANCE=(2.0,)))
    cal.start_execution(1)
    assert cal.locate(30.0) == pytest.approx(30.0)  # the bisecting line
    cal.update(30.05, time=2.0)  # within the robot's repeatability
    assert (cal.stats.hit, cal.stats.searches, cal.stats.updates, cal.stats.within_tolerance) == (True, 0, 1, True)
    assert [(t.x, t.s, t.time, t.execution) for t in cal.tuples] == [(30.05, 30.0, 2.0, 1)]


def test_case1_an_update_away_from_the_estimate_is_a_search_even_within_the_tolerance() -> None:
    # The paper's Figure 8: the robot had to search. The old, lenient judgement is kept apart, named for what it is.
    cal = Calibration(spec(TOLERANCE=(2.0,)))
    cal.start_execution(1)
    cal.locate(30.0)
    cal.update(31.5, time=2.0)
    assert (cal.stats.hit, cal.stats.searches, cal.stats.within_tolerance) == (False, 1, True)
    cal.start_execution(2)
    x_est = cal.locate(30.0)
    cal.update(x_est + 3.0, time=3.0)
    assert (cal.stats.hit, cal.stats.searches, cal.stats.within_tolerance) == (False, 1, False)
    assert [t.x for t in cal.tuples] == [31.5, x_est + 3.0]


def test_case1_the_default_tolerance_follows_snr_and_the_estimate_slope() -> None:
    cal = Calibration(spec(SNR=(5.0,), INITIAL=(Symbol("SLOPE"), -0.5)))
    assert cal.tolerance(40.0) == pytest.approx(10.0)  # 5 counts hide 10 mm at 0.5 counts/mm
    steep = Calibration(spec(SNR=(5.0,), INITIAL=(Symbol("SLOPE"), 50.0)))
    assert steep.tolerance(40.0) == 1.0  # floored at 1 mm
    flat = Calibration(spec(SNR=(5.0,), INITIAL=(Symbol("SLOPE"), 0.01)))
    assert flat.tolerance(40.0) == pytest.approx(48.0)  # capped at a tenth of RANGE


def test_case1_a_non_finite_signal_is_an_error() -> None:
    cal = Calibration(spec())
    cal.start_execution(1)
    with pytest.raises(CalibrationError, match="not a number"):
        cal.locate(math.nan)


def test_initial_table_tuples_are_in_s_from_the_start() -> None:
    cal = Calibration(spec(INITIAL=(Symbol("TABLE"), [(10.0, -20.0), (-10.0, 20.0)])))
    assert [(t.x, t.s, t.source) for t in cal.tuples] == [(10.0, -20.0, "initial"), (-10.0, 20.0, "initial")]
    assert cal.locate(-40.0) == pytest.approx(20.0)


def test_window_and_age_restrict_what_the_estimate_sees_not_s() -> None:
    cal = Calibration(spec(WINDOW=(2.0,)))
    cal.start_execution(1)
    for i, (x, s) in enumerate([(10.0, 100.0), (10.0, 20.0), (20.0, 40.0)]):
        cal.locate(s)
        cal.update(x, time=float(i))
    assert len(cal.tuples) == 3
    assert cal.estimate.count == 2
    assert cal.estimate.inverse(20.0) == pytest.approx(10.0)  # slope 2, not the old tuple's 10
    aged = Calibration(spec(AGE=(5.0,)))
    aged.start_execution(1)
    for time, (x, s) in [(0.0, (10.0, 100.0)), (10.0, (10.0, 20.0))]:
        aged.locate(s)
        aged.update(x, time=time)
    aged.now = 12.0
    assert aged.estimate.count == 1
    aged.now = 1.0
    assert aged.estimate.count == 2


def test_case2_a_failed_session_adds_nothing_to_s() -> None:
    cal = Calibration(spec(MODIFIES=(True,), SNR=(1.0,), RANGE=([-10.0, 10.0],), MAXCORRECTIONS=(3.0,)))
    cal.start_execution(1)
    with pytest.raises(CalibrationError, match=r"stuck|MAXCORRECTIONS"):
        for _ in range(10):
            cal.step(50.0, time=0.0)
    assert cal.tuples == [] and cal.session is None


def test_case2_a_first_motion_that_reaches_the_reference_is_a_hit() -> None:
    cal = Calibration(spec(MODIFIES=(True,), SNR=(1.0,)))
    cal.start_execution(1)
    step, done = cal.step(12.0, time=0.0)
    assert (step, done) == (pytest.approx(-12.0), False)
    assert cal.settle(0.4, time=1.0)
    assert cal.stats.hit is True and [(t.x, t.s) for t in cal.tuples] == [(pytest.approx(12.0), 12.0)]


@pytest.mark.parametrize("kind", KINDS)
def test_the_inverse_slope_is_never_zero(kind: str) -> None:
    # Two tuples at one offset with different signals: a flat piece of the inverse.
    est = fit(kind, [5.0, 5.0, 10.0], [4.0, 12.0, 20.0])
    for s in (-30.0, 0.0, 6.0, 8.0, 11.0, 40.0):
        slope = est.inverse_slope(s)
        assert math.isfinite(slope) and abs(slope) > 1e-6


def test_case2_at_reference_agrees_with_the_get_correction_that_ended_the_session() -> None:
    cal = Calibration(spec(MODIFIES=(True,), SNR=(10.0,)))
    cal.start_execution(1)
    step, done = cal.step(9.1, time=0.0)  # within SNR: getCorrection returns HERE
    assert (step, done) == (0.0, True)
    assert cal.settle(10.4, time=0.0)  # a noisier second reading at the same place does not reopen it
    assert not cal.settle(30.0, time=0.0)  # ... once; afterwards a reading is judged again
    step, done = cal.step(30.0, time=0.0)
    assert not done and step != 0.0


def test_a_signal_of_three_or_more_readings_leaves_out_the_highest_and_the_lowest() -> None:
    from rplang.binding import trimmed_mean

    assert trimmed_mean([10.0, 12.0, 11.0, 40.0, 9.0, 11.0, 10.0, 12.0]) == pytest.approx(11.0)  # a spike of 40
    assert trimmed_mean([3.0, 1.0, 100.0]) == 3.0  # the median of three
    assert trimmed_mean([1.0, 4.0]) == 2.5 and trimmed_mean([7.0]) == 7.0  # too few to leave any out
