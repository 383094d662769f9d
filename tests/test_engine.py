"""The engine seam: mapping schema, the paper's linear estimate, Case 1 and Case 2."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rplang.engine.calibration import Calibration, CalibrationError
from rplang.engine.changefn import LinearEstimate
from rplang.engine.spec import LinearCombination, MappingSpec, SpecError, Symbol, build_spec, validate_row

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
    assert (s.estimator, s.initial_slope, s.max_corrections) == ("linear", 1.0, 20)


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


def test_missing_rows_are_named() -> None:
    with pytest.raises(SpecError, match="RANGE"):
        build_spec("M", {k: v for k, v in ROWS.items() if k != "RANGE"})  # type: ignore[misc]


# ---- the paper's estimate --------------------------------------------------------


def test_no_tuples_is_the_initial_line() -> None:
    est = LinearEstimate([], initial_slope=2.0)
    assert est(10) == 20 and est.inverse(20) == 10


def test_interpolation_reproduces_the_tuples_and_the_root() -> None:
    tuples = [(-20.0, 30.0), (10.0, -12.0), (40.0, -30.0)]
    est = LinearEstimate(tuples)
    assert est.inverse(0.0) == 0.0
    for x, s in tuples:
        assert est.inverse(s) == pytest.approx(x)
        assert est(x) == pytest.approx(s)


def test_extrapolation_uses_the_outer_slope() -> None:
    est = LinearEstimate([(10.0, 20.0)])
    assert est.inverse(40.0) == pytest.approx(20.0)
    assert est.inverse(-40.0) == pytest.approx(-20.0)


def test_equal_signals_are_averaged() -> None:
    est = LinearEstimate([(10.0, 5.0), (20.0, 5.0)])
    assert est.inverse(5.0) == pytest.approx(15.0)


@given(st.lists(st.tuples(st.floats(-200, 200), st.floats(-500, 500)), max_size=30), st.floats(-600, 600))
def test_the_inverse_is_always_defined_and_finite(tuples: list[tuple[float, float]], s: float) -> None:
    value = LinearEstimate(tuples).inverse(s)
    assert value == value and abs(value) < float("inf")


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

    x0, c, motions = 7.0, 0.0, 0
    while True:
        c, done = cal.step(f_real(x0 + c), time=0.0)
        if done:
            break
        motions += 1
    assert abs(x0 + c) < 0.5
    assert motions >= 2
    assert len(cal.tuples) == motions
    for t in cal.tuples:
        assert f_real(t.x) == pytest.approx(t.s, abs=1.0)
