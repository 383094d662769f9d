"""Interpreter: scopes, routines, the backend seam, and the safety nets."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from conftest import Ran
from rplang.api import load_source, run
from rplang.backends.fake import FakeBackend
from rplang.errors import EX_DATAERR, EX_SOFTWARE, ProgramError, RpRuntimeError
from rplang.geometry import Pose

RunText = Callable[..., Ran]


def test_routine_locals_do_not_leak(run_text: RunText) -> None:
    ran = run_text(
        """
        PROCEDURE setX() { x = 5; }
        FUNCTION twice(x) { y = 2 * x; RETURN y; }
        PROGRAM main() { x = 1; setX(); PRINT x, twice(4); }
        """
    )
    assert ran.output == ["1 8"]


def test_recursion_has_its_own_frames(run_text: RunText) -> None:
    ran = run_text(
        """
        FUNCTION depth(n) { local = n; IF n > 0 THEN inner = depth(n - 1); RETURN local; }
        PROGRAM main() { PRINT depth(5); }
        """
    )
    assert ran.output == ["5"]


def test_globals_are_shared_by_every_routine(run_text: RunText) -> None:
    ran = run_text(
        """
        CONST k = 3;
        POSE p = {x: k};
        FUNCTION f() { RETURN p.x + k; }
        PROGRAM main() { PRINT f(); }
        """
    )
    assert ran.output == ["6"]


def test_moves_reach_the_backend_in_order(run_text: RunText) -> None:
    ran = run_text("POSE p = {x: 1}; PROGRAM main() { MOVE p; MOVE LIN p + {z: 5}; }")
    moves = ran.backend.commands("move")
    assert moves == [("move", "PTP", Pose(1)), ("move", "LIN", Pose(1, 0, 5))]


def test_each_execution_resets_the_backend_and_counts(run_text: RunText) -> None:
    ran = run_text("PROGRAM main() { MOVE HERE; }", executions=3)
    assert [e[1] for e in ran.backend.commands("reset")] == [1, 2, 3]
    assert [e.moves for e in ran.report.executions] == [1, 1, 1]


def test_runtime_error_stops_the_backend_and_carries_position() -> None:
    backend = FakeBackend()
    loaded = load_source("PROGRAM main() {\n  MOVE HERE;\n  x = 1 / 0;\n}", "t.rp", backend=backend)
    with pytest.raises(RpRuntimeError) as info:
        run(loaded, stop_on_error=True)
    assert info.value.exit_code == EX_SOFTWARE
    assert info.value.span is not None and (info.value.span.line, info.value.span.column) == (3, 11)
    assert backend.log[-1] == ("stop",)


def test_step_budget_names_the_innermost_loop() -> None:
    source = "PROGRAM main() {\n  FOR i = 1 TO 10 {\n    WHILE TRUE { x = 1; }\n  }\n}"
    loaded = load_source(source, "t.rp", backend=FakeBackend())
    with pytest.raises(RpRuntimeError) as info:
        run(loaded, max_steps=500, stop_on_error=True)
    assert "WHILE loop" in info.value.message and "500" in info.value.message
    assert info.value.span is not None and info.value.span.line == 3


def test_the_budget_is_per_execution() -> None:
    loaded = load_source("PROGRAM main() { FOR i = 1 TO 100 { } }", "t.rp", backend=FakeBackend())
    report = run(loaded, executions=5, max_steps=250)
    assert len(report.executions) == 5


def test_deep_nesting_is_a_program_error_not_a_crash() -> None:
    deep = "x = " + "NOT (" * 5000 + "TRUE" + ")" * 5000 + ";"
    with pytest.raises(ProgramError) as info:
        load_source("PROGRAM main() { " + deep + " }", "t.rp", backend=FakeBackend())
    assert info.value.exit_code == EX_DATAERR
    assert "nested too deeply" in info.value.message


def test_halt_ends_the_run_cleanly(run_text: RunText) -> None:
    ran = run_text("PROGRAM main() {\n  PRINT 1;\n  HALT;\n}", executions=4)
    assert ran.output == ["1"]
    assert ran.report.halted == "test.rp:3"
    assert len(ran.report.executions) == 1


def test_scripted_sensor_can_follow_the_robot(run_text: RunText) -> None:
    backend = FakeBackend({"Probe": lambda b: b.pose().x / 10})
    ran = run_text("PROGRAM main() { MOVE {x: 50}; PRINT Probe(); }", backend=backend)
    assert ran.output == ["5"]


def test_an_action_can_return_a_value(run_text: RunText) -> None:
    from rplang.backends.base import ActionInfo

    backend = FakeBackend(
        {"S": 1.0},
        {"gripped": ActionInfo("gripped", 0, returns="bool")},
        action_results={"gripped": lambda: True},
    )
    ran = run_text('PROGRAM main() { IF gripped() THEN PRINT "yes"; }', backend=backend)
    assert ran.output == ["yes"]


def test_backend_names_are_checked_per_backend() -> None:
    backend = FakeBackend({"Laser": 1.0}, {})
    with pytest.raises(ProgramError) as info:
        load_source("PROGRAM main() { x = Sensor1(); vacuumOn(); }", "t.rp", backend=backend)
    messages = [d.message for d in info.value.diagnostics()]
    assert any("Sensor1" in m for m in messages) and any("vacuumOn" in m for m in messages)


def test_taught_poses_are_global_names(run_text: RunText) -> None:
    backend = FakeBackend(poses={"home": Pose(0, 0, 800)})
    ran = run_text("PROGRAM main() { MOVE home; PRINT HERE.z; }", backend=backend)
    assert ran.output == ["800"]


def test_a_failed_execution_is_recorded_and_the_run_goes_on() -> None:
    backend = FakeBackend({"Sensor1": [1.0, None, 1.0, 1.0]})  # the second reading is a sensor fault
    loaded = load_source("PROGRAM main() {\n  PRINT Sensor1();\n}", "t.rp", backend=backend)
    output: list[str] = []
    report = run(loaded, executions=3, out=output.append)
    assert output == ["1", "1"]
    assert [e.error is not None for e in report.executions] == [False, True, False]
    failed = report.failed[0]
    assert failed.number == 2 and failed.error is not None and failed.error.startswith("t.rp:2:9: ")
    assert ("stop",) in backend.log


def test_an_assigned_built_in_that_fails_leaves_its_variable_unassigned() -> None:
    """``x = time();`` stores into x's slot in the call itself: a failed call stores nothing."""
    from dataclasses import replace

    source = "PROGRAM main() {\n  TRY { x = time(); } ON ERROR { PRINT errorMessage(); }\n  PRINT x;\n}"
    loaded = load_source(source, "t.rp", backend=FakeBackend())
    loaded.builtins["time"] = replace(loaded.builtins["time"], impl=lambda rt, args: float("inf"))
    printed: list[str] = []
    report = run(loaded, 1, out=printed.append)
    assert printed == ["time(…) gave inf, not a finite number"]
    failure = report.failed[0].failure
    assert failure is not None and failure.span is not None
    assert (failure.span.line, failure.span.column) == (3, 9)
    assert failure.message == "variable 'x' is used before it is assigned"


def test_a_built_in_whose_result_is_not_finite_fails_at_the_call(run_text: RunText) -> None:
    """The last net for item 2 of issue 21: a backend (or a built-in) handing back inf never reaches a motion."""
    from dataclasses import replace

    loaded = load_source("PROGRAM main() { x = time() + 1; }", "t.rp", backend=FakeBackend())
    loaded.builtins["time"] = replace(loaded.builtins["time"], impl=lambda rt, args: float("inf"))
    report = run(loaded, 1, out=lambda _: None)
    failure = report.failed[0].failure
    assert failure is not None and failure.span is not None
    assert (failure.span.line, failure.span.column) == (1, 22)
    assert failure.message == "time(…) gave inf, not a finite number"


def test_string_limits_reset_with_each_execution(run_text: RunText) -> None:
    """The allocation budget is per execution, like the step budget: 3 x 60 MB built, none refused."""
    ran = run_text(
        'PROGRAM main() { s = "x"; FOR i = 1 TO 19 { s = s + s; } FOR i = 1 TO 115 { t = s + "y"; } PRINT "ok"; }',
        executions=3,
    )
    assert ran.output == ["ok"] * 3 and not ran.report.failed


def test_a_fault_measuring_the_reference_has_a_position(tmp_path: Path) -> None:
    """Found by the fuzz campaign's oracle: such an error once had no position (s_ref is now measured at the
    mapping's first use, so the error is at that call)."""
    from rplang.backends.sim import SimBackend
    from rplang.backends.sim.cell import load_cell

    paper = (Path(__file__).resolve().parents[1] / "programs" / "pickup_rod.cell.toml").read_text()
    cell = tmp_path / "far.cell.toml"
    cell.write_text(paper.replace("pose = { x = 600, y = 0, z = 150 }", "pose = { x = 1100, y = 0, z = 150 }"))
    source = (
        "POSE p = {x: 600, z: 150};\n"
        "MAPPING Distance { POSITION p; DIMENSION TRANSLATION X; SENSORS Sensor1; SNR 5; MODIFIES FALSE;\n"
        "  RANGE [-240, 240]; }\n"
        "PROGRAM main() { x = getCorrection(Distance); }\n"
    )
    loaded = load_source(source, "far.rp", backend=SimBackend(load_cell(cell)))
    try:
        report = run(loaded, 1, out=lambda _: None)
        failure = report.failed[0].failure
    except RpRuntimeError as error:
        failure = error
    assert failure is not None and failure.span is not None and failure.span.line in (2, 4), failure
    assert "outside the sensor's valid range" in failure.message


@given(
    st.floats(allow_nan=False, allow_infinity=False),
    st.sampled_from("+-*/"),
    st.floats(allow_nan=False, allow_infinity=False),
)
@example(1.0, "/", 0.0)
@example(1e308, "*", 10.0)
def test_arithmetic_is_finite_or_an_error_at_its_operator(a: float, op: str, b: float) -> None:
    """Issue 21 item 2 as a property: no operator hands on an infinity or a NaN."""
    source = f"PROGRAM main() {{ x = ({a!r}) {op} ({b!r}); PRINT x; }}"
    output: list[str] = []
    report = run(load_source(source, "t.rp", backend=FakeBackend()), 1, out=output.append)
    if report.failed:
        failure = report.failed[0].failure
        assert failure is not None and failure.span is not None
        at = source.index(f") {op} (")
        if failure.message == "division by zero":
            assert failure.span.column == at + 6  # at the divisor
        else:
            assert failure.span.column == at + 3 and "beyond the range of numbers" in failure.message, failure
    else:
        assert output and all(word not in output[0] for word in ("inf", "nan"))


def test_return_ends_its_routine_from_inside_loops_and_try(run_text: RunText) -> None:
    ran = run_text(
        """
        FUNCTION first(limit) {
          FOR i = 1 TO 10 { k = 0; DO { k = k + 1; TRY { IF i * k >= limit THEN RETURN i * 100 + k; }
            ON ERROR { RETURN -1; } } WHILE (k < 3) }
          RETURN 0;
        }
        PROCEDURE early() { WHILE TRUE { PRINT "once"; RETURN; } }
        PROGRAM main() { PRINT first(5), first(100); early(); first(2); PRINT "after a FUNCTION as a statement"; }
        """
    )
    assert ran.output == ["203 0", "once", "after a FUNCTION as a statement"]


def test_a_variable_read_before_its_first_assignment_fails_at_the_use(run_text: RunText) -> None:
    source = "PROGRAM main() { IF FALSE THEN late = 1; PRINT 1; PRINT late + 1; }"
    with pytest.raises(RpRuntimeError) as caught:
        run(load_source(source, "test.rp", backend=FakeBackend()), out=lambda _: None, stop_on_error=True)
    assert caught.value.message == "variable 'late' is used before it is assigned"
    assert caught.value.span is not None and caught.value.span.column == source.index("late + 1") + 1


def test_a_steps_scope_is_a_live_read_only_mapping_of_the_assigned_variables() -> None:
    from rplang.hooks import Listener, Step

    class Keep(Listener):
        def __init__(self) -> None:
            self.seen: list[tuple[int, dict[str, object]]] = []
            self.first: Mapping[str, object] | None = None

        def statement(self, step: Step) -> None:
            if self.first is None:
                self.first = step.scope  # kept: it shows what the call assigns later
            self.seen.append((step.stmt.span.line, dict(step.scope)))

    keep = Keep()
    source = "FUNCTION f(a) {\n  b = a + 1;\n  RETURN b;\n}\nPROGRAM main() {\n  x = 2;\n  y = f(x);\n  PRINT y;\n}\n"
    run(load_source(source, "test.rp", backend=FakeBackend()), out=lambda _: None, listeners=[keep])
    assert keep.seen == [
        (6, {}),
        (7, {"x": 2.0}),
        (2, {"a": 2.0}),
        (3, {"a": 2.0, "b": 3.0}),
        (8, {"x": 2.0, "y": 3.0}),
    ]
    scope = keep.first
    assert scope is not None and dict(scope) == {"x": 2.0, "y": 3.0} and len(scope) == 2 and "b" not in scope
    with pytest.raises(TypeError):
        scope["x"] = 5.0  # type: ignore[index]


def test_move_to_a_pose_literal_holds_the_pose_and_one_of_variables_makes_it_each_time(run_text: RunText) -> None:
    from rplang.geometry import Pose

    backend = FakeBackend()
    source = "PROGRAM main() { FOR i = 1 TO 2 { MOVE {x: 10, y: 20, z: 30}; MOVE {x: i}; } }"
    run_text(source, backend=backend)
    held_1, made_1, held_2, made_2 = (entry[2] for entry in backend.log if entry[0] == "move")
    assert held_1 == Pose(x=10, y=20, z=30) and held_1 is held_2  # made once, when the program was compiled
    assert (made_1.x, made_2.x) == (1.0, 2.0)


def test_an_operator_holds_a_pose_literal_as_its_right_operand(run_text: RunText) -> None:
    ran = run_text("PROGRAM main() { MOVE {x: 10} + {z: 20}; PRINT HERE.z; PRINT (HERE + {z: 5}).z < 3; }")
    assert ran.output == ["20", "FALSE"]
