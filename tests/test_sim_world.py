"""The simulator's world beyond the paper's rod: shapes, pockets, supports, tool-mounted sensors, beams, F/T.

The bench is ``tests/cells/workbench.cell.toml``: a table (top at z = 0), a block with a round pocket
(22 mm across, 40 mm deep) on it, a standing peg (20 mm across, 80 mm long), a crate on a lift; a laser on
the tool 20 mm beside the tool point looking along the tool, the same with a beam, a world-mounted sensor
looking at the peg, and F/T axes with a spring contact of 10 N/mm. No noise: readings are geometry.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from rplang.backends.base import BackendError
from rplang.backends.sim import SimBackend, load_cell, parse_cell
from rplang.backends.sim.cell import GP2D12_BEAM_DEG
from rplang.errors import ConfigError
from rplang.geometry import Pose

BENCH = Path(__file__).parent / "cells" / "workbench.cell.toml"
BENCH_TEXT = BENCH.read_text(encoding="utf-8")
DOWN = {"a": 0.0, "b": 180.0, "c": 0.0}  # the tool pointing down: its z is the world's -z, its x the world's -x


def bench(text: str = BENCH_TEXT) -> SimBackend:
    backend = SimBackend(parse_cell(text, "workbench.cell.toml"), seed=1)
    backend.reset(1)
    return backend


def at(backend: SimBackend, x: float, y: float, z: float, **angles: float) -> SimBackend:
    backend.move(Pose(x, y, z, **{**DOWN, **angles}), "LIN")
    return backend


def mm(backend: SimBackend, sensor: str) -> float:
    """The distance behind a linear-characteristic reading (5 V at 0 mm, -5 mV per mm), to a count."""
    return (5.0 - backend.read(sensor) / 1023 * 5.0) / 0.005


def edited(old: str, new: str) -> str:
    assert old in BENCH_TEXT, old
    return BENCH_TEXT.replace(old, new, 1)


# ---- sensors on the tool ------------------------------------------------------------------------


def test_a_tool_mounted_ray_moves_with_the_tool() -> None:
    b = bench()
    # The laser sits 20 mm along the tool's x, which points along the world's -x with the tool down.
    assert mm(at(b, -50, 0, 300), "Laser") == pytest.approx(300, abs=1)  # at x = -70: past the block, the table
    assert mm(at(b, -10, 0, 300), "Laser") == pytest.approx(240, abs=1)  # at x = -30: the block's top (z 60)
    assert mm(at(b, 20, 0, 300), "Laser") == pytest.approx(280, abs=1)  # at x = 0: down the pocket to its floor
    assert mm(at(b, 20, 0, 250), "Laser") == pytest.approx(230, abs=1)  # lowering the tool shortens it
    turned = at(b, 20, 0, 300, a=90)  # turning the tool about its axis swings the laser to y = -20: the pocket
    assert mm(turned, "Laser") == pytest.approx(240, abs=1)  # (11 mm across) is missed: the block's top


def test_a_tool_mounted_sensor_sees_what_the_gripper_holds() -> None:
    # Finger looks across, 40 mm below the tool point, from 40 mm beside it: at a held peg's side.
    empty = at(bench(), 0, -300, 500)
    with pytest.raises(BackendError, match="Finger: a fault: no object in view"):
        empty.read("Finger")
    for off in (0.0, 3.0):  # grasped 3 mm off the peg's axis along y: the peg hangs 3 mm nearer the sensor
        b = at(bench(), 0, 300 - off, 80)
        b.act("grip", [])
        at(b, 0, -300, 500)
        assert mm(b, "Finger") == pytest.approx(30 - off, abs=1)
        assert mm(b, "Laser") == pytest.approx(500, abs=1)  # the laser beside the peg looks past it


def test_a_world_mounted_sensor_stays_put() -> None:
    b = bench()
    assert mm(b, "Side") == pytest.approx(390, abs=1)  # the peg's side, 10 mm before its axis at x = 0
    assert mm(at(b, 300, 300, 600), "Side") == pytest.approx(390, abs=1)


# ---- beams -------------------------------------------------------------------------------------------


def sweep(sensor: str, text: str = BENCH_TEXT) -> list[int]:
    """The sensor's distance (mm, rounded) as the laser's spot slides over the block's edge at x = -50,
    from x = -80 to -20 in 1 mm steps (the laser sits 20 mm along the tool's x: the world's -x)."""
    return [round(mm(at(bench(text), laser + 20, 0, 300), sensor)) for laser in range(-80, -19)]


def test_a_beam_sees_an_edge_a_spot_radius_early_a_ray_at_the_edge() -> None:
    ray, beam = sweep("Laser"), sweep("Spot")
    assert set(ray) == {300, 240} and ray.index(240) == 30  # a step, right at the edge
    # The nearest of the beam's rays: the 6° spot at 300 mm reaches 15.7 mm ahead of its axis.
    first = beam.index(next(d for d in beam if d < 290))
    assert 30 - 16 <= first <= 30 - 12
    assert beam == sorted(beam, reverse=True)


def test_a_beam_read_as_the_spots_mean_gives_a_gradual_ramp() -> None:
    mean = sweep("Spot", edited("beam = { angle = 6, rays = 9 }", 'beam = { angle = 6, rays = 25, reading = "mean" }'))
    ramp = [d for d in mean if 241 < d < 299]
    assert len(set(ramp)) >= 6  # the share of the spot on the block grows as the edge passes through it
    # Falling until the spot's far side reaches the pocket (past x = -35 its rays look down the pocket).
    assert mean[:46] == sorted(mean[:46], reverse=True)
    assert mean[0] == 300 and mean[45] == 240


def test_the_gp2d12_beam_is_narrow_and_says_where_it_comes_from() -> None:
    assert pytest.approx(2 * math.degrees(math.atan(3.75 / 800))) == GP2D12_BEAM_DEG
    assert 0.5 < GP2D12_BEAM_DEG < 0.6
    cell = parse_cell(edited("beam = { angle = 6, rays = 9 }", 'beam = "gp2d12"'), "w.cell.toml")
    beam = cell.sensors["Spot"].beam  # type: ignore[union-attr]
    assert beam is not None and beam.angle == GP2D12_BEAM_DEG and beam.rays == 7


# ---- force and torque on six axes ---------------------------------------------------------------


def test_pressing_on_a_top_face_reads_plus_fz_and_no_side_force() -> None:
    b = at(bench(), 0, 300, 80)  # touching the peg's top: a spring contact reads 0 until it is pressed
    assert b.read("Fz") == 0
    at(b, 0, 300, 77)  # 3 mm in: 10 N/mm
    assert b.read("Fz") == pytest.approx(30)
    assert b.read("Fx") == pytest.approx(0, abs=1e-9) and b.read("Fy") == pytest.approx(0, abs=1e-9)


def test_contact_on_a_side_face_reads_a_side_force() -> None:
    # Beside the peg (radius 10) at mid height, 2 mm into its side from -y: the tool pushes the peg along
    # +y, which is the tool's -y with the tool pointing down (b = 180 keeps y).
    b = at(bench(), 0, 300 - 8, 40)
    assert b.read("Fy") == pytest.approx(20, abs=1e-6)
    assert b.read("Fz") == pytest.approx(0, abs=1e-9)
    # About a point 50 mm along the tool's x (the world's -x): 20 N at a 50 mm arm, 1 N·m, about the tool's
    # z (the world's -z): r × F = (50, 0, 0) × (0, 20, 0) = +1000 N·mm about world z, -1 N·m about tool z.
    assert b.read("Tz") == pytest.approx(-1.0, abs=1e-9)


def test_a_held_peg_off_the_pocket_tips_on_its_rim_and_reads_a_torque() -> None:
    b = at(bench(), 0, 300, 80)
    b.act("grip", [])
    at(b, 0, 0, 150)
    centred = at(b, 0, 0, 118)  # the peg's bottom (80 below the tool) 22 mm below the block's top, in the pocket
    assert centred.read("Fz") == pytest.approx(0)
    assert centred.read("Tx") == pytest.approx(0) and centred.read("Ty") == pytest.approx(0)
    at(b, 0, 0, 150)
    off = at(b, 15, 0, 138)  # 15 mm off: part of the peg's bottom lands 2 mm into the block's top beside it
    fz, ty, tx = off.read("Fz"), off.read("Ty"), off.read("Tx")
    assert fz > 0
    assert abs(ty) > 0.01 and tx == pytest.approx(0, abs=1e-9)  # a tilt about the tool's y: towards the hole


def test_the_pocket_floor_stops_the_peg() -> None:
    b = at(bench(), 0, 300, 80)
    b.act("grip", [])
    at(b, 0, 0, 150)
    at(b, 0, 0, 98)  # the peg's bottom at z = 18: 2 mm into the pocket's floor (z = 20)
    assert b.read("Fz") == pytest.approx(10 * 2 * 9)  # the bottom cap's 9 surface points, 2 mm each
    with pytest.raises(BackendError, match="the peg it holds would drive 10 mm into the block"):
        at(b, 0, 0, 90)


def test_the_paper_switch_like_contact_still_reads_while_touching() -> None:
    text = edited('axis = "Fz"\nstiffness = 10', "contact = 20")
    b = bench(text)
    assert b.read("Fz") == 0
    assert at(b, 0, 300, 80.5).read("Fz") == 20  # resting within 1 mm above the peg's top
    assert at(b, 0, 300 - 9.5, 40).read("Fz") == 20  # pressing 0.5 mm into its side: any face
    assert at(b, 0, 300 - 10.5, 40).read("Fz") == 0  # beside it, not pressing: a probe going down past it
    assert at(b, 0, 300 - 12, 40).read("Fz") == 0


# ---- shapes, supports, grasping, collisions -----------------------------------------------------------


def test_objects_stand_on_their_supports_and_move_with_them() -> None:
    b = bench()
    assert b._bodies["crate"].position == pytest.approx((500, 0, 300))  # on the lift's top (200) + its height
    lifted = bench(edited("offsets.z = { normal = [0, 0] }", "offsets.z = { normal = [-35, 0] }"))
    crate = lifted._bodies["crate"]
    assert crate.position == pytest.approx((500, 0, 265)) and crate.nominal == pytest.approx((500, 0, 300))
    assert mm(at(lifted, 480, 0, 500), "Laser") == pytest.approx(235, abs=1)
    # Reports' truth is about the first object: the block, on the table; lower the table and it follows.
    lowered = bench(
        edited("pose = { x = 0, y = 0, z = 0 }", "pose = { x = 0, y = 0, z = 0 }\noffsets.z = { normal = [-35, 0] }")
    )
    assert lowered.truth(Pose(0, 0, 60, **DOWN), "TRANSLATION", "Z") == pytest.approx(35)  # tool z: world -z


def test_offsets_on_every_degree_of_freedom() -> None:
    tilted = bench(
        edited(
            "cavity = { diameter = 22, depth = 40 }",
            "cavity = { diameter = 22, depth = 40 }\noffsets.c = { normal = [3, 0] }",
        )
    )
    assert tilted._bodies["block"].tilted
    assert tilted.truth(Pose(0, 0, 60), "ROTATION", "X") == pytest.approx(3)
    # Tilted 3° about x through its top centre, the block's top at y = 40 rises by 40·tan 3°.
    assert mm(at(tilted, -10, 40, 300), "Laser") == pytest.approx(240 - 40 * math.tan(math.radians(3)), abs=1)


def test_grasping_works_on_each_shape_and_refuses_a_cavity() -> None:
    b = at(bench(), 0, 300, 80.5)
    b.act("grip", [])  # the peg's top cap
    b.act("drop", [])
    b = at(bench(), 0, 0, 60)
    with pytest.raises(BackendError, match="over the block's cavity"):
        b.act("grip", [])
    b = at(bench(), 30, 0, 60)  # beside the pocket, on the block's top: 30 mm off centre, tolerance 10
    with pytest.raises(BackendError, match=r"30\.0 mm across the block"):
        b.act("grip", [])
    at(b, 500, 0, 300).act("grip", [])  # the crate on the lift


def test_collisions_are_checked_for_each_shape() -> None:
    b = bench()
    with pytest.raises(BackendError, match="the tool would drive 8 mm into the peg"):
        at(b, 0, 300, 72)
    with pytest.raises(BackendError, match="the tool would drive 10 mm into the lift"):
        at(b, 600, 100, 190)
    at(b, 0, 0, 30)  # down the pocket: no collision
    assert b.pose().z == 30


def test_a_through_hole_lets_a_ray_pass() -> None:
    b = bench(edited("cavity = { diameter = 22, depth = 40 }", "cavity = { diameter = 22, depth = 60 }"))
    assert mm(at(b, 20, 0, 300), "Laser") == pytest.approx(300, abs=1)  # through the block to the table


def test_a_lying_cylinder_is_round_to_a_ray() -> None:
    text = edited(
        'shape = "cylinder"\ndiameter = 20\nlength = 80\npose = { x = 0, y = 300 }',
        'shape = "cylinder"\ndiameter = 20\nlength = 80\naxis = "y"\npose = { x = 0, y = 300 }',
    )
    b = bench(text)
    assert b._bodies["peg"].position[2] == pytest.approx(20)  # resting: its top line at its diameter
    assert mm(at(b, 20, 300, 300), "Laser") == pytest.approx(280, abs=1)  # over its top line
    off = 300 - (20 - 10 + math.sqrt(100 - 36))  # 6 mm beside the top line the surface is lower
    assert mm(at(b, 26, 300, 300), "Laser") == pytest.approx(off, abs=1)
    # In the bounding box's corner beside the round surface there is nothing to collide with; 8 mm below the
    # top line there is.
    at(b, 9.9, 300, 19)
    with pytest.raises(BackendError, match="the tool would drive 8 mm into the peg"):
        at(b, 0, 300, 12)
    at(b, 0, 300, 20.5).act("grip", [])  # on its top line


# ---- bad cells ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("beam = { angle = 6, rays = 9 }", "beam = { angle = 0 }", "sensors.Spot.beam.angle: expected the beam's"),
        ("beam = { angle = 6, rays = 9 }", "beam = { angle = 180 }", "sensors.Spot.beam.angle: expected"),
        ("beam = { angle = 6, rays = 9 }", 'beam = "wide"', 'sensors.Spot.beam: expected "gp2d12" or'),
        ("mount = [20, 0, 0]\ndirection = [0, 0, 1]", "mount = [20, 0, 0]\ndirection = [0, 0, -1]",
         "sensors.Laser.direction: expected a direction in the tool frame that looks away from the robot"),
        ("mount = [20, 0, 0]\ndirection = [0, 0, 1]", "mount = [20, 0, 0]\ndirection = [0, 0, 0]",
         "sensors.Laser.direction: expected a non-zero vector"),
        ("size = [100, 100, 60]", "size = [100, -100, 60]", "objects.block.size: expected [width, length, height]"),
        ("diameter = 20\n", "diameter = -20\n", "objects.peg.diameter: expected a positive number in mm"),
        ("length = 80\n", "length = 0\n", "objects.peg.length: expected a positive number in mm"),
        ("cavity = { diameter = 22, depth = 40 }", "cavity = { diameter = 22, depth = -4 }",
         "objects.block.cavity.depth: expected a positive number in mm"),
        ("cavity = { diameter = 22, depth = 40 }", "cavity = { size = [22, 0, 10] }",
         "objects.block.cavity.size: expected [width, length, depth] in mm, all positive"),
        ("cavity = { diameter = 22, depth = 40 }", "cavity = { diameter = 22, depth = 70 }",
         "objects.block.cavity: expected a depth of at most the height"),
        ("cavity = { diameter = 22, depth = 40 }", "cavity = { diameter = 22, depth = 10, at = [45, 0] }",
         "objects.block.cavity: expected a cavity that lies within the top face"),
        ('on = "lift"', 'on = "shelf"', 'objects.crate.on: expected the name of a support (known: table, lift)'),
        ('shape = "cylinder"\ndiameter = 20', 'shape = "cylinder"\nsize = [1, 2, 3]\ndiameter = 20',
         "objects.peg.size: not a key of a cylinder"),
        ('size = [300, 300, 200]', 'size = [300, 300, -200]', "supports.lift.size: expected"),
        ('axis = "Fx"\nstiffness = 10', 'axis = "Fw"\nstiffness = 10', 'sensors.Fx.axis: expected one of "Fx"'),
        ('axis = "Fx"\nstiffness = 10', 'axis = "Fx"\ncontact = 10', "sensors.Fx.contact: expected stiffness"),
        ('axis = "Fx"\nstiffness = 10', 'axis = "Fx"', "sensors.Fx: expected exactly one of contact"),
        ('frame = "tool"', 'frame = "flange"', 'sensors.Laser.frame: expected one of "world", "tool"'),
    ],
)  # fmt: skip
def test_bad_cells_name_the_key(old: str, new: str, message: str) -> None:
    with pytest.raises(ConfigError) as info:
        parse_cell(edited(old, new), "workbench.cell.toml")
    assert info.value.exit_code == 65
    assert message in str(info.value), str(info.value)


def test_the_bench_cell_loads_from_its_file() -> None:
    cell = load_cell(BENCH)
    assert set(cell.supports) == {"table", "lift"} and set(cell.objects) == {"block", "peg", "crate"}
    assert cell.objects["peg"].shape.kind == "cylinder" and cell.objects["peg"].size == (20, 20, 80)
    assert cell.conveyor_height is None


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("direction = [0, 0, 1]", "direction = [0, 0, -1]", "sensors.Laser.direction"),  # into the flange
        ("beam = { angle = 6, rays = 9 }", "beam = { angle = 0 }", "sensors.Spot.beam.angle"),
        ("beam = { angle = 6, rays = 9 }", "beam = { angle = 180 }", "sensors.Spot.beam.angle"),
        ("size = [100, 100, 60]", "size = [100, 100, -60]", "objects.block.size"),
    ],
)
def test_rp_refuses_a_bad_cell_with_65_naming_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM task() { MOVE HERE; }\n")
    (tmp_path / "task.cell.toml").write_text(edited(old, new))
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "check", str(program)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 65, result.stderr
    assert re.search(rf"task\.cell\.toml:\d+:\d+: error: {re.escape(key)}: expected", result.stderr), result.stderr
    assert "Traceback" not in result.stderr


def test_a_cell_based_on_another_replaces_a_cavity_or_a_shape_whole(tmp_path: Path) -> None:
    (tmp_path / "bench.cell.toml").write_text(BENCH_TEXT)
    child = tmp_path / "child.cell.toml"
    child.write_text(
        '[cell]\nbase = "bench.cell.toml"\n'
        "[objects.block]\ncavity = { size = [30, 20, 10] }\n"  # the round hole's diameter and depth go
        '[objects.peg]\nshape = "box"\nsize = [20, 20, 80]\n'  # the cylinder's diameter and length go
    )
    cell = load_cell(child)
    block, peg = cell.objects["block"], cell.objects["peg"]
    assert block.shape.cavity is not None and block.shape.cavity.shape == "box"
    assert block.shape.cavity.size == (30, 20, 10)
    assert peg.shape.kind == "box" and peg.size == (20, 20, 80) and peg.on == "table"


def _doc_blocks() -> list[str]:
    text = (Path(__file__).resolve().parents[1] / "docs" / "cell.md").read_text(encoding="utf-8")
    return re.findall(r"```toml\n(.*?)```", text, flags=re.DOTALL)


def test_the_examples_in_docs_cell_md_load() -> None:
    # The bench with the example tables added (a table of the same name replaces the bench's), and each
    # `beam = …` line on the bench's Spot sensor: what docs/cell.md shows is what a cell may say.
    blocks = _doc_blocks()
    assert len(blocks) >= 4
    for block in blocks:
        if block.lstrip().startswith("["):
            names = re.findall(r"^\[(\S+)\]", block, flags=re.MULTILINE)
            base = BENCH_TEXT
            for name in names:  # drop the bench's table of that name, if any
                base = re.sub(rf"^\[{re.escape(name)}\].*?(?=^\[|\Z)", "", base, flags=re.DOTALL | re.MULTILINE)
            cell = parse_cell(base + "\n" + block, "doc.cell.toml")
            for name in names:  # [sensors.Spot]: that sensor; [poses]: the table, not empty
                table, _, key = name.partition(".")
                assert (key in getattr(cell, table)) if key else getattr(cell, table), name
        else:
            for line in block.strip().splitlines():
                parse_cell(edited("beam = { angle = 6, rays = 9 }", line.split("#")[0].strip()), "doc.cell.toml")
