"""The calibration binding's fast paths give what the plain computations give, bit for bit."""

from __future__ import annotations

import math
import struct
from collections import deque

from hypothesis import given
from hypothesis import strategies as st

from rplang.binding import combination_mean, trimmed_mean
from rplang.engine.record import ExecutionStats
from rplang.report import TARGET, WINDOW, _Tally

readings = st.one_of(st.floats(allow_nan=False, allow_infinity=False, width=64), st.sampled_from([0.0, -0.0]))
coefficients = st.sampled_from([1.0, -1.0, 0.5, 2.0, -0.0])


class _Scripted:
    """Answers read(name) from a script, in order, and keeps which sensor was asked."""

    def __init__(self, values: list[float]) -> None:
        self.values, self.asked = iter(values), []

    def read(self, name: str) -> float:
        self.asked.append(name)
        return next(self.values)


def _bits(x: float) -> bytes:
    return struct.pack("<d", x)


@given(st.lists(st.tuples(st.sampled_from(["S1", "S2", "S3"]), coefficients), min_size=1, max_size=3),
       st.integers(1, 9), st.data())  # fmt: skip
def test_combination_mean_gives_the_sums_trimmed_mean(terms, samples, data):
    values = data.draw(st.lists(readings, min_size=samples * len(terms), max_size=samples * len(terms)))
    fused, plain = _Scripted(values), _Scripted(values)
    mean = combination_mean(fused, terms, samples)()  # type: ignore[arg-type]  # the readings and mean in one
    theirs = _plain_trimmed_mean([sum(k * plain.read(name) for name, k in terms) for _ in range(samples)])
    assert fused.asked == plain.asked  # the same sensors, in the same order
    assert _bits(mean) == _bits(theirs) or (math.isnan(mean) and math.isnan(theirs))


def test_one_reading_is_its_own_mean_to_the_bit():
    # SAMPLES 1 skips the list, sort and sum: a zero of either sign, and the sum of two, come out as sum() has them
    for k1, k2 in ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-0.0, 1.0), (2.0, -0.5)):
        for a, b in ((-0.0, -0.0), (-0.0, 0.0), (0.0, -0.0), (5.0, 5.0), (-1e-300, 1e-300), (1e308, 1e308)):
            for terms, values in (([("S1", k1)], [a]), ([("S1", k1), ("S2", k2)], [a, b])):
                mean = combination_mean(_Scripted(values), terms, 1)()  # type: ignore[arg-type]
                plain = _Scripted(values)
                assert _bits(mean) == _bits(_plain_trimmed_mean([sum(k * plain.read(n) for n, k in terms)]))


def _plain_trimmed_mean(values: list[float]) -> float:
    """The trimmed mean as first written: fewer than three readings summed as they came, unsorted."""
    if len(values) < 3:
        return sum(values) / len(values)
    return sum(sorted(values)[1:-1]) / (len(values) - 2)


@given(st.lists(readings, min_size=1, max_size=9))
def test_trimmed_mean_sorts_few_readings_without_changing_a_bit(values):
    # one or two readings are summed sorted (one rule for every n): the bits of the unsorted sum, -0.0 included
    assert _bits(trimmed_mean(values)) == _bits(_plain_trimmed_mean(values)) or math.isnan(trimmed_mean(values))


def test_two_readings_keep_the_sign_of_a_zero_either_way():
    for values in ([-0.0, -0.0], [0.0, -0.0], [-0.0, 0.0], [-0.0, 1e-300], [1e308, 1e308]):
        assert _bits(trimmed_mean(values)) == _bits(_plain_trimmed_mean(values))


@given(st.lists(st.booleans(), max_size=80))
def test_rolling_window_reached_where_the_sum_says(hits):
    tally, recent, reached = _Tally(), deque(maxlen=WINDOW), None
    for number, hit in enumerate(hits, start=1):
        tally.add(number, ExecutionStats(case=1, hit=hit))
        recent.append(hit)
        if reached is None and len(recent) == WINDOW and sum(recent) >= math.ceil(TARGET * WINDOW):
            reached = number
        assert tally.recent_hits == sum(recent)
    assert tally.reached_at == reached


_CALLED_THROUGH_PARAMETERS = """
FUNCTION correctionOf(m) {
  RETURN getCorrection(m);
}

PROCEDURE found(m, at) {
  update(m, at);
}
"""


def test_a_call_naming_its_mapping_decides_as_one_through_a_parameter():
    # getCorrection(Distance) runs the mapping's bound calls; getCorrection(m) looks m up at every call
    from pathlib import Path

    from rplang.api import load_source, run
    from rplang.backends.sim import SimBackend

    text = (Path(__file__).parents[1] / "programs" / "pickup_rod.rp").read_text(encoding="utf-8")
    indirect = text.replace("getCorrection(Distance);", "correctionOf(Distance);").replace(
        "update(Distance, HERE);", "found(Distance, HERE);"
    )
    assert indirect != text
    reports = [
        run(load_source(source, "pickup_rod.rp", backend=SimBackend(seed=3)), 30, out=lambda _: None).to_json()
        for source in (text, indirect + _CALLED_THROUGH_PARAMETERS)
    ]
    assert reports[0]["calibrations"] == reports[1]["calibrations"]
    assert [e["mappings"] for e in reports[0]["executions"]] == [e["mappings"] for e in reports[1]["executions"]]


def test_update_of_a_case_2_mapping_is_refused_at_the_call_by_either_path(run_text):
    head = """POSE p = {x: 600, y: 0, z: 150, a: 0, b: 180, c: 0};
MAPPING M { POSITION p; DIMENSION ROTATION Z; SENSORS Sensor1; SNR 5; MODIFIES TRUE; RANGE [-10, 10]; REFERENCE 0; }
"""
    direct = run_text(head + "PROGRAM main() {\n  update(M, HERE);\n}\n")
    through = run_text(head + "PROCEDURE found(m) {\n  update(m, HERE);\n}\nPROGRAM main() {\n  found(M);\n}\n")
    (one,), (other,) = direct.report.failed, through.report.failed
    assert one.error is not None and other.error is not None
    assert "update(M, ...) is for mappings with MODIFIES FALSE" in one.error
    assert one.error.split(": ", 1)[1] == other.error.split(": ", 1)[1]  # the same message
    assert one.error.startswith("test.rp:4:") and other.error.startswith("test.rp:4:")  # at the call


def test_a_case_2_correction_read_in_a_guarded_motion_is_made_from_the_pose_after_the_reading() -> None:
    """A reading inside ``MOVE … UNTIL`` moves the tool (the motion goes on while the sensor samples): the
    correction is made from where the reading left it, so ``getCorrection(Turn).z == HERE.z`` holds at the first
    check. Made from the pose before the reading (a review caught it), the guard never held: reached, unmet."""
    from pathlib import Path

    from rplang.api import load_source, run
    from rplang.backends.sim import SimBackend

    program = Path(__file__).resolve().parents[1] / "programs" / "corrective_loop.rp"
    loop = "  MOVE LIN p_hold;\n  DO {"
    guarded = "  MOVE LIN p_grasp + {z: 5};\n  MOVE LIN p_hold UNTIL getCorrection(Turn).z == HERE.z;\n" + loop
    source = program.read_text()
    assert loop in source
    backend = SimBackend(program.with_suffix(".cell.toml"), seed=3)
    loaded = load_source(source.replace(loop, guarded), str(program), backend=backend)
    report = run(loaded, 3, out=lambda _: None)
    assert [record.warnings for record in report.executions] == [[], [], []]
