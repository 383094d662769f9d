"""A distance sensor pointing nowhere (issue 11): refused when the cell loads, else named at its first fault.

The load-time check is conservative (src/rplang/backends/sim/sight.py): it refuses only a sensor none of whose
rays can meet a solid within its valid range wherever the cell's objects and supports may lie or the robot may
carry one; a sensor that might see something is left to its first reading, whose fault names the line that aims it.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from rplang.backends.base import BackendError
from rplang.backends.sim import SimBackend, load_cell
from rplang.backends.sim.sight import reach_boxes
from rplang.errors import ConfigError
from rplang.geometry import Pose

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "programs" / "box_height.cell.toml"
BOX_TEXT = BOX.read_text(encoding="utf-8")
LASER = "mount = [600, 100, 750]"  # the laser above the table, looking straight down
AIM = "direction = [0, 0, -1]"


def cell_file(tmp_path: Path, mount: str, direction: str) -> Path:
    """box_height's cell with its laser's mount and direction lines replaced."""
    lines = BOX_TEXT.splitlines()
    at = [next(i for i, line in enumerate(lines) if line.startswith(start)) for start in (LASER, AIM)]
    lines[at[0]], lines[at[1]] = f"mount = {mount}", f"direction = {direction}"
    path = tmp_path / "box.cell.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def line_of(path: Path, text: str) -> int:
    return next(n for n, line in enumerate(path.read_text().splitlines(), 1) if line.startswith(text))


def test_a_sensor_outside_the_cell_looking_away_is_refused_at_its_direction_line(tmp_path: Path) -> None:
    # On a pillar 600 mm beyond the workspace's -y edge, looking further away: nothing can ever be there.
    path = cell_file(tmp_path, "[600, -1400, 300]", "[0, -1, 0]")
    with pytest.raises(ConfigError) as info:
        load_cell(path)
    error = info.value
    assert error.exit_code == 65
    assert error.span is not None and (error.span.file, error.span.line) == (str(path), line_of(path, "direction ="))
    assert "sensors.Laser.direction: the sensor Laser points nowhere" in error.message
    assert f"rp view {path}" in error.message


def test_the_same_sensor_looking_into_the_cell_loads(tmp_path: Path) -> None:
    load_cell(cell_file(tmp_path, "[600, -1400, 300]", "[0, 1, 0]"))  # towards the workspace: a carton may pass


def test_a_solid_only_beyond_the_valid_range_is_nowhere_too(tmp_path: Path) -> None:
    # Looking down from 2.2 m with 600 mm of range: the tool goes no higher than 1000 mm, a carton it carries (538 mm
    # across) reaches no higher than 1538 mm, and the valid range (100 to 600 mm: 2100 down to 1600) meets nothing.
    with pytest.raises(ConfigError, match="the sensor Laser points nowhere"):
        load_cell(cell_file(tmp_path, "[600, 100, 2200]", "[0, 0, -1]"))
    load_cell(cell_file(tmp_path, "[600, 100, 2100]", "[0, 0, -1]"))  # 100 mm lower: a carton held high may pass


def test_rp_check_exits_65_with_the_cell_line(tmp_path: Path) -> None:
    path = cell_file(tmp_path, "[600, -1400, 300]", "[0, -1, 0]")
    program = tmp_path / "box.rp"
    program.write_text((ROOT / "programs" / "box_height.rp").read_text(encoding="utf-8"))
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "check", str(program)], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 65, result.stderr
    assert f"{path}:{line_of(path, 'direction =')}:1" in result.stderr
    assert "Laser points nowhere" in result.stderr and "Traceback" not in result.stderr


def test_a_sensor_that_may_see_a_carried_object_is_left_to_its_first_reading(tmp_path: Path) -> None:
    # Looking up from above the table: nothing there but a carton the robot might lift into the beam. It loads;
    # the reading faults, and the fault names the line that aims the sensor.
    path = cell_file(tmp_path, "[600, 100, 750]", "[0, 0, 1]")
    backend = SimBackend(load_cell(path))
    backend.move(Pose(600, 0, 500, 0, 180, 0), "PTP")
    with pytest.raises(BackendError) as info:
        backend.read("Laser")
    assert "no object in view" in str(info.value)
    assert f"its direction is set at {path}:{line_of(path, 'direction =')}:1" in str(info.value)


def test_the_bounds_hold_every_placement_the_simulator_draws() -> None:
    # The check is only as conservative as its boxes: every solid of every execution lies inside its own.
    for path in [*sorted((ROOT / "programs").glob("*.cell.toml")), ROOT / "tests" / "cells" / "workbench.cell.toml"]:
        cell = load_cell(path)
        boxes = reach_boxes(cell)
        assert len(boxes) == len(cell.supports) + len(cell.objects) + 1  # and the tool's reach for a carried one
        backend = SimBackend(cell, seed=7)
        for execution in range(1, 101):
            objects, supports = backend.placed(execution)
            for body, box in zip([*supports.values(), *objects.values()], boxes, strict=False):
                centre = body.centre()
                for i in range(3):
                    assert box[i][0] <= centre[i] - body.reach and centre[i] + body.reach <= box[i][1], (path, body)
