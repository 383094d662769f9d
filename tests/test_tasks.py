"""The three tasks of issue 11 (programs/box_height, pocket_centre, peg_in_hole), each on its own cell.

Each is run as a user would (the ``rp`` fixture, the cell beside the program) and must learn, by the paper's
rates (docs/report.md): a Case 1 hit is an update at the estimate's pose, a Case 2 hit a correction in one
motion. The goals of docs/tasks.md (last 20 >= 95 % for Case 1, >= 90 % for Case 2) are over 20 seeds
(benchmarks/tasks.py: every seed at 100 % for box_height, the worst at 90 % for peg_in_hole, 80 % for
pocket_centre); these runs check one seed each against the goal, with one miss in the last 20 allowed.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from rplang.api import load
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.geometry import Pose
from rplang.session import Session
from rplang.sweep.oracle import oracle
from rplang.testing import RpTester

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"


def test_the_carton_height_is_learnt_from_a_falling_laser_curve(rp: RpTester) -> None:
    report = rp.run(PROGRAMS / "box_height.rp", executions=60, seed=4)
    height = report.summary("Height")
    assert not report.failed
    # The cup goes to the estimate's pick pose; a carton felt there is the paper's hit (the update at x_est).
    assert height.last is not None and height.last >= 0.95
    assert height.hit_rate is not None and height.hit_rate >= 0.9  # the first executions learn the units' gain
    hits = [e.mappings["Height"] for e in report.executions if e.mappings["Height"].hit]
    assert hits and all(abs((m.x_true or 0) - (m.x_est or 0)) < 4 for m in hits)  # within the bellows' give
    data = report.calibrations()["Height"]["tuples"]
    higher = sorted(data, key=lambda t: t[0])
    assert higher[0][1] > higher[-1][1]  # the signal falls as the carton rises: a decreasing curve
    # the program asks stoppedEarly() about the fast descent, and the slow one always meets the carton: no warning
    assert report.warnings == {}


def test_the_carton_is_found_by_the_guarded_descent_even_when_the_estimate_is_off(rp: RpTester) -> None:
    # The laser scripted to read its reference: the estimate says "at p_top"; the guarded descents find the carton.
    backend = rp.backend(PROGRAMS / "box_height.rp", seed=2)
    s_ref = backend.measure_reference(["Laser"], 10)["Laser"]
    report = rp.run(PROGRAMS / "box_height.rp", executions=8, seed=2, sensors={"Laser": round(s_ref)})
    assert not report.failed
    found = [e.mappings["Height"] for e in report.executions]
    far = [m for m in found if abs(m.x_true or 0) > 15]
    assert far and all(m.searched for m in far)
    # ...and a carton the estimate's pose meets within the bellows' give is a hit, not a search
    near = [m for m in found if abs(m.x_true or 0) < 2]
    assert all(m.hit and not m.searched for m in near)


def test_the_tool_is_centred_in_the_pocket_by_sensors_on_the_tool(rp: RpTester) -> None:
    report = rp.run(PROGRAMS / "pocket_centre.rp", executions=60, seed=4)
    centre = report.summary("Centre")
    assert not report.failed
    assert centre.case == 2
    assert centre.last is not None and centre.last >= 0.9  # one motion in the last 20
    assert centre.corrections is not None and centre.corrections < 1.3


def test_the_peg_goes_in_and_a_miss_is_found_by_the_torque_led_search(rp: RpTester) -> None:
    report = rp.run(PROGRAMS / "peg_in_hole.rp", executions=60, seed=4)
    hole = report.summary("HoleX")
    assert not report.failed
    # In at the estimate is the paper's hit (the update at x_est); on the rim, the search and the centring.
    assert hole.last is not None and hole.last >= 0.95
    # the first executions start from the bisecting line, 30 % too flat: some land on the rim and search
    assert hole.searches >= 1
    for e in report.executions:
        m = e.mappings["HoleX"]
        assert m.hit != m.searched
        assert (e.moves > 6) == m.searched  # the search's steps and the centring are motions of their own
        if m.hit:  # the peg went in at the estimate: within the hole's play (3 mm) of its centre, and the
            assert abs((m.x_true or 0) - (m.x_est or 0)) < 3.5  # a graze of its edge the spring contact lets by


def test_the_peg_search_probes_the_side_the_torque_points_to_first(rp: RpTester) -> None:
    # The laser scripted to read its reference: every insertion starts over the nominal hole and must search.
    program = PROGRAMS / "peg_in_hole.rp"
    first_side_right = searched = 0
    for seed in (5, 6, 7):
        s_ref = rp.backend(program, seed=seed).measure_reference(["Laser"], 10)["Laser"]
        report = rp.run(program, executions=10, seed=seed, sensors={"Laser": round(s_ref)})
        assert not report.failed
        for e in report.executions:
            m = e.mappings["HoleX"]
            assert m.x_true is not None
            if abs(m.x_true) > 4:  # off by more than the hole's play: the peg landed on the rim
                probes = (e.moves - 9) // 3  # each probe: up, across, down (9: the 6 without a search, 3 to centre)
                assert m.searched and 1 <= probes <= 24
                searched += 1
                first_side_right += probes % 2 == 1  # odd probes are on the side the torque chose
    assert searched >= 15
    assert first_side_right >= 0.8 * searched


def test_the_oracle_curve_of_tool_mounted_sensors_read_through_frame_world(rp: RpTester, tmp_path: Path) -> None:
    # pocket_centre's sensors ride on the tool, which points down: the tool's x is the world's -x, so the same
    # mapping meant in FRAME WORLD has the mirrored change function. The oracle (run.calibration = "oracle")
    # must sample it with the tool at the POSITION as it is oriented there, moved along the world's x.
    program = PROGRAMS / "pocket_centre.rp"
    cell = load_cell(program.with_suffix(".cell.toml"))
    tool_frame = load(program, backend=SimBackend(cell)).program.mappings["Centre"]
    world_frame = dataclasses.replace(tool_frame, frame="world")
    p_in = Pose(600, 0, 180, 0, 180, 0)
    make = oracle(SimBackend(cell, seed=3, units=3))
    in_tool = dict(make(tool_frame, p_in).spec.initial_table)
    in_world = dict(make(world_frame, p_in).spec.initial_table)
    assert len(in_tool) == len(in_world) > 40
    assert in_tool[-30.0] < -100  # the curve falls steeply: a mirror is not the curve itself
    for x, s in in_world.items():
        assert s == pytest.approx(in_tool[-x], abs=1.0)
    # The oracle, frozen on that curve, centres the tool in one motion in every execution.
    world_program = tmp_path / "pocket_world.rp"
    world_program.write_text(program.read_text().replace("MODIFIES  TRUE;", "MODIFIES  TRUE; FRAME WORLD;"))
    loaded = load(world_program, backend=SimBackend(cell))
    backend = SimBackend(cell, seed=3, units=3)
    report = Session(loaded.program, backend, loaded.builtins, out=lambda _: None, calibration=oracle(backend)).run(20)
    assert not report.failed
    assert report.summary("Centre").hit_rate == 1.0
