"""The simulated cell: cell files, the world's geometry, sensors, grasping, time, reproducibility."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from rplang.api import load, run
from rplang.backends.base import BackendError
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import default_cell_path, load_cell, parse_cell
from rplang.backends.sim.characteristics import gp2d12
from rplang.errors import ConfigError, RpError
from rplang.geometry import Pose

ROOT = Path(__file__).resolve().parents[1]
PAPER_CELL = default_cell_path().read_text(encoding="utf-8")
GRASP = Pose(600, 0, 150, 0, 180, 0)  # on top of the rod at its reference


def cell_with(old: str, new: str) -> str:
    assert old in PAPER_CELL, old
    return PAPER_CELL.replace(old, new, 1)


def sim(seed: int = 1, **offsets: float) -> SimBackend:
    """The paper's cell with the rod placed at the given offsets (x mm, a deg), no noise or spread."""
    text = PAPER_CELL
    for key in ("noise = 0.010", "spike_rate = 0.002", "gain_spread = 0.12", "offset_spread = 0.15"):
        text = text.replace(key, key.split("=")[0] + "= 0")
    x, a = offsets.get("x", 0), offsets.get("a", 0)
    text = text.replace("offsets.x = { uniform = [-240, 240] }", f"offsets.x = {{ normal = [{x}, 0] }}")
    text = text.replace("offsets.a = { uniform = [-10, 10] }", f"offsets.a = {{ normal = [{a}, 0] }}")
    backend = SimBackend(parse_cell(text, "test.cell.toml"), seed=seed)
    backend.reset(1)
    return backend


def counts(distance_cm: float) -> float:
    return float(round(gp2d12(distance_cm) / 5.0 * 1023))


# ---- cell files ------------------------------------------------------------------------


def test_the_paper_cell_loads() -> None:
    cell = load_cell(ROOT / "programs" / "pickup_rod.cell.toml")
    assert set(cell.sensors) == {"Sensor1", "Sensor2", "ForceZ"}
    assert set(cell.actions) == {"vacuumOn", "vacuumOff"}
    s2 = cell.sensors["Sensor2"]
    assert s2.kind == "distance" and s2.mount[1] - cell.sensors["Sensor1"].mount[1] == 440  # 44 cm apart


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        (
            "noise = 0.010                      # V: sigma",
            'noise = "high"  # V: sigma',
            'sensors.Sensor1.noise: expected a number in volts, got "high"',
        ),
        ("speed = 250 ", "sped = 250 ", "motion.sped: unknown key (known here: speed, rotation_speed, settle)"),
        ('kind = "force"', 'kind = "pressure"', 'sensors.ForceZ.kind: expected one of "distance", "force"'),
        ("adc_bits = 10 ", "adc_bits = 40 ", "sensors.Sensor1.adc_bits: expected a whole number from 4 to 24, got 40"),
        (
            "x = [-100, 1200]",
            "x = [1200, -100]",
            "workspace.x: expected [low, high] in mm with low < high, got [1200, -100]",
        ),
        (
            "x = [-100, 1200]",
            "x = [0, 0]",
            "workspace.x: expected [low, high] in mm with low < high, got [0, 0]",
        ),  # was: a list of 2
        ("[conveyor]\nheight = 110", "[conveyor]", "conveyor.height: missing (required)"),
        ('characteristic = "gp2d12"', 'characteristic = "gp2d15"', "sensors.Sensor1.characteristic: expected"),
        ("update_period = [38.3, 9.6]", "update_period = [38.3, 50]", "update_period: expected [mean, spread] in ms"),
        ("offsets.a = { uniform", "offsets.q = { uniform", "objects.rod.offsets.q: unknown"),
    ],
)
def test_cell_mistakes_name_the_file_and_key(old: str, new: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_cell(cell_with(old, new), "programs/pickup_rod.cell.toml")
    assert info.value.exit_code == 65
    span = info.value.span  # where the file writes the key (tests/test_cell_positions.py: which line and column)
    assert span is not None and span.file == "programs/pickup_rod.cell.toml"
    assert info.value.message.startswith(message) or message in info.value.message


def test_a_toml_syntax_error_has_a_position() -> None:
    with pytest.raises(ConfigError) as info:
        parse_cell("[motion]\nspeed = = 3\n", "c.toml")
    assert info.value.span is not None and (info.value.span.file, info.value.span.line) == ("c.toml", 2)


@pytest.mark.parametrize(
    ("text", "where", "written"),
    [
        ("x = 1\nx = [\n -100,\n 1200,\n]\n", (2, 1), "x"),  # tomllib says where the value ends: line 5
        ('"a=b" = 1\n"a=b" = 2\n', (2, 1), '"a=b"'),  # a quoted key holding '=' is not cut at it
        ('"e\\"=x" = 1\n  "e\\"=x" = 2\n', (2, 3), '"e\\"=x"'),
        ("[m]\r\nspeed = 1\r\nx = [\r\n 1,\r\n]\r\nspeed = 2\r\n", (6, 1), "speed"),
        ("x = 1\nx = 2", (2, 1), "x"),  # the last line without a newline: tomllib says "at end of document"
        ("a = {b = 1}\na.c = 2\n", (2, 1), "a.c"),  # a table set whole by its inline table, then again
        ("[a.b]\nc = 1\n[a]\nb.c = 1\n", (4, 1), "b.c"),  # a table declared, then a key into it again
        # inside an inline table: at the inner key (it said foo, at 1:1)
        ("foo = { a = 1, a.b = 2 }\n", (1, 16), "a.b"),
        ("foo = { a = 1, a = 2 }\n", (1, 16), "a"),  # tomllib's "Duplicate inline table key", past the value
        ("foo = { b = 1, a = { c = 1 }, a.d = 2 }\n", (1, 31), "a.d"),
        ("p = { s = 'x,}', s = 'y' }\n", (1, 18), "s"),  # a ',' or '}' in a string ends nothing
        ("m = { k = [1,\n 2], k = 3 }\n", (2, 6), "k"),  # the value runs over two lines
        ("a = [{b = 1, b = 'q'}]\n", (1, 14), "b"),
    ],
)
def test_a_key_set_twice_is_shown_at_the_key(text: str, where: tuple[int, int], written: str) -> None:
    message = "this key is set twice in the file (TOML takes one value per key); keep one"
    _assert_refused_at(text, where, written, message)


def _assert_refused_at(text: str, where: tuple[int, int], written: str, message: str) -> None:
    """The cell text is refused with ``message``, at line:column ``where``, its span over ``written``."""
    with pytest.raises(ConfigError) as info:
        parse_cell(text, "c.toml")
    span = info.value.span
    assert info.value.message == f"not valid TOML: {message}"
    assert span is not None and (span.line, span.column) == where
    assert text.split("\n")[span.line - 1][span.column - 1 : span.end_column - 1] == written


@pytest.mark.parametrize(
    ("text", "where", "written"),
    [
        ("[cell]\na = 1\n[cell]\nb = 2\n", (3, 1), "[cell]"),
        ("[cell]\na = 1\n  [ cell ]  # again\n", (3, 3), "[ cell ]"),
        ("[a]\nb = 1\n[a.b]\n", (3, 1), "[a.b]"),  # a key of [a] named it
        ("[a]\r\nb = 1\r\n[a]\r\n", (3, 1), "[a]"),  # CRLF lines: each keeps its "\r" (it said 1:1)
        ("[[t]]\n[t]\n", (2, 1), "[t]"),
        ("a.b = 1\n[a]\n", (2, 1), "[a]"),
    ],
)
def test_a_table_declared_twice_is_called_a_table_at_its_header(
    text: str, where: tuple[int, int], written: str
) -> None:
    """It said "this key is set twice" at the header."""
    message = "this table is declared twice in the file (an earlier [header] or key names it too); merge them"
    _assert_refused_at(text, where, written, message)


def test_a_cell_can_extend_another(tmp_path: Path) -> None:
    base = tmp_path / "base.cell.toml"
    base.write_text(PAPER_CELL)
    child = tmp_path / "child.cell.toml"
    child.write_text(
        '[cell]\nbase = "base.cell.toml"\n[motion]\nspeed = 100\n[objects.rod]\noffsets.x = { normal = [0, 1] }\n'
    )
    cell = load_cell(child)
    assert cell.motion.speed == 100 and cell.motion.rotation_speed == 60
    assert cell.objects["rod"].offsets["x"].kind == "normal"  # a choice replaces, it does not merge
    assert cell.objects["rod"].offsets["a"].kind == "uniform"  # the rest is kept
    loop = tmp_path / "loop.cell.toml"
    loop.write_text('[cell]\nbase = "loop.cell.toml"\n')
    with pytest.raises(ConfigError, match="based on itself"):
        load_cell(loop)


# ---- the world ------------------------------------------------------------------------


def test_the_distance_sensor_sees_the_rods_near_face() -> None:
    # Sensor1 is 36 cm from the near face at the reference; the rod 100 mm further along +x reads 46 cm.
    assert sim().read("Sensor1") == counts(36.0)
    assert sim(x=100).read("Sensor1") == counts(46.0)
    assert sim(x=-100).read("Sensor1") > sim().read("Sensor1")  # nearer reads higher: the curve falls


def test_rotation_changes_the_difference_of_the_two_sensors() -> None:
    straight, turned = sim(), sim(a=5)
    assert straight.read("Sensor1") - straight.read("Sensor2") == 0
    d2 = 36.0 - 44.0 * math.tan(math.radians(5)) - 2.0 * (1 / math.cos(math.radians(5)) - 1)  # face at y = 44 cm
    assert turned.read("Sensor2") == pytest.approx(counts(d2), abs=1)
    assert abs(turned.read("Sensor1") - counts(36.0)) <= 1  # Sensor1 sits at the pivot


def test_a_reading_outside_the_valid_range_is_a_fault() -> None:
    backend = sim(x=-240, a=10)  # Sensor2's face is then about 4 cm away
    with pytest.raises(BackendError, match=r"Sensor2: a fault: the object is .* outside the sensor's valid range"):
        backend.read("Sensor2")


def test_a_reading_at_the_adc_rail_is_a_fault_never_a_number() -> None:
    # Spikes of 3-4 V on a third of the readings drive the 10-bit ADC to 0 or 1023 counts.
    text = cell_with("spike_rate = 0.002", "spike_rate = 0.3").replace("spike_size = [0.1, 0.2]", "spike_size = [3, 4]")
    backend = SimBackend(parse_cell(text, "spiky.cell.toml"), seed=3)
    backend.reset(1)
    rails, readings = 0, []
    for _ in range(300):
        try:
            readings.append(backend.read("Sensor1"))
        except BackendError as fault:
            assert re.search(r"Sensor1: a fault: the reading is at the ADC's rail \((0|1023) counts\)", str(fault))
            rails += 1
    assert rails > 10 and readings  # both met
    assert all(0 < r < 1023 for r in readings)


def test_grasping_carries_the_rod_and_turning_the_tool_turns_it() -> None:
    backend = sim(a=4)
    backend.move(GRASP, "PTP")
    assert backend.read("ForceZ") == pytest.approx(20.0, abs=1.5)  # pressing on the rod
    backend.act("vacuumOn", [])
    lifted = GRASP + Pose(z=20)
    backend.move(lifted, "LIN")
    before = backend.read("Sensor1") - backend.read("Sensor2")
    assert before != 0
    backend.move(lifted.moved(GRASP, "ROTATION", "Z", 4.0), "LIN")  # task Z is world -Z: this undoes a = +4
    assert backend.read("Sensor1") - backend.read("Sensor2") == 0
    backend.act("vacuumOff", [])


def test_a_grasp_outside_the_tolerance_fails_clearly() -> None:
    backend = sim(x=30)  # the rod lies 30 mm away along x: the cup is off its 40 mm top face
    backend.move(GRASP, "PTP")
    assert abs(backend.read("ForceZ")) < 5  # no contact
    with pytest.raises(BackendError, match="vacuumOn: the grasp failed"):
        backend.act("vacuumOn", [])
    air = sim()
    air.move(GRASP + Pose(z=5), "PTP")
    with pytest.raises(BackendError, match=r"5\.0 mm above the rod"):
        air.act("vacuumOn", [])


def test_motions_are_checked_before_they_happen() -> None:
    backend = sim()
    start = backend.pose()
    with pytest.raises(BackendError, match="outside the workspace"):
        backend.move(Pose(2000, 0, 300, 0, 180, 0), "PTP")
    with pytest.raises(BackendError, match=r"b = 90\.0° is outside"):
        backend.move(Pose(600, 0, 300, 0, 90, 0), "PTP")
    with pytest.raises(BackendError, match="drive 20 mm into the rod"):
        backend.move(GRASP + Pose(z=-20), "LIN")
    assert backend.pose() == start  # nothing moved


def test_time_motion_length_over_speed_and_sensor_cycles() -> None:
    backend = sim()
    t0 = backend.time()
    backend.move(backend.pose() + Pose(z=-250), "LIN")  # 250 mm at 250 mm/s, then 0.1 s settling
    assert backend.time() - t0 == pytest.approx(1.1)
    gaps = []
    for _ in range(50):
        t = backend.time()
        backend.read("Sensor1")
        gaps.append(backend.time() - t)
    assert all(0 < g <= 0.0479 + 1e-9 for g in gaps)  # at most one cycle of 38.3 + 9.6 ms
    assert 0.025 < sum(gaps[1:]) / len(gaps[1:]) < 0.05  # back-to-back reads: one cycle each


def test_each_set_of_units_has_its_own_gain_and_offset_the_same_in_every_run() -> None:
    def reference(**kw: int) -> float:
        backend = SimBackend(**kw)
        return backend.measure_reference(["Sensor1"], 40)["Sensor1"]

    one, other = reference(units=1, seed=1), reference(units=2, seed=1)
    again = reference(units=1, seed=9)  # another run (seed) on the same cell
    assert abs(one - other) > 5  # two units, two curves: no program may rely on the nominal one
    assert abs(one - again) < 2  # the same units in every run: only the noise differs


# ---- runs -----------------------------------------------------------------------------


def paper_run(seed: int, executions: int = 30) -> dict[str, object]:
    backend = SimBackend(seed=seed)
    report = run(load(ROOT / "programs" / "pickup_rod.rp", backend=backend), executions, out=lambda _: None)
    return report.to_json()


def test_a_seed_reproduces_a_run_bit_for_bit_and_seeds_differ() -> None:
    first, again, other = paper_run(5), paper_run(5), paper_run(6)
    assert json.dumps(first) == json.dumps(again)
    assert json.dumps(first) != json.dumps(other)


def test_the_paper_program_learns_on_the_simulator() -> None:
    report = paper_run(3, executions=60)
    runs = report["executions"]
    assert isinstance(runs, list)
    distance = [e["mappings"]["Distance"] for e in runs]
    assert not any(e["error"] for e in runs)
    assert sum(not m["hit"] for m in distance[:10]) >= 1  # the bisecting line misses at first
    assert sum(m["hit"] for m in distance[-20:]) >= 17  # ... and it has learnt by the end
    assert all(m["x_true"] is not None for m in distance)
    late = [abs(m["x_est"] - m["x_true"]) for m in distance[-20:]]
    assert sum(late) / len(late) < 15  # mm


def test_a_table_of_taught_poses_is_a_list_in_programs(tmp_path: Path) -> None:
    table = "pallet = [{ x = 500, z = 300, b = 180 }, { x = 550, z = 300, b = 180 }]\n"
    cell = tmp_path / "task.cell.toml"
    cell.write_text(PAPER_CELL.replace("[sensors.Sensor1]", f"[poses]\n{table}\n[sensors.Sensor1]"))
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM task() {\n  FOR p IN pallet { MOVE p; PRINT HERE.x; }\n  PRINT len(pallet);\n}\n")
    output: list[str] = []
    report = run(load(program, backend=SimBackend(load_cell(cell))), 1, out=output.append)
    assert output == ["500", "550", "2"] and not report.failed
    program.write_text("PROGRAM task() {\n  MOVE pallet;\n}\n")  # the checker knows it is a list
    with pytest.raises(RpError, match="MOVE needs a pose, got a list"):
        load(program, backend=SimBackend(load_cell(cell)))
    cell.write_text(PAPER_CELL.replace("[sensors.Sensor1]", "[poses]\npallet = []\n\n[sensors.Sensor1]"))
    with pytest.raises(ConfigError, match=r"poses\.pallet"):
        load_cell(cell)


def test_taught_poses_of_the_cell_are_names_in_programs(tmp_path: Path) -> None:
    cell = tmp_path / "task.cell.toml"
    cell.write_text(
        PAPER_CELL.replace(
            "[sensors.Sensor1]", "[poses]\np_park = { x = 300, y = 300, z = 500, b = 180 }\n\n[sensors.Sensor1]"
        )
    )
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM task() {\n  MOVE p_park;\n  PRINT HERE.x;\n}\n")
    backend = SimBackend(load_cell(cell))
    output: list[str] = []
    report = run(load(program, backend=backend), 1, out=output.append)
    assert output == ["300"] and not report.failed
