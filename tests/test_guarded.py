"""Guarded motions: ``MOVE LIN p UNTIL cond;``, ``stoppedEarly()``, the backend's ``move_until``."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest

from rplang import ast
from rplang.api import load_source, run
from rplang.backends.fake import FakeBackend
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import Cell, load_cell
from rplang.errors import ErrorList, RpRuntimeError
from rplang.geometry import Pose
from rplang.parser import parse
from rplang.trace import Tracer

PAPER_CELL = Path(__file__).parent.parent / "programs" / "pickup_rod.cell.toml"

# The rod lies still at x = 600 (no offsets), its top face at z = 150; ForceZ updates every 4 ms; LIN at 250 mm/s.
PROBE = """
POSE above = {x: 600, y: 0, z: 200, a: 0, b: 180, c: 0};
POSE below = {x: 600, y: 0, z: 130, a: 0, b: 180, c: 0};
PROGRAM probe() {
  MOVE above;
  MOVE LIN below UNTIL ForceZ() > 5;
  PRINT HERE.z, stoppedEarly();
}
"""


def still_cell(tmp_path: Path) -> Cell:
    """The paper's cell with the rod lying still at its nominal pose in every execution."""
    text = PAPER_CELL.read_text(encoding="utf-8")
    text = "\n".join(line for line in text.splitlines() if not line.startswith("offsets."))
    cell = tmp_path / "still.cell.toml"
    cell.write_text(text, encoding="utf-8")
    return load_cell(cell)


@pytest.fixture
def still_rod(tmp_path: Path) -> SimBackend:
    return SimBackend(still_cell(tmp_path), seed=3)


def test_until_parses_onto_the_move() -> None:
    module = parse("PROGRAM p() { MOVE LIN HERE UNTIL TRUE; MOVE HERE; }")
    routine = module.decls[0]
    assert isinstance(routine, ast.Routine)
    guarded, plain = routine.body
    assert isinstance(guarded, ast.Move) and isinstance(guarded.until, ast.Bool)
    assert guarded.kind == "LIN"
    assert isinstance(plain, ast.Move) and plain.until is None


def test_until_needs_a_truth_value() -> None:
    with pytest.raises(ErrorList) as raised:
        load_source("PROGRAM p() { MOVE LIN HERE UNTIL 3; }", "t.rp", backend=FakeBackend())
    [error] = raised.value.errors
    assert "UNTIL needs a bool" in error.message


def test_the_tool_stops_where_contact_began(still_rod: SimBackend) -> None:
    out: list[str] = []
    text = io.StringIO()
    run(load_source(PROBE, "probe.rp", backend=still_rod), out=out.append, tracer=Tracer(text=text))
    assert "LIN towards {x: 600, y: 0, z: 130, a: 0, b: 180, c: 0} UNTIL: stopped early at" in text.getvalue()
    z, early = out[0].split()
    # contact is read within 1 mm above the top face; one 4 ms update at 250 mm/s is 1 mm more travel
    assert 149.0 <= float(z) <= 151.0
    assert early == "TRUE"


def test_an_unmet_condition_ends_at_the_target_with_a_warning(still_rod: SimBackend) -> None:
    source = PROBE.replace("x: 600, y: 0, z: 130", "x: 900, y: 0, z: 130").replace(", stoppedEarly()", "")
    out: list[str] = []
    report = run(load_source(source, "probe.rp", backend=still_rod), 2, out=out.append)
    assert out == ["130", "130"]
    assert report.failures == 0
    [(warning, times)] = report.warnings.items()
    assert warning.startswith("probe.rp:6:") and "without meeting its UNTIL condition" in warning
    assert times == 2
    assert report.executions[0].warnings == [warning]


def test_asking_stopped_early_handles_an_unmet_condition(still_rod: SimBackend) -> None:
    source = PROBE.replace("x: 600, y: 0, z: 130", "x: 900, y: 0, z: 130")
    out: list[str] = []
    report = run(load_source(source, "probe.rp", backend=still_rod), out=out.append)
    assert out == ["130 FALSE"]
    assert report.warnings == {}  # the program asked: no warning


def test_a_condition_without_a_sensor_is_checked_along_the_path(still_rod: SimBackend) -> None:
    source = """
    POSE a = {x: 300, y: 0, z: 600, a: 0, b: 180, c: 0};
    POSE b = {x: 800, y: 0, z: 600, a: 0, b: 180, c: 0};
    PROGRAM p() { MOVE a; MOVE LIN b UNTIL HERE.x >= 550; PRINT HERE.x; }
    """
    out: list[str] = []
    run(load_source(source, "p.rp", backend=still_rod), out=out.append)
    # checked every shortest update period (4 ms: 1 mm at 250 mm/s)
    assert 550 <= float(out[0]) <= 551.01


def test_a_path_into_an_object_stops_with_an_error(still_rod: SimBackend) -> None:
    source = PROBE.replace("UNTIL ForceZ() > 5", "UNTIL ForceZ() > 1000")
    loaded = load_source(source, "probe.rp", backend=still_rod)
    with pytest.raises(RpRuntimeError) as raised:
        run(loaded, stop_on_error=True, out=lambda _: None)
    assert re.search(r"would drive \d+ mm into the rod before UNTIL held", str(raised.value))
    assert raised.value.span is not None and raised.value.span.line == 6


def test_stopped_early_before_any_guarded_motion_is_an_error() -> None:
    loaded = load_source("PROGRAM p() { PRINT stoppedEarly(); }", "p.rp", backend=FakeBackend())
    with pytest.raises(RpRuntimeError, match="no guarded motion"):
        run(loaded, stop_on_error=True, out=lambda _: None)


class _NoGuards(FakeBackend):
    """A backend without the optional GuardsMotions protocol."""

    move_until = None  # type: ignore[assignment]


def test_a_backend_without_move_until_refuses_a_guarded_motion() -> None:
    loaded = load_source("PROGRAM p() { MOVE LIN HERE UNTIL TRUE; }", "p.rp", backend=_NoGuards())
    with pytest.raises(RpRuntimeError, match="the fake backend cannot stop a motion on a condition"):
        run(loaded, stop_on_error=True, out=lambda _: None)
    traced = load_source("PROGRAM p() { MOVE LIN HERE UNTIL TRUE; }", "p.rp", backend=_NoGuards())
    with pytest.raises(RpRuntimeError, match="cannot stop a motion on a condition"):  # through the tracer too
        run(traced, stop_on_error=True, out=lambda _: None, tracer=Tracer(text=io.StringIO()))


def test_the_fake_checks_before_and_at_the_target() -> None:
    backend = FakeBackend({"ForceZ": [0.0, 9.0, 0.0, 0.0]})
    source = """
    POSE p = {x: 1};
    PROGRAM q() {
      MOVE LIN p UNTIL ForceZ() > 5; PRINT stoppedEarly();
      MOVE LIN p + {x: 1} UNTIL ForceZ() > 5; PRINT stoppedEarly();
    }
    """
    out: list[str] = []
    run(load_source(source, "q.rp", backend=backend), out=out.append)
    assert out == ["TRUE", "FALSE"]  # 0 before, 9 at the target; then 0 and 0
    assert backend.commands("move_until") == [
        ("move_until", "LIN", Pose(1), True),
        ("move_until", "LIN", Pose(2), False),
    ]


def test_a_sensor_fault_in_the_condition_is_an_error_at_the_reading() -> None:
    backend = FakeBackend({"ForceZ": [0.0, None]})
    loaded = load_source("PROGRAM p() {\n  MOVE LIN HERE + {z: 10} UNTIL ForceZ() > 5;\n}", "p.rp", backend=backend)
    with pytest.raises(RpRuntimeError, match="sensor ForceZ returned no valid reading") as raised:
        run(loaded, stop_on_error=True, out=lambda _: None)
    assert raised.value.span is not None and (raised.value.span.line, raised.value.span.column) == (2, 33)
    assert backend.stopped
