"""The isotonic fit kept as FORGET's window slides (engine/sliding.py): the batch fit's, and a pure function of S."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rplang.engine.calibration import FORGOTTEN, SLIDES_UP_TO, Calibration
from rplang.engine.changefn import REFERENCE_WEIGHT, HybridEstimate, IsotonicEstimate, _isotonic_knots, _slope_segment
from rplang.engine.dataset import DataSet
from rplang.engine.sliding import SlidingIsotonic
from rplang.engine.spec import LinearCombination, MappingSpec


def stream(seed: int, n: int, grid_mm: float, turns: bool) -> tuple[list[float], list[float]]:
    """Tuples of a 1/distance sensor with noise; on a grid (tied offsets), some at 0 (tied with the root);
    ``turns``: the curve's sign flips every 150 tuples (the fit's direction with it)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-240, 240, n)
    if grid_mm:
        x = np.round(x / grid_mm) * grid_mm
        x[rng.random(n) < 0.1] = rng.choice([0.0, -0.0])
        x[rng.random(n) < 0.05] += 1e-10  # within KNOT_RESOLUTION of the grid: a chain of tied offsets
    s = 60000 / (360 + x) - 60000 / 360 + rng.normal(0, 6, n)
    if grid_mm:
        s = np.round(s * 6) / 6  # quantised signals: blocks whose means tie but for rounding
    if turns:
        s = np.where((np.arange(n) // 150) % 2 == 1, -s, s)
    return x.tolist(), s.tolist()


@settings(max_examples=60, deadline=None)
@given(
    st.integers(0, 2**32 - 1),
    st.integers(1, 1100),
    st.sampled_from((0.97, 0.9, 1.0)),
    st.sampled_from((454, 100, 7)),
    st.sampled_from((0.0, 20.0, 240.0)),
    st.booleans(),
)
def test_the_sliding_fit_is_a_rebuild_bit_for_bit_and_the_batch_fit_to_rounding(
    seed: int, n: int, factor: float, window: int, grid_mm: float, turns: bool
) -> None:
    xs, ss = stream(seed, n, grid_mm, turns)
    if factor < 1:  # as a calibration bounds it: tuples weighing less than FORGOTTEN are out
        window = min(window, math.ceil(math.log(FORGOTTEN) / math.log(factor)))
    data = DataSet()
    live = SlidingIsotonic(factor, window, REFERENCE_WEIGHT, 1.0)
    asks = np.random.default_rng(seed + 1).random(n) < 0.3  # asked after some tuples only, as a live run asks
    for i, (x, s) in enumerate(zip(xs, ss, strict=True)):
        data.append(x, s, float(i), "update", i)
        if not (asks[i] or i == n - 1):
            continue
        kx, ks, increasing = (list(k) if isinstance(k, list) else k for k in live.knots(data))
        size = len(data)
        # Bit for bit: a state built from scratch at |S| with the same anchor (what a restored S builds).
        rebuilt = live.rebuilt(data, size - size % live.every)
        assert rebuilt.knots(data) == (kx, ks, increasing)
        assert rebuilt._w == live._w  # the tuples' and the root's weights (a step's root: 10 times its tuple's)
        # To rounding: the batch fit (weights anchored at the newest tuple, numpy's sums).
        view = data.view(window)
        w = factor ** np.arange(len(view) - 1, -1, -1, dtype=float)
        bx, bs, batch_increasing = _isotonic_knots(view.x, view.s, w, 1.0)
        assert batch_increasing == increasing and len(bx) == len(kx)
        np.testing.assert_allclose(kx, bx, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(ks, bs, rtol=1e-9, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(1, 900), st.sampled_from((0.0, 20.0)), st.booleans())
def test_a_fit_continued_from_any_size_is_the_unsplit_fit(seed: int, split: int, grid_mm: float, turns: bool) -> None:
    """A run continued from the store: a fresh state given S at any size gives the live state's knots, bit for bit."""
    xs, ss = stream(seed, 1000, grid_mm, turns)
    data = DataSet()
    live = SlidingIsotonic(0.97, 454, REFERENCE_WEIGHT, 1.0)
    for i, (x, s) in enumerate(zip(xs, ss, strict=True)):
        data.append(x, s, float(i), "update", i)
        live.knots(data)
        if i + 1 == split:
            restored = DataSet()
            restored.extend(list(data))
            fresh = SlidingIsotonic(0.97, 454, REFERENCE_WEIGHT, 1.0)
            assert fresh.knots(restored) == live.knots(data)
    fresh = SlidingIsotonic(0.97, 454, REFERENCE_WEIGHT, 1.0)
    assert fresh.knots(data) == live.knots(data)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 300), st.sampled_from((0.97, 0.9)), st.sampled_from((454, 20, 3)))
def test_the_root_s_weight_left_unrepaired_only_where_it_is_a_block_of_its_own(
    seed: int, n: int, factor: float, window: int
) -> None:
    """The root's new weight repairs nothing where the root is a block alone (its mean 0.0 whatever it weighs):
    after every tuple the state is the rebuild's, with tuples at and beside the root's offset (within RESOLUTION
    and just beyond it), signals of ±0.0 and of either sign beside it, so that the root pools and unpools."""
    rng = np.random.default_rng(seed)
    xs = rng.choice([0.0, -0.0, 1e-10, -1e-10, 3e-9, -3e-9, 5.0, -5.0, 20.0, -20.0, 100.0], n).tolist()
    ss = (rng.choice([0.0, -0.0, 1.0, -1.0], n) * rng.integers(1, 4, n)).tolist()
    data = DataSet()
    live = SlidingIsotonic(factor, window, REFERENCE_WEIGHT, 1.0)
    for i, (x, s) in enumerate(zip(xs, ss, strict=True)):
        data.append(x, s, float(i), "update", i)
        knots = tuple(list(k) if isinstance(k, list) else k for k in live.knots(data))
        rebuilt = live.rebuilt(data, len(data) - len(data) % live.every).knots(data)
        assert repr(rebuilt) == repr(knots)  # to the sign of a zero (== takes -0.0 for 0.0)


def _calibration(estimator: str, forget: float = 0.97, modifies: bool = False) -> Calibration:
    spec = MappingSpec(
        name="Distance", position="p", kind="TRANSLATION", axis="X", sensors=LinearCombination((("S1", 1.0),)),
        snr=5.0, modifies=modifies, range=(-240.0, 240.0), estimator=estimator, forget=forget,
    )  # fmt: skip
    return Calibration(spec)


def test_a_live_calibration_keeps_the_window_s_fit_and_a_restored_one_fits_the_same_bits() -> None:
    xs, ss = stream(5, 700, 20.0, False)
    live = _calibration("isotonic")
    estimates = []
    for i, (x, s) in enumerate(zip(xs, ss, strict=True)):
        live.add(x, s, float(i), "update")
        if i % 2:  # two tuples between asks at times, as a Case 2 session's close adds several
            continue
        estimate = live.estimate
        assert isinstance(estimate, IsotonicEstimate) and estimate.count == min(i + 1, 454)
        estimates.append(estimate)
        if i % 97 == 0:
            restored = _calibration("isotonic")
            restored.data.extend(live.tuples)
            again = restored.estimate
            assert again.knots_x.tobytes() == estimate.knots_x.tobytes()
            assert again.knots_s.tobytes() == estimate.knots_s.tobytes()
            assert [again.inverse(v) for v in (-40.0, 3.0, 70.0)] == [estimate.inverse(v) for v in (-40.0, 3.0, 70.0)]
    # An estimate handed out earlier (a Case 2 session holds one) is not changed by later repairs.
    first = estimates[50]
    assert first.count == 101 and len(first.knots_x) < len(estimates[-1].knots_x)


def test_only_a_bounded_window_slides() -> None:
    """S unbounded (FORGET 1, no WINDOW) is refitted in batch, and Case 2 (its secant reads the piecewise-constant
    inverse slope, where a knot's last bit picks a segment) too; the hybrid's prior is never kept so."""
    assert _calibration("isotonic", forget=1.0)._sliding is None
    assert _calibration("isotonic", modifies=True)._sliding is None
    wide = dataclasses.replace(_calibration("isotonic", forget=1.0).spec, window=SLIDES_UP_TO + 1)
    assert Calibration(wide)._sliding is None  # its lists would outweigh the batch refit's arrays
    assert Calibration(dataclasses.replace(wide, window=SLIDES_UP_TO))._sliding is not None
    assert _calibration("linear")._sliding is None
    hybrid = _calibration("hybrid")
    assert hybrid._sliding is not None
    xs, ss = stream(2, 60, 0.0, False)
    for i, (x, s) in enumerate(zip(xs, ss, strict=True)):
        hybrid.add(x, s, float(i), "update")
        estimate = hybrid.estimate
        assert isinstance(estimate, HybridEstimate)
        assert estimate.fitted


def test_a_window_whose_weights_would_underflow_is_refused() -> None:
    SlidingIsotonic(0.97, 454, 10.0, 1.0)  # FORGET's window at its default: 20 bits
    with pytest.raises(ValueError, match="leave"):
        SlidingIsotonic(0.5, 1000, 10.0, 1.0)  # 1,000 bits


@pytest.mark.parametrize("kind", [IsotonicEstimate, HybridEstimate])
@pytest.mark.parametrize("count", [17.0, -13.0, 0.5, 2500.0])
def test_a_reading_on_a_knot_reads_the_right_hand_slope_whatever_the_knot_s_last_bit(
    kind: type[IsotonicEstimate] | type[HybridEstimate], count: float
) -> None:
    """A whole-count reading on a knot of tuples read at that count: the knot 1-4 ulps above, on, or below it
    (a batch refit's rounding against the sliding fit's) gives the same slope, the right-hand segment's."""
    below, above = count - 3.0, count + 2.0  # the neighbouring knots' signals
    right = 30.0 / (above - count)  # dx/ds from the knot on; the left-hand segment's is 20 / 3
    for knot in (count, *_ulps_around(count, 4)):
        estimate = kind.from_knots([-30.0, 0.0, 20.0, 50.0], [below - 1.0, below, knot, above], True, 9)
        assert math.isclose(estimate.inverse_slope(count), right, rel_tol=1e-12), knot
    # A reading that is not on the knot keeps its own segment, however near (a millionth of a count).
    estimate = kind.from_knots([-30.0, 0.0, 20.0, 50.0], [below - 1.0, below, count, above], True, 9)
    assert math.isclose(estimate.inverse_slope(count - 1e-6), 20.0 / (count - below), rel_tol=1e-12)


def _ulps_around(value: float, ulps: int) -> list[float]:
    """``value`` moved 1 … ``ulps`` units in the last place either way."""
    out = []
    for toward in (math.inf, -math.inf):
        moved = value
        for _ in range(ulps):
            moved = math.nextafter(moved, toward)
            out.append(moved)
    return out


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from((0.97, 0.9)), st.integers(30, 600))
def test_the_sliding_and_the_batch_fit_read_one_segment_at_every_whole_count(seed: int, factor: float, n: int) -> None:
    """Whole-count signals on a grid of offsets (as a Case 2 session's tuples are): at every count and half count
    (readings, and the means of two) the sliding fit's inverse slope reads the batch refit's segment — their knots
    differ in last bits, and a reading on a knot must not take another segment for it."""
    rng = np.random.default_rng(seed)
    x = np.round(rng.uniform(-10, 10, n), 1)
    s = np.round(8.0 * x + rng.normal(0, 3, n))
    window = math.ceil(math.log(FORGOTTEN) / math.log(factor))
    data = DataSet()
    for i, (xi, si) in enumerate(zip(x.tolist(), s.tolist(), strict=True)):
        data.append(xi, si, float(i), "secant", i)
    _, ks, increasing = SlidingIsotonic(factor, window, REFERENCE_WEIGHT, 1.0).knots(data)
    view = data.view(window)
    _, bs, batch_increasing = _isotonic_knots(view.x, view.s, factor ** np.arange(len(view) - 1, -1, -1.0), 1.0)
    assert increasing == batch_increasing and len(ks) == len(bs)
    step = 1 if increasing else -1
    sliding, batch = ks[::step], bs[::step].tolist()  # the inverse's signals, ascending
    for reading in np.arange(-100.0, 100.5, 0.5).tolist():
        assert _slope_segment(sliding, reading, True) == _slope_segment(batch, reading, True), reading
