"""Case 2: correction sessions over monotone change functions, with and without noise."""

from __future__ import annotations

import itertools
import math
import random

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from changefns import ChangeFunction, change_functions
from rplang.engine.calibration import Calibration
from rplang.engine.changefn import Estimate, fit
from rplang.engine.secant import CorrectionSession, SessionError
from rplang.engine.spec import LinearCombination, MappingSpec

#: Motions a session may need from any start within RANGE, starting from the bisecting line.
BOUND = 12


def run_session(
    f: ChangeFunction, x0: float, snr: float, sigma: float, rng: random.Random, slope: float = 1.0
) -> tuple[CorrectionSession, list[float]]:
    """Drive a session as a program would: read, move, read, ...; return it and the offsets read at."""
    r = f.scale
    session = CorrectionSession(lambda: fit("linear", [], [], slope), snr, (-r, r), max_corrections=50, name="M")
    offsets = []
    while True:
        offsets.append(x0 + session.correction)
        noise = rng.gauss(0.0, sigma) if sigma else 0.0
        if session.observe(f(x0 + session.correction) + noise):
            return session, offsets
        session.next_correction()


@settings(max_examples=300, deadline=None)
@given(
    change_functions(),
    st.floats(-0.95, 0.95),
    st.floats(0.005, 0.05),
    st.sampled_from((0.0, 1.0 / 3.0)),
    st.sampled_from((1.0, -1.0, 0.1, 10.0)),
    st.integers(0, 2**32 - 1).map(random.Random),
)
def test_a_session_converges_within_the_bound_from_any_start(
    f: ChangeFunction, where: float, snr_share: float, noise_share: float, slope: float, rng: random.Random
) -> None:
    r = f.scale
    x0 = where * r
    snr = snr_share * f.min_slope() * r  # the dead band hides at most 5 % of RANGE
    sigma = noise_share * snr  # SNR = 3 sigma, as in the paper's setting
    session, offsets = run_session(f, x0, snr, sigma, rng, slope)
    assert session.done
    assert session.motions <= BOUND
    low, high = session.range
    assert all(low <= reading.correction <= high for reading in session.readings)
    # The object ends within the dead band plus the noise.
    assert abs(f(offsets[-1])) <= snr + 5 * sigma
    # Each tuple's offset is the true one, up to the final residual (which the SNR hides).
    tuples = session.tuples()
    assert len(tuples) == session.motions
    for (x, _), true_offset in zip(tuples, offsets, strict=False):
        assert x == pytest.approx(true_offset - offsets[-1], abs=1e-9)
        assert abs(x - true_offset) <= (snr + 5 * sigma) / f.min_slope() + 1e-9


@given(change_functions(), st.floats(-0.9, 0.9))
def test_without_noise_and_with_the_true_curve_learnt_one_motion_suffices(f: ChangeFunction, where: float) -> None:
    r = f.scale
    grid = [r * (i / 10 - 1) for i in range(21)]
    est = fit("pchip", grid, [f(x) for x in grid])
    snr = 0.02 * f.min_slope() * r
    session = CorrectionSession(lambda: est, snr, (-r, r), 20)
    x0 = where * r
    session.observe(f(x0))
    while not session.observe(f(x0 + session.next_correction())):
        pass
    assert session.motions <= 1


def test_the_secant_step_is_the_papers_when_no_safeguard_applies() -> None:
    # Linear f with slope 2, a guess of slope 1: step 1 from f_est, step 2 is the exact secant root.
    session = CorrectionSession(lambda: fit("linear", [], []), 0.1, (-100, 100), 20)
    x0 = 10.0
    session.observe(2 * x0)
    c1 = session.next_correction()
    assert c1 == pytest.approx(-20.0)
    session.observe(2 * (x0 + c1))
    c2 = session.next_correction()
    assert c2 == pytest.approx(-10.0)
    assert session.observe(2 * (x0 + c2))
    assert session.tuples() == [pytest.approx((10.0, 20.0)), pytest.approx((-10.0, -20.0))]


def test_a_flat_secant_falls_back_to_the_estimate_slope() -> None:
    # Two readings within SNR of each other: the secant slope would be noise.
    session = CorrectionSession(lambda: fit("linear", [], [], initial_slope=2.0), 5.0, (-100, 100), 20)
    session.observe(40.0)
    c1 = session.next_correction()
    assert c1 == pytest.approx(-20.0)
    session.observe(38.0)  # |Δs| = 2 <= SNR
    assert session.next_correction() == pytest.approx(-20.0 - 38.0 / 2.0)


def test_once_bracketed_the_steps_stay_in_the_bracket() -> None:
    f = ChangeFunction("gp2d12", 3.0, 50.0)
    session = CorrectionSession(lambda: fit("linear", [], [], initial_slope=0.2), 0.01, (-50, 50), 40)
    x0 = 30.0
    session.observe(f(x0))
    brackets = []
    while not session.observe(f(x0 + session.next_correction())):
        if session._bracket is not None:
            (a, _), (b, _) = session._bracket
            brackets.append((min(a, b), max(a, b)))
    assert brackets, "the overshooting first step should bracket the root"
    for (lo0, hi0), (lo1, hi1) in itertools.pairwise(brackets):
        assert lo0 <= lo1 and hi1 <= hi0  # the bracket only ever shrinks
    assert abs(x0 + session.correction) < 0.01


# ---- adversarial readings: a clear error, never NaN, never endless ---------------------


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_reading_is_an_error(bad: float) -> None:
    session = CorrectionSession(lambda: fit("linear", [], []), 1.0, (-10, 10), 20, name="Rot")
    with pytest.raises(SessionError, match="Rot: the signal is not a number"):
        session.observe(bad)


@given(st.floats(-1e6, 1e6).filter(lambda v: abs(v) > 1), st.sampled_from(("linear", "isotonic", "pchip")))
def test_a_signal_that_never_moves_ends_in_an_error(value: float, kind: str) -> None:
    est = fit(kind, [5.0, -5.0], [7.0, -7.0])
    session = CorrectionSession(lambda: est, 1.0, (-10, 10), 20, name="Rot")
    steps = 0
    with pytest.raises(SessionError, match="Rot: "):
        while not session.observe(value):
            c = session.next_correction()
            assert math.isfinite(c) and -10 <= c <= 10
            steps += 1
            assert steps <= 20
    assert session.tuples() == []


@given(st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=40))
def test_arbitrary_readings_never_give_nan_or_an_endless_session(readings: list[float]) -> None:
    session = CorrectionSession(lambda: fit("isotonic", [1.0, 2.0], [3.0, 5.0]), 0.5, (-30, 30), 10)
    try:
        for value in readings:
            if session.observe(value):
                break
            c = session.next_correction()
            assert math.isfinite(c) and -30 <= c <= 30
    except SessionError as error:
        assert str(error)
    assert session.motions <= 10
    assume(session.done)
    assert all(math.isfinite(x) and math.isfinite(s) for x, s in session.tuples())


def test_a_tiny_snr_near_the_root_is_not_mistaken_for_a_collapsed_bracket() -> None:
    # Found by the property above: SNR 0.001 on a 10-wide RANGE; the last bracketed step is legitimately short.
    f = ChangeFunction("arctan", 0.2, 5.0)
    session, _ = run_session(f, 1.875, 0.005859375 * f.min_slope() * 5, 0.0, random.Random(0), slope=0.1)
    assert session.done and session.motions <= BOUND


def test_a_session_that_opens_within_the_snr_never_fits_and_one_that_moves_fits_once() -> None:
    """Issue 20: f_est is made at the first step that needs it, so a session ending in the dead band costs no refit
    — through a live calibration too, whose S grew since its last fit."""
    fits = []

    def fit_now() -> Estimate:
        fits.append(1)
        return fit("isotonic", [1.0, 2.0], [3.0, 5.0])

    quiet = CorrectionSession(fit_now, 1.0, (-10, 10), 20)
    assert quiet.observe(0.5) and quiet.tuples() == [] and fits == []
    moving = CorrectionSession(fit_now, 1.0, (-10, 10), 20)
    assert not moving.observe(4.0)
    moving.next_correction()
    moving.observe(3.0)
    moving.next_correction()
    assert len(fits) == 1 and moving.f_est() is moving.f_est()

    spec = MappingSpec(
        name="Rotation", position="p", kind="ROTATION", axis="Z", sensors=LinearCombination((("S1", 1.0),)),
        snr=5.0, modifies=True, range=(-10.0, 10.0), estimator="isotonic",
    )  # fmt: skip
    calibration = Calibration(spec)
    assert calibration.step(40.0, 0.0)[1] is False and calibration.step(2.0, 1.0)[1] is True  # fitted, then a tuple
    fitted = calibration._fitted_version
    assert fitted != calibration.data.version  # S grew at the close
    calibration.start_execution(2)
    assert calibration.step(3.0, 2.0) == (0.0, True) and calibration._fitted_version == fitted  # no refit
    calibration.start_execution(3)
    assert calibration.step(30.0, 3.0)[1] is False and calibration._fitted_version == calibration.data.version
