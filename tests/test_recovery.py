"""Error recovery on the simulated cell: TRY … ON ERROR, RETRY's bound, and the state a handler sees."""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang.api import load, load_source, run
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.errors import RpRuntimeError

ROOT = Path(__file__).resolve().parents[1]
PICKUP = ROOT / "programs" / "pickup_rod.rp"
LEAKY = Path(__file__).parent / "cells" / "leaky_seal.cell.toml"


def _leaky(seed: int = 0) -> SimBackend:
    return SimBackend(load_cell(LEAKY), seed=seed)


def test_the_pickup_program_loses_no_execution_to_a_first_grasp_that_fails() -> None:
    report = run(load(PICKUP, backend=_leaky()), 40, out=lambda line: None)
    assert report.failures == 0
    # The same cell without the TRY: its first grasps do fail, and each such execution is lost.
    plain = PICKUP.read_text(encoding="utf-8")
    start, end = plain.index("  TRY {\n    vacuumOn();"), plain.index("  MOVE LIN HERE + {z: 20};\n}")
    plain = plain[:start] + "  vacuumOn();\n" + plain[end:]
    lost = run(load_source(plain, str(PICKUP), backend=_leaky()), 40, out=lambda line: None)
    assert lost.failures >= 1
    assert all("the cup did not seal" in str(r.error) for r in lost.failed)


def test_the_retry_is_bounded_and_the_error_then_propagates() -> None:
    source = """
PROGRAM main() {
  MOVE {x: 600, y: 0, z: 400, b: 180};  // nothing under the cup here
  tries = 0;
  TRY {
    tries = tries + 1;
    vacuumOn();
  } ON ERROR ACTION {
    PRINT errorKind(), tries;
    RETRY 2;
  }
}
"""
    out: list[str] = []
    loaded = load_source(source, "retry.rp", backend=SimBackend(load_cell(ROOT / "programs" / "pickup_rod.cell.toml")))
    with pytest.raises(RpRuntimeError) as info:
        run(loaded, 1, out=out.append, stop_on_error=True)
    assert out == ["ACTION 1", "ACTION 2", "ACTION 3"]  # the first try and two retries, each handled
    assert "the grasp failed: no object under the gripper" in info.value.message
    assert info.value.span is not None and info.value.span.line == 7
    assert any("run again 2 times" in note for note in info.value.notes)


def test_a_refused_motion_did_not_move_the_robot_and_other_kinds_pass_through() -> None:
    source = """
PROGRAM main() {
  start = HERE;
  TRY {
    TRY {
      MOVE start + {z: 5000};  // beyond the workspace: refused
    } ON ERROR SENSOR {
      PRINT "not a sensor fault";
    }
  } ON ERROR MOTION {
    PRINT errorKind(), HERE == start;
  }
}
"""
    out: list[str] = []
    run(load_source(source, "refused.rp", backend=SimBackend()), 1, out=out.append, stop_on_error=True)
    assert out == ["MOTION TRUE"]


def test_a_safety_limit_is_no_error_a_handler_catches() -> None:
    source = 'PROGRAM main() {\n  TRY { DO x = 1; WHILE TRUE } ON ERROR { PRINT "caught"; }\n}\n'
    out: list[str] = []
    with pytest.raises(RpRuntimeError, match="step budget"):
        run(
            load_source(source, "endless.rp", backend=SimBackend()),
            1,
            out=out.append,
            max_steps=1000,
            stop_on_error=True,
        )
    assert out == []
