"""How s_ref is obtained (measured at first use, reference(M), a REFERENCE number), frames, row values."""

from __future__ import annotations

import io
from dataclasses import replace
from pathlib import Path

import pytest

from rplang.api import load_source, run
from rplang.backends.base import BackendError
from rplang.backends.fake import FakeBackend
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.errors import ErrorList, RpRuntimeError
from rplang.geometry import Pose
from rplang.store import Store, fingerprint
from rplang.trace import Tracer

PAPER_CELL = Path(__file__).parent.parent / "programs" / "pickup_rod.cell.toml"

ROWS = "DIMENSION TRANSLATION X; SENSORS Sensor1; SNR 5; MODIFIES FALSE; RANGE [-240, 240];"


def mapping(extra: str = "", rows: str = ROWS) -> str:
    return f"""
    POSE p = {{x: 600, y: 0, z: 150, a: 0, b: 180, c: 0}};
    CONST k = 2.5;
    CONST snr = 2 * k;
    MAPPING M {{ POSITION p; {rows} {extra} }}
    """


def spec_of(source: str):  # type: ignore[no-untyped-def]
    return load_source(source + "PROGRAM q() { }", "t.rp", backend=FakeBackend()).program.mappings["M"]


# ---- row values (item 6) -------------------------------------------------------------


def test_a_negative_initial_slope_is_written_as_it_reads() -> None:
    assert spec_of(mapping("INITIAL SLOPE -10;")).initial_slope == -10.0
    assert spec_of(mapping("INITIAL SLOPE +4;")).initial_slope == 4.0


def test_const_names_are_row_values() -> None:
    spec = spec_of(mapping("INITIAL SLOPE -k; TOLERANCE k;", rows=ROWS.replace("SNR 5", "SNR snr")))
    assert (spec.snr, spec.initial_slope, spec.tolerance) == (5.0, -2.5, 2.5)


def test_a_const_is_not_a_pose_in_position() -> None:
    source = mapping().replace("POSITION p;", "POSITION k;")
    with pytest.raises(ErrorList) as raised:
        spec_of(source)
    assert any("'k' is a CONST" in e.message for e in raised.value.errors)


def test_frame_and_reference_rows() -> None:
    spec = spec_of(mapping("FRAME WORLD; REFERENCE 512 FIXED;"))
    assert (spec.frame, spec.reference_signal, spec.reference) == ("world", 512.0, "fixed")
    assert spec_of(mapping("REFERENCE TRACK;")).reference_signal is None
    assert spec_of(mapping()).frame == "tool"
    with pytest.raises(ErrorList) as raised:
        spec_of(mapping("FRAME BASE;"))
    assert "TOOL (the POSITION's tool frame) or WORLD" in raised.value.errors[0].message


# ---- frames (item 6) -----------------------------------------------------------------


def test_world_frame_moves_along_the_world_axis() -> None:
    tool_down = Pose(600, 0, 150, 0, 180, 0)
    world = tool_down.world_axes()
    assert tool_down.moved(tool_down, "TRANSLATION", "X", 10).x == pytest.approx(590)  # the tool's X is world -X
    assert tool_down.moved(world, "TRANSLATION", "X", 10).x == pytest.approx(610)
    turned = tool_down.moved(world, "ROTATION", "Z", 5)
    assert turned.offset_along(world, "ROTATION", "Z", origin=tool_down) == pytest.approx(5)
    assert turned.offset_along(tool_down, "ROTATION", "Z") == pytest.approx(-5)  # the tool's Z is world -Z


def test_world_frame_corrections_go_the_world_way() -> None:
    backend = FakeBackend({"Sensor1": 30.0}, reference={"Sensor1": 0.0})
    source = mapping("FRAME WORLD;") + "PROGRAM q() { PRINT getCorrection(M).x; }"
    out: list[str] = []
    run(load_source(source, "t.rp", backend=backend), out=out.append)
    assert out == ["630"]  # the bisecting line: 30 counts, +30 mm along the world's X


def test_the_trace_shows_the_dimension_in_both_frames() -> None:
    backend = FakeBackend({"Sensor1": 30.0}, reference={"Sensor1": 0.0})
    source = mapping() + "PROGRAM q() { MOVE getCorrection(M); }"
    text = io.StringIO()
    run(load_source(source, "t.rp", backend=backend), out=lambda _: None, tracer=Tracer(text=text))
    trace = text.getvalue()
    assert "DIMENSION TRANSLATION X of the tool frame = world (-1, 0, 0)" in trace
    assert "x_est 30 mm in the tool frame (world Δ (-30, 0, 0) mm)" in trace


# ---- s_ref (item 5) -------------------------------------------------------------------


def test_a_reference_number_is_used_and_nothing_is_measured() -> None:
    backend = FakeBackend({"Sensor1": 530.0}, reference={"Sensor1": 0.0})
    source = mapping("REFERENCE 512;") + "PROGRAM q() { PRINT signal(M); }"
    out: list[str] = []
    run(load_source(source, "t.rp", backend=backend), out=out.append)
    assert out == ["18"]
    assert backend.commands("reference") == []


def test_reference_called_first_measures_there_only() -> None:
    backend = FakeBackend({"Sensor1": 40.0}, reference={"Sensor1": 0.0})
    source = mapping() + "PROGRAM q() { reference(M); PRINT signal(M); }"
    out: list[str] = []
    run(load_source(source, "t.rp", backend=backend), out=out.append)
    assert out == ["0"]
    assert backend.commands("reference") == []  # the backend was never asked to present the object


def test_reference_with_a_given_number_is_an_error() -> None:
    source = mapping("REFERENCE 512;") + "PROGRAM q() { reference(M); }"
    with pytest.raises(RpRuntimeError, match="gives s_ref as a number"):
        run(load_source(source, "t.rp", backend=FakeBackend()), stop_on_error=True, out=lambda _: None)


def test_s_ref_is_measured_at_the_first_use() -> None:
    backend = FakeBackend({"Sensor1": 40.0}, reference={"Sensor1": 10.0})
    source = mapping() + "PROGRAM q() { PRINT 1; PRINT signal(M); }"
    out: list[str] = []
    run(load_source(source, "t.rp", backend=backend), 2, out=out.append)
    assert out == ["1", "30", "1", "30"]
    assert len(backend.commands("reference")) == 1  # once, in the first execution


def _gripper_only_cell(tmp_path: Path) -> Path:
    """The paper's cell with both sensors 25 mm higher: they see the rod only once it is lifted 20 mm."""
    text = PAPER_CELL.read_text(encoding="utf-8")
    text = text.replace("mount = [220, 0, 140]", "mount = [220, 0, 165]").replace(
        "mount = [220, 440, 140]", "mount = [220, 440, 165]"
    )
    cell = tmp_path / "gripper.cell.toml"
    cell.write_text(text, encoding="utf-8")
    return cell


TURN = """
POSE p_grasp = {x: 600, y: 0, z: 150, a: 0, b: 180, c: 0};
POSE p_hold  = {x: 600, y: 0, z: 170, a: 0, b: 180, c: 0};
MAPPING Turn {
  POSITION  p_grasp; DIMENSION ROTATION Z; SENSORS Sensor1 - Sensor2; SNR 10.0; MODIFIES TRUE; RANGE [-10, 10];
}
PROGRAM align() {
  MOVE p_grasp + {x: 0};
  vacuumOn();
  MOVE LIN p_hold;
  DO {
    pos = getCorrection(Turn);
    MOVE pos;
  } WHILE NOT atReference(Turn);
  vacuumOff();
}
"""


def test_the_shipped_turn_runs_on_a_cell_whose_sensors_see_the_rod_only_in_the_gripper(tmp_path: Path) -> None:
    # Written from docs/cell.md alone: a cell based on the shipped one, its sensors 25 mm higher, where they
    # miss the rod on the belt (110-150 mm) and see it lifted (130-170 mm); programs/corrective_loop.rp unchanged.
    cell = tmp_path / "lifted.cell.toml"
    base = (PAPER_CELL.parent / "corrective_loop.cell.toml").as_posix()
    cell.write_text(
        f'[cell]\nbase = "{base}"\n'
        "[sensors.Sensor1]\nmount = [220, 0, 165]\n[sensors.Sensor2]\nmount = [220, 440, 165]\n",
        encoding="utf-8",
    )
    backend = SimBackend(load_cell(cell), seed=2)
    with pytest.raises(BackendError, match="no object in view"):  # the rod on the belt: out of their view
        backend.measure_reference(["Sensor1"], 1)
    program = PAPER_CELL.parent / "corrective_loop.rp"
    report = run(load_source(program.read_text(), str(program), backend=backend), 30, out=lambda _: None)
    assert report.failures == 0
    turn = report.summary("Turn")
    assert turn.last is not None and turn.last >= 0.9


def test_a_sensor_that_sees_the_object_only_in_the_gripper_measures_s_ref_there(tmp_path: Path) -> None:
    cell = load_cell(_gripper_only_cell(tmp_path))
    source = TURN.replace("MOVE p_grasp + {x: 0};", "MOVE p_grasp;")
    still = replace(cell, objects={n: replace(o, offsets={}) for n, o in cell.objects.items()})
    report = run(load_source(source, "turn.rp", backend=SimBackend(still, seed=1)), 3, out=lambda _: None)
    assert report.failures == 0
    assert report.summary("Turn").hit_rate == 1.0  # the rod lies still: s_ref was measured right


def test_an_error_measuring_s_ref_names_the_mapping_the_line_and_what_to_do(tmp_path: Path) -> None:
    cell = load_cell(_gripper_only_cell(tmp_path))
    source = TURN.replace("  vacuumOn();\n", "  PRINT signal(Turn);\n  vacuumOn();\n")
    loaded = load_source(source, "turn.rp", backend=SimBackend(cell, seed=1))
    with pytest.raises(RpRuntimeError) as raised:
        run(loaded, stop_on_error=True, out=lambda _: None)
    error = raised.value
    assert error.span is not None and error.span.line == 9
    assert "s_ref of mapping Turn failed" in error.message and "no object in view" in error.message
    assert "reference(Turn)" in error.message and "REFERENCE <signal>" in error.message


# ---- the store -------------------------------------------------------------------------


def test_a_changed_frame_archives_the_old_data_and_the_tool_frame_keeps_its_key(tmp_path: Path) -> None:
    spec = spec_of(mapping())
    pose = Pose(600, 0, 150, 0, 180, 0)
    assert fingerprint(spec, pose) == fingerprint(replace(spec, frame="tool"), pose)
    assert fingerprint(spec, pose) != fingerprint(replace(spec, frame="world"), pose)
    source = mapping() + "PROGRAM q() { x = getCorrection(M); update(M, HERE); }"
    warnings: list[str] = []
    with Store(tmp_path / "s.sqlite") as store:
        run(load_source(source, "t.rp", backend=FakeBackend({"Sensor1": 30.0})), 2, out=lambda _: None, store=store)
        world = source.replace("RANGE [-240, 240];", "RANGE [-240, 240]; FRAME WORLD;")
        backend = FakeBackend({"Sensor1": 30.0})
        run(load_source(world, "t.rp", backend=backend), 1, out=lambda _: None, store=store, warn=warnings.append)
        assert store.archived_count() == 1
    assert len(warnings) == 1 and "mapping M: DIMENSION changed" in warnings[0]


def test_reference_called_again_reads_s_ref_anew_where_the_robot_is() -> None:
    backend = FakeBackend({"Sensor1": lambda b: b.pose().x}, reference={"Sensor1": 0.0})
    source = mapping() + (
        "PROGRAM q() { MOVE {x: 10}; reference(M); PRINT signal(M); MOVE {x: 30}; PRINT signal(M); "
        "reference(M); PRINT signal(M); }"
    )
    out: list[str] = []
    run(load_source(source, "t.rp", backend=backend), 2, out=out.append)
    assert out == ["0", "20", "0"] * 2  # s_ref read at x = 10, then at x = 30; again in the next execution
    assert backend.commands("reference") == []
