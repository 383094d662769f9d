"""Issue 11 item 7: a changed cell is never mixed in silently.

The backend describes each sensor (kind, characteristic, unit, mount, serial: which unit); the store keeps
that description with every mapping that reads it and, when it changes between runs, archives the mapping's
data with a warning, as for a changed POSITION. What only changes how well a sensor is read (noise, its update
period) keeps it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang.api import load, run
from rplang.backends.base import SensorInfo
from rplang.backends.sim import SimBackend, parse_cell
from rplang.backends.sim.cell import default_cell_path
from rplang.store import Store

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "pickup_rod.rp"
PAPER = default_cell_path().read_text(encoding="utf-8")


def executions(store: Store, cell_text: str, n: int = 3) -> list[str]:
    warnings: list[str] = []
    backend = SimBackend(parse_cell(cell_text, "task.cell.toml"), seed=2)
    run(load(PROGRAM, backend=backend), n, out=lambda _: None, store=store, warn=warnings.append)
    return warnings


def changed(old: str, new: str) -> str:
    assert old in PAPER, old
    return PAPER.replace(old, new, 1)


def test_the_simulator_describes_each_sensor() -> None:
    sensors = SimBackend().sensors()
    s1, force = sensors["Sensor1"], sensors["ForceZ"]
    assert (s1.kind, s1.unit) == ("distance", "counts")
    assert s1.characteristic.startswith("gp2d12, valid 100-800 mm")
    assert s1.mount == "world [220, 0, 140] looking [1, 0, 0]"
    assert (force.kind, force.unit, force.characteristic) == ("force", "N", "contact 20 N")
    assert s1.serial == "cell.units 0"  # its gain and offset are drawn from cell.units
    assert force.serial == ""  # every force sensor of a cell is alike
    assert SensorInfo("x").description() == {"kind": "", "characteristic": "", "unit": "", "mount": "", "serial": ""}


@pytest.mark.parametrize(
    ("old", "new", "what"),
    [
        ('characteristic = "gp2d12"', "characteristic = { linear = [3.0, -0.003], valid = [100, 800] }",
         "the sensor Sensor1's characteristic (gp2d12, valid 100-800 mm; 10-bit ADC at 5 V -> linear 3 V"),
        ("mount = [220, 0, 140]", "mount = [230, 0, 140]", "the sensor Sensor1's mount (world [220, 0, 140]"),
        ("adc_bits = 10 ", "adc_bits = 12 ", "the sensor Sensor1's characteristic"),
        ("units = 0 ", "units = 3 ", "the sensor Sensor1's serial (cell.units 0 -> cell.units 3)"),
    ],
)  # fmt: skip
def test_a_changed_sensor_archives_its_mappings_data_with_a_warning(
    tmp_path: Path, old: str, new: str, what: str
) -> None:
    with Store(tmp_path / "s.sqlite") as store:
        assert executions(store, PAPER) == []
        learnt = {m.name: len(m.tuples) for m in store.active()}
        assert learnt["Distance"] > 0
        warnings = executions(store, changed(old, new))
        both = [w for w in warnings if what in w]
        assert len(both) == 2, warnings  # Distance and Rotation both read Sensor1
        assert all("archived" in w and "starts afresh" in w for w in both)
        assert store.archived_count() == 2
        # Only what the new sensor gave: the tuples of the second run's executions (4 to 6), none before.
        assert all(t.execution > 3 for m in store.active() for t in m.tuples)


def test_a_change_to_one_sensor_keeps_the_mappings_that_do_not_read_it(tmp_path: Path) -> None:
    with Store(tmp_path / "s.sqlite") as store:
        executions(store, PAPER)
        warnings = executions(store, changed("mount = [220, 440, 140]", "mount = [220, 450, 140]"))
        assert [w.split(":")[0] for w in warnings] == ["mapping Rotation"]  # Distance reads Sensor1 only
        assert store.archived_count() == 1


def test_noise_and_timing_are_not_a_new_sensor(tmp_path: Path) -> None:
    with Store(tmp_path / "s.sqlite") as store:
        executions(store, PAPER)
        quieter = changed("noise = 0.010 ", "noise = 0.005 ").replace(
            "update_period = [38.3, 9.6]", "update_period = [30, 5]"
        )
        assert executions(store, quieter) == []
        assert store.archived_count() == 0


def test_other_units_of_sensors_alike_are_not_a_new_sensor(tmp_path: Path) -> None:
    # Without a gain or offset spread every unit is the same: cell.units changes nothing they read.
    alike = PAPER.replace("gain_spread = 0.12", "gain_spread = 0").replace("offset_spread = 0.15", "offset_spread = 0")
    with Store(tmp_path / "s.sqlite") as store:
        executions(store, alike)
        assert executions(store, alike.replace("units = 0 ", "units = 3 ", 1)) == []
        assert store.archived_count() == 0


def test_the_description_is_kept_with_the_mapping(tmp_path: Path) -> None:
    with Store(tmp_path / "s.sqlite") as store:
        executions(store, PAPER, 1)
    with Store(tmp_path / "s.sqlite", read_only=True) as store:
        stored = store.find("Rotation")
        assert stored is not None and stored.sensors is not None
        assert set(stored.sensors) == {"Sensor1", "Sensor2"}
        assert stored.sensors["Sensor2"]["mount"] == "world [220, 440, 140] looking [1, 0, 0]"


def test_rp_calib_show_says_which_sensors_the_data_was_learnt_with(tmp_path: Path) -> None:
    from rplang.calib import show_lines

    with Store(tmp_path / "s.sqlite") as store:
        executions(store, PAPER, 1)
        lines = show_lines(store, "Distance")
    assert "  sensor Sensor1: distance; gp2d12, valid 100-800 mm; 10-bit ADC at 5 V; world [220, 0, 140]" in "\n".join(
        lines
    )


def test_a_backend_that_describes_less_contradicts_nothing() -> None:
    # Learnt on the simulator, continued on a backend that knows only each sensor's unit (a real robot's
    # driver may not know the curve or the mount): nothing is archived, and what the simulator said is kept.
    from rplang.store import _described, _sensor_change

    sim = {"Sensor1": {"kind": "distance", "characteristic": "gp2d12", "unit": "counts", "mount": "world [0, 0, 0]"}}
    robot = {"Sensor1": {"kind": "", "characteristic": "", "unit": "counts", "mount": ""}}
    assert _sensor_change(sim, robot) is None
    assert _described(sim, robot) == sim
    other = {"Sensor1": {"kind": "", "characteristic": "", "unit": "V", "mount": ""}}
    assert _sensor_change(sim, other) == "the sensor Sensor1's unit (counts -> V)"
