"""Issue 17: n-D mappings — the language's shapes, Broyden sessions, the n-D estimate, the plate task."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rplang.engine.broyden import BroydenSession
from rplang.engine.ndcalibration import NdCalibration
from rplang.engine.ndchangefn import LocalLinearEstimate, RbfEstimate, initial_jacobian
from rplang.engine.secant import SessionError
from rplang.engine.spec import COMMA, Symbol, build_spec, spec_from_json, spec_to_json
from rplang.testing import RpTester

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"
CELL = PROGRAMS / "locate_part.cell.toml"


def rp_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, timeout=120)


def check(text: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    program = tmp_path / "part.rp"
    program.write_text(text)
    return rp_cli("check", "--cell", str(CELL), str(program))


MAPPING = """
POSE p = {{x: 600, y: 0, z: 130, a: 0, b: 180, c: 0}};
MAPPING Part {{
  POSITION p;
  DIMENSION {dimension};
  SENSORS {sensors};
  SNR {snr};
  MODIFIES TRUE;
  RANGE {range};
}}
PROGRAM t() {{ MOVE getCorrection(Part); }}
"""


def _program(**rows: str) -> str:
    defaults = {
        "dimension": "TRANSLATION X, TRANSLATION Y, ROTATION Z",
        "sensors": "Sensor1, Sensor2, Sensor3",
        "snr": "4",
        "range": "[-30, 30], [-30, 30], [-8, 8]",
    }
    return MAPPING.format(**{**defaults, **rows})


def _nd_rows(**rows: object) -> dict[str, tuple[object, ...]]:
    x, y, z = (Symbol(a) for a in "XYZ")
    t, r = Symbol("TRANSLATION"), Symbol("ROTATION")
    base: dict[str, tuple[object, ...]] = {
        "POSITION": (Symbol("p"),),
        "DIMENSION": (t, x, COMMA, t, y, COMMA, r, z),
        "SENSORS": (Symbol("S1"), COMMA, Symbol("S2"), COMMA, Symbol("S3")),
        "SNR": (4.0,),
        "MODIFIES": (True,),
        "RANGE": ([-30.0, 30.0], COMMA, [-30.0, 30.0], COMMA, [-8.0, 8.0]),
    }
    base.update({k.upper(): v for k, v in rows.items()})  # type: ignore[misc]
    return base


# ---- the language ------------------------------------------------------------------------------


def test_an_nd_mapping_checks_and_its_groups_become_the_spec(tmp_path: Path) -> None:
    assert check(_program(snr="4, 4, 6"), tmp_path).returncode == 0
    spec = build_spec("Part", _nd_rows(SNR=(4.0, COMMA, 4.0, COMMA, 6.0)))  # type: ignore[arg-type]
    assert spec.is_nd
    assert spec.dimensions == (("TRANSLATION", "X"), ("TRANSLATION", "Y"), ("ROTATION", "Z"))
    assert [str(s) for s in spec.signals] == ["S1", "S2", "S3"]
    assert spec.snrs == (4.0, 4.0, 6.0) and spec.ranges == ((-30, 30), (-30, 30), (-8, 8))
    assert spec.units == ("mm", "mm", "deg")
    # one value stands for every sensor expression or dimension
    spec = build_spec("Part", _nd_rows(RANGE=([-5.0, 5.0],)))  # type: ignore[arg-type]
    assert spec.ranges == ((-5, 5),) * 3 and spec.snrs == (4.0,) * 3


@pytest.mark.parametrize(
    ("rows", "message", "column"),
    [
        ({"sensors": "Sensor1, Sensor2"}, "Part: 3 dimensions but 2 sensor expressions", 9),
        ({"snr": "4, 4"}, "Part: 2 SNR values for 3 sensor expressions", 9),
        ({"range": "[-30, 30], [-8, 8]"}, "Part: 2 RANGE intervals for 3 dimensions", 9),
        ({"dimension": "TRANSLATION X, TRANSLATION X, ROTATION Z"}, "DIMENSION names a degree of freedom twice", 9),
        ({"dimension": "TRANSLATION X, TRANSLATION W, ROTATION Z"}, "DIMENSION: expected the axis X, Y or Z", 40),
        ({"snr": "4; REFERENCE 300"}, "Part: REFERENCE gives one s_ref, an n-D mapping has one per sensor", 9),
    ],
)
def test_an_nd_mapping_of_wrong_shapes_gets_one_clear_message(
    tmp_path: Path, rows: dict[str, str], message: str, column: int
) -> None:
    result = check(_program(**rows), tmp_path)
    assert result.returncode == 65
    assert message in result.stderr
    assert f":{column}: error" in result.stderr
    assert "Traceback" not in result.stderr


def test_a_comma_in_a_row_that_takes_one_value_group_is_an_error(tmp_path: Path) -> None:
    result = check(_program().replace("MODIFIES TRUE;", "MODIFIES TRUE, FALSE;"), tmp_path)
    assert result.returncode == 65 and "MODIFIES: expected one value group" in result.stderr


def test_a_one_dimensional_spec_keeps_its_json_and_an_nd_one_round_trips() -> None:
    one = build_spec(
        "D",
        {"POSITION": (Symbol("p"),), "DIMENSION": (Symbol("TRANSLATION"), Symbol("X")), "SENSORS": (Symbol("S1"),),
         "SNR": (5.0,), "MODIFIES": (False,), "RANGE": ([-240.0, 240.0],)},
    )  # fmt: skip
    data = spec_to_json(one)
    assert not one.is_nd
    assert not {"dimensions", "signals", "snrs", "ranges", "initial_slopes"} & set(data)  # stores see no change
    assert spec_from_json(data) == one
    nd = build_spec("Part", _nd_rows(INITIAL=(Symbol("SLOPE"), [1.0, 1.0, 5.0])))  # type: ignore[arg-type]
    assert nd.initial_slopes == (1.0, 1.0, 5.0)
    assert spec_from_json(json.loads(json.dumps(spec_to_json(nd)))) == nd


# ---- the n-D estimate --------------------------------------------------------------------------

A = np.array([[2.0, 0.3, -1.0], [-0.5, 1.5, 2.0], [0.2, -0.4, 6.0]])  # counts per mm, mm, deg


def test_with_no_tuple_the_estimate_is_the_initial_line() -> None:
    prior = initial_jacobian(3, 3, [1.0, 2.0, 5.0])
    est = LocalLinearEstimate(np.zeros((0, 3)), np.zeros((0, 3)), [1, 1, 1], prior)
    assert np.allclose(est.jacobian([3.0, -2.0, 1.0]), prior)
    assert np.allclose(est.inverse([3.0, -2.0, 10.0]), [3.0, -1.0, 2.0])


@pytest.mark.parametrize("kind", [LocalLinearEstimate, RbfEstimate])
def test_the_estimate_learns_a_linear_change_function(kind: type[LocalLinearEstimate]) -> None:
    rng = np.random.default_rng(3)
    x = rng.uniform(-20, 20, (60, 3))
    est = kind(x, x @ A.T, [1, 1, 1], initial_jacobian(3, 3, 1.0))
    for probe in rng.uniform(-15, 15, (10, 3)):
        assert np.allclose(est.inverse(A @ probe), probe, atol=0.2)
    assert np.allclose(est.jacobian(A @ [5.0, 5.0, 1.0]), A, atol=0.05)


def test_more_sensor_expressions_than_dimensions_are_solved_by_least_squares() -> None:
    tall = np.vstack([A, [[1.0, 1.0, 0.0]]])  # four signals, three dimensions
    rng = np.random.default_rng(4)
    x = rng.uniform(-20, 20, (80, 3))
    est = LocalLinearEstimate(x, x @ tall.T, [1, 1, 1, 1], initial_jacobian(4, 3, 1.0))
    assert np.allclose(est.inverse(tall @ [4.0, -3.0, 2.0]), [4.0, -3.0, 2.0], atol=0.2)


# ---- Broyden sessions --------------------------------------------------------------------------


def _rotation(angle: float, axis: int) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    i, j = [k for k in range(3) if k != axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _session(
    truth: np.ndarray, start: np.ndarray, prior: np.ndarray, noise: float, seed: int, limit: float = 40.0
) -> tuple[BroydenSession, list[np.ndarray]]:
    """One session against s = truth-map(offset), noisy; returns it and every correction it moved to."""
    rng = np.random.default_rng(seed)
    snr = np.full(3, max(1.0, 4 * noise))
    est = LocalLinearEstimate(np.zeros((0, 3)), np.zeros((0, 3)), snr, prior)
    session = BroydenSession(lambda: est, snr, np.array([[-limit, limit]] * 3), 40, "Part")
    c, visited = np.zeros(3), []

    def f(x: np.ndarray) -> np.ndarray:
        return truth @ x + 0.02 * truth @ (x * np.abs(x)) / 10  # mild non-linearity, monotone along each axis

    while not session.observe(f(start + c) + rng.normal(0, noise, 3)):
        c = session.next_correction()
        visited.append(c)
    return session, visited


@settings(max_examples=40, deadline=None)
@given(
    angles=st.tuples(*(st.floats(-0.6, 0.6) for _ in range(3))),
    scales=st.tuples(*(st.floats(0.5, 8.0) for _ in range(3))),
    start=st.tuples(*(st.floats(-20, 20) for _ in range(3))),
    seed=st.integers(0, 10_000),
)
def test_broyden_converges_on_smooth_maps_within_a_bound_with_clamped_finite_steps(
    angles: tuple[float, float, float], scales: tuple[float, float, float], start: tuple[float, ...], seed: int
) -> None:
    truth = _rotation(angles[0], 0) @ _rotation(angles[1], 1) @ _rotation(angles[2], 2) @ np.diag(scales)
    session, visited = _session(truth, np.array(start), initial_jacobian(3, 3, 1.0), noise=0.3, seed=seed)
    assert session.done and session.motions <= 30
    assert all(np.isfinite(c).all() and (np.abs(c) <= 40.0).all() for c in visited)
    tuples = session.tuples()
    assert len(tuples) == session.motions
    if not tuples:  # the start read within SNR of the reference: nothing to correct
        assert (np.abs(truth @ np.array(start)) <= 1.2 + 1.5).all()
        return
    # the stack: the offset at reading i is c_i - c_final, so the first tuple's offset is the start, found
    first_offset, first_signal = tuples[0]
    moves = [c for i, c in enumerate(visited) if i == 0 or not np.array_equal(c, visited[i - 1])]  # no pauses
    for (offset, _), c in zip(tuples[1:], moves, strict=False):  # the stack's offsets differ as the motions
        assert np.allclose(offset - first_offset, c)
    assert np.linalg.norm(first_offset - np.array(start)) < 3 * 1.2 / min(scales) + 1.0
    assert np.isfinite(first_signal).all()


def test_a_sign_flipped_initial_jacobian_recovers() -> None:
    truth = np.diag([2.0, 2.0, 6.0])
    session, visited = _session(truth, np.array([10.0, -8.0, 3.0]), -initial_jacobian(3, 3, 1.0), 0.2, seed=1)
    assert session.done and session.motions <= 12
    assert np.allclose(visited[-1], [-10.0, 8.0, -3.0], atol=1.5)


def test_a_singular_initial_jacobian_recovers_or_fails_naming_the_mapping() -> None:
    truth = np.diag([2.0, 2.0, 6.0])
    singular = np.diag([1.0, 1.0, 0.0])  # the prior says no signal sees the turn
    try:
        session, _ = _session(truth, np.array([5.0, 5.0, 2.0]), singular, 0.2, seed=2)
    except SessionError as error:
        assert "Part" in str(error)
    else:
        assert session.done


def test_a_step_beyond_range_is_clamped_and_a_range_too_narrow_fails_clearly() -> None:
    truth = np.diag([2.0, 2.0, 6.0])
    with pytest.raises(SessionError, match=r"Part: the signals did not reach the reference .* is RANGE wide enough"):
        _session(truth, np.array([15.0, 0.0, 0.0]), initial_jacobian(3, 3, 1.0), 0.2, seed=3, limit=5.0)
    with pytest.raises(SessionError, match=r"Part: the correction is stuck at \(-5, 0, 0\)"):  # no noise: no motion
        _session(truth, np.array([15.0, 0.0, 0.0]), initial_jacobian(3, 3, 1.0), 0.0, seed=3, limit=5.0)


def test_a_reading_that_is_not_a_number_ends_the_session() -> None:
    est = LocalLinearEstimate(np.zeros((0, 2)), np.zeros((0, 2)), [1, 1], np.eye(2))
    session = BroydenSession(lambda: est, np.ones(2), np.array([[-5.0, 5.0]] * 2), 10, "Part")
    with pytest.raises(SessionError, match="not a number"):
        session.observe(np.array([np.nan, 1.0]))


# ---- the n-D calibration, Case 1 -----------------------------------------------------------------


def test_case_1_locates_updates_and_gets_right_as_tuples_come() -> None:
    rows = _nd_rows(MODIFIES=(False,), SNR=(0.5,))
    cal = NdCalibration(build_spec("Part", rows))  # type: ignore[arg-type]
    rng = np.random.default_rng(5)
    hits = []
    for execution in range(1, 41):
        cal.start_execution(execution)
        offset = rng.uniform(-15, 15, 3) * [1, 1, 0.3]
        x_est = cal.locate(A @ offset)
        assert (np.abs(x_est) <= [30, 30, 8]).all()
        found = x_est if np.allclose(x_est, offset, atol=0.05) else offset  # the program's search
        cal.update(found, float(execution))
        hits.append(cal.stats.hit)
    assert not any(hits[:3]) and all(hits[-10:])
    assert len(cal.data) >= 3 and all(len(t.x) == 3 and len(t.s) == 3 for t in cal.data)


# ---- the plate task ------------------------------------------------------------------------------


def test_the_plate_is_centred_by_one_3d_mapping_that_learns(rp: RpTester) -> None:
    report = rp.run(PROGRAMS / "locate_part.rp", executions=60, seed=3)
    assert not report.failed
    part = report.summary("Part")
    first = [e.mappings["Part"] for e in report.executions]
    early = sum(m.corrections for m in first[:10]) / 10
    late = sum(m.corrections for m in first[-20:]) / 20
    assert late < early and late <= 1.5
    assert part.last is not None and part.last >= 0.75
    tuples = report.calibrations()["Part"]["tuples"]
    assert len(tuples) >= 40 and all(len(x) == 3 and len(s) == 3 for x, s, *_ in tuples)
    assert all(m.x_est_all is not None and m.x_true_all is not None for m in first)


def test_the_three_1d_variant_runs_on_the_same_cell(rp: RpTester) -> None:
    report = rp.run(PROGRAMS / "locate_part_1d.rp", executions=20, seed=3)
    assert not report.failed
    assert set(report.tuples) == {"PartX", "PartY", "PartTurn"}


def test_an_nd_mapping_is_kept_in_the_store_and_a_second_run_continues_it(tmp_path: Path) -> None:
    program = tmp_path / "locate_part.rp"
    program.write_text((PROGRAMS / "locate_part.rp").read_text())
    (tmp_path / "locate_part.cell.toml").write_text(CELL.read_text())
    first = rp_cli("run", str(program), "-n", "15", "--seed", "2")
    assert first.returncode == 0, first.stderr
    from rplang.store import Store

    with Store(tmp_path / "locate_part.calib.sqlite", read_only=True) as store:
        part = store.find("Part")
        assert part is not None and part.spec.is_nd and part.s_refs is not None and len(part.s_refs) == 3
        kept = list(part.nd_tuples)
    assert len(kept) >= 10 and all(len(t.x) == 3 and len(t.s) == 3 for t in kept)
    second = rp_cli("run", str(program), "-n", "5", "--seed", "2")
    assert second.returncode == 0 and "continued after execution 15" in second.stdout
    with Store(tmp_path / "locate_part.calib.sqlite", read_only=True) as store:
        part = store.find("Part")
        assert part is not None and part.nd_tuples[: len(kept)] == kept and len(part.nd_tuples) > len(kept)
    shown = rp_cli("calib", "show", str(program), "Part")
    assert shown.returncode == 0 and "TRANSLATION X, TRANSLATION Y, ROTATION Z" in shown.stdout
    exported = rp_cli("calib", "export", str(program), "--format", "json")
    assert len(json.loads(exported.stdout)["mappings"][0]["nd_tuples"]) == len(part.nd_tuples)
    traced = rp_cli("run", str(program), "-n", "1", "--no-store", "--trace")
    assert traced.returncode == 0 and "Part: n-D correction: signal (" in traced.stderr


def test_a_failed_case_2_session_adds_no_tuple_and_the_next_one_starts_afresh() -> None:
    from rplang.engine.errors import CalibrationError

    cal = NdCalibration(build_spec("Part", _nd_rows(MAXCORRECTIONS=(3.0,))))  # type: ignore[arg-type]
    cal.start_execution(1)
    with pytest.raises(CalibrationError, match=r"Part: the correction is stuck at \(-30, -30, -8\)"):
        for reading in range(10):  # a signal that never comes back (the object slipped): to the RANGE limit
            cal.step(np.array([50.0, 50.0, 50.0]), float(reading), reading)
    assert cal.data == [] and cal.session is None and cal.stats.corrections == 1
    cal.start_execution(2)
    with pytest.raises(CalibrationError, match="Part: the signals did not reach the reference after 3"):
        for reading in range(10):  # a signal that moves but never comes back: MAXCORRECTIONS
            cal.step(np.array([50.0, 50.0, 50.0 + 10 * reading]), float(reading), 10 + reading)
    assert cal.data == [] and cal.session is None
    cal.start_execution(3)
    step, done = cal.step(np.array([8.0, -12.0, 6.0]), 20.0, 100)
    assert not done and np.allclose(step, [-8.0, 12.0, -6.0])  # f_est's first step: the initial line's inverse
    step, done = cal.step(np.array([0.5, 0.5, 0.5]), 21.0, 101)
    assert done and len(cal.data) == 1 and cal.stats.hit


def test_a_case_2_session_that_opens_at_the_reference_does_not_fit(monkeypatch: pytest.MonkeyPatch) -> None:
    """Issue 20: f_est is fitted at the first step that needs it, so a session already within SNR costs no fit."""
    import rplang.engine.ndcalibration as ndcalibration

    fits: list[int] = []
    real = ndcalibration.fit_nd
    monkeypatch.setattr(ndcalibration, "fit_nd", lambda *a, **k: fits.append(len(a[1])) or real(*a, **k))
    cal = NdCalibration(build_spec("Part", _nd_rows()))  # type: ignore[arg-type]
    cal.start_execution(1)
    cal.step(np.array([8.0, -12.0, 6.0]), 1.0, 1)
    step, done = cal.step(np.array([0.5, 0.5, 0.5]), 2.0, 2)
    assert done and len(cal.data) == 1 and fits == [0]  # one fit, on the empty S, for the session that moved
    cal.start_execution(2)
    step, done = cal.step(np.array([1.0, -2.0, 3.0]), 3.0, 3)  # within SNR 4 at once: no motion, no tuple
    assert done and np.array_equal(step, np.zeros(3)) and len(cal.data) == 1
    assert fits == [0]  # S grew to one tuple, but nothing needed a fit on it
    cal.start_execution(3)
    cal.step(np.array([8.0, 0.0, 0.0]), 4.0, 4)
    assert fits == [0, 1]  # the next session that moves fits on S as it is now
