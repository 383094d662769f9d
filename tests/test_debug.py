"""rp debug FILE: the terminal debugger driven by commands on standard input, and its engine."""

from __future__ import annotations

import io
import subprocess
import sys
from pathlib import Path

import pytest

from rplang.api import load_source, run
from rplang.backends.sim import SimBackend
from rplang.cli import main
from rplang.debug.engine import DebugError, Debugger
from rplang.hooks import Listener, Step

ROOT = Path(__file__).resolve().parents[1]
PICKUP = ROOT / "programs" / "pickup_rod.rp"


def debug(
    commands: str, *args: str, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> tuple[str, str]:
    """rp debug ARGS in this process, the commands on its standard input; its standard output and error."""
    monkeypatch.setattr(sys, "stdin", io.StringIO(commands))
    code = main(["debug", *args])
    out, err = capsys.readouterr()
    assert code == 0, out + err
    return out, err


def test_a_session_breaks_in_the_search_and_ends_with_rp_runs_report() -> None:
    # The script, through a real process and a pipe: break in searchRod, run until hit, where, print k,
    # calib Distance, continue -- then the summary is rp run's, to the character, for the same seed.
    args = [str(PICKUP), "-n", "3", "--seed", "1", "--no-store"]
    script = "run 2\nbreak searchRod\ncontinue\nwhere\nnext\nnext\nprint k\ncalib Distance\ndelete 1\ncontinue\n"
    session = subprocess.run(
        [sys.executable, "-m", "rplang", "debug", *args], input=script, capture_output=True, text=True, timeout=120
    )
    plain = subprocess.run([sys.executable, "-m", "rplang", "run", *args], capture_output=True, text=True, timeout=120)
    assert session.returncode == 0 == plain.returncode, session.stderr
    out = session.stdout
    assert "execution 2, " in out and "pickup_rod.rp:60 in searchRod (breakpoint 1 at line 60)" in out
    where = out.split("(rp) where\n")[1].split("(rp)")[0].splitlines()
    assert where == [
        f"#0 searchRod at {PICKUP}:60:3: start = HERE;",
        f"#1 pickupRod at {PICKUP}:39:5: searchRod();",
    ]
    assert out.split("(rp) print k\n")[1].startswith("1\n")
    calib = out.split("(rp) calib Distance\n")[1].split("(rp)")[0]
    assert "s_ref " in calib and "1 tuple" in calib  # execution 1's update
    assert "update          1" in calib  # the tuple's row: source update, execution 1
    assert "last decision: Distance: " in calib
    assert out.endswith(plain.stdout)
    assert "Traceback" not in session.stderr


def test_a_conditional_breakpoint_stops_when_its_condition_holds(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # Line 69 is the IF's closing brace: the breakpoint goes to the next statement, k = k + 1 on line 70.
    out, _ = debug("break 69 if k > 3\ncontinue\nprint k\nquit\n", str(PICKUP), "-n", "3", "--seed", "1", "--no-store",
                capsys=capsys, monkeypatch=monkeypatch)  # fmt: skip
    assert "breakpoint 1 at line 70 if k > 3" in out
    assert out.split("(rp) print k\n")[1].startswith("4\n")  # the first time k > 3 there


def test_step_finish_and_the_frames(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    script = "break 39\ncontinue\nstep\nwhere\nfinish\nwhere\nquit\n"
    out, _ = debug(script, str(PICKUP), "--seed", "1", "--no-store", capsys=capsys, monkeypatch=monkeypatch)
    after_step = out.split("(rp) step\n")[1]
    assert after_step.startswith("execution 1, ") and "pickup_rod.rp:60 in searchRod" in after_step.splitlines()[0]
    after_finish = out.split("(rp) finish\n")[1].splitlines()
    assert "pickup_rod.rp:40 in pickupRod" in after_finish[0]  # the statement after the call
    assert out.split("(rp) where\n")[2].split("(rp)")[0].count("#") == 1


def test_looking_never_changes_the_run(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    script = (
        "print ForceZ()\nprint getCorrection(Distance)\nprint searchstep * 2\nprint k >\nprint nothere\n"
        "print searchstpe + 1\nquit\n"
    )
    out, _ = debug(script, str(PICKUP), "--no-store", capsys=capsys, monkeypatch=monkeypatch)
    assert "error: ForceZ(…) is a reading, motion or learning step" in out
    assert "error: getCorrection(…) is a reading, motion or learning step" in out
    assert out.split("(rp) print searchstep * 2\n")[1].startswith("40\n")
    assert "error: not an expression: unexpected ')'; expected an expression" in out
    assert "error: undefined name 'nothere'\n" in out  # no routine sets it: not "used before it is assigned"
    assert "error: undefined name 'searchstpe' (did you mean 'searchstep'?)" in out


def test_mistakes_get_one_line_and_the_prompt_again(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    script = "frobnicate\nbreak nowhere\nbreak 100000\ndelete 7\nrun 1\ncalib Nope\nrun x\ncontinue extra\n"
    out, err = debug(script, str(PICKUP), "--no-store", capsys=capsys, monkeypatch=monkeypatch)
    assert "unknown command 'frobnicate' (help lists them)" in out
    assert "error: 'nowhere' is neither a line number nor a routine with statements" in out
    assert "error: no statement on line 100000 or after it" in out
    assert "error: no breakpoint 7" in out
    assert "error: execution 1 has started already (this is execution 1)" in out
    assert "error: 'Nope' is not a MAPPING (mappings: Distance, Rotation)" in out
    assert "error: run needs an execution's number" in out
    assert "error: continue takes nothing after it" in out
    assert "(rp) quit (end of input)\n" in out  # the end of the input stops, never runs on
    assert "rp: quit the debugger after 0 finished executions" in err


def test_a_failure_in_a_procedure_shows_its_call_chain(tmp_path: Path) -> None:
    program = tmp_path / "far.rp"
    program.write_text("PROGRAM far() {\n  reach(5000);\n}\n\nPROCEDURE reach(d) {\n  MOVE HERE + {x: d};\n}\n")
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "debug", str(program)], input="continue\n", capture_output=True, text=True,
        timeout=120,
    )  # fmt: skip
    assert result.returncode == 70
    assert f"{program}:6:3: error:" in result.stderr
    assert f"called from {program}:2:3 in far" in result.stderr
    assert "Traceback" not in result.stderr


def test_rp_debug_needs_a_file_and_keeps_standard_output(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["debug"]) == 64
    assert "rp debug needs the program FILE (or --dap, for an editor)" in capsys.readouterr().err
    assert main(["debug", str(PICKUP), "--json"]) == 64
    assert "--json is for rp run (or use --report)" in capsys.readouterr().err


# ---- the engine, without a front end's text


class Script:
    """A front end that answers each stop with the next of its actions."""

    def __init__(self, *actions: str) -> None:
        self.actions = list(actions)
        self.stops: list[tuple[str, int, str]] = []

    def poll(self, debugger: Debugger) -> None:
        pass

    def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
        frame = debugger.frames()[0]
        self.stops.append((reason, frame.span.line, frame.routine))
        debugger.resume(self.actions.pop(0) if self.actions else "continue")


SOURCE = """\
PROGRAM main() {
  total = 0;
  FOR i = 1 TO 3 {
    total = total + twice(i);
  }
  IF total > 100 THEN PRINT "big";
}

FUNCTION twice(x) {
  y = x * 2;
  RETURN y;
}
"""


def _run_with(listener: Listener, source: str = SOURCE, executions: int = 1) -> None:
    loaded = load_source(source, "prog.rp", backend=SimBackend(seed=0))
    if isinstance(listener, Debugger):
        listener.builtins = loaded.builtins
    run(loaded, executions, out=lambda _: None, listeners=[listener])


def test_next_steps_over_calls_and_step_goes_into_them() -> None:
    script = Script("next", "next", "step", "step", "finish", "continue")
    _run_with(Debugger(script, {}))
    assert script.stops == [
        ("entry", 2, "main"), ("step", 3, "main"), ("step", 4, "main"), ("step", 10, "twice"),
        ("step", 11, "twice"), ("step", 4, "main"),  # finish: back in main, the loop's next turn
    ]  # fmt: skip


def test_breakpoints_stop_each_arrival_and_conditions_see_the_callee_scope() -> None:
    script = Script()
    debugger = Debugger(script, {}, stop_on_entry=False)
    loaded = load_source(SOURCE, "prog.rp", backend=SimBackend(seed=0))
    debugger.builtins = loaded.builtins
    debugger.begin(loaded.program)
    debugger.add_breakpoint("10", "x >= 2")
    debugger.add_breakpoint("6")
    run(loaded, 2, out=lambda _: None, listeners=[debugger])
    assert script.stops == [("breakpoint", 10, "twice"), ("breakpoint", 10, "twice"), ("breakpoint", 6, "main")] * 2


def test_evaluate_reads_each_frames_scope() -> None:
    seen: dict[str, object] = {}

    class Look(Script):
        def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
            seen["inner"] = debugger.evaluate("x + 0.5")
            seen["outer"] = debugger.evaluate("total", frame=1)
            with pytest.raises(DebugError, match="no frame 5"):
                debugger.evaluate("1", frame=5)
            with pytest.raises(DebugError, match="is a FUNCTION of the program"):
                debugger.evaluate("twice(2)")
            debugger.resume("continue")
            debugger.breakpoints.clear()

    debugger = Debugger(Look(), {}, stop_on_entry=False)
    loaded = load_source(SOURCE, "prog.rp", backend=SimBackend(seed=0))
    debugger.builtins = loaded.builtins
    debugger.begin(loaded.program)
    debugger.add_breakpoint("twice")
    run(loaded, 1, out=lambda _: None, listeners=[debugger])
    assert seen == {"inner": 1.5, "outer": 0.0}


def test_listeners_see_executions_and_every_statement() -> None:
    class Count(Listener):
        def __init__(self) -> None:
            self.executions: list[int] = []
            self.lines: list[int] = []

        def start_execution(self, number: int) -> None:
            self.executions.append(number)

        def statement(self, step: Step) -> None:
            self.lines.append(step.stmt.span.line)

    first, second = Count(), Count()
    loaded = load_source(SOURCE, "prog.rp", backend=SimBackend(seed=0))
    report = run(loaded, 2, out=lambda _: None, listeners=[first, second])
    assert first.executions == second.executions == [1, 2]
    assert first.lines == second.lines
    assert first.lines == [2, 3, 4, 10, 11, 4, 10, 11, 4, 10, 11, 6] * 2  # each statement as it runs, in order
    assert report.count == 2


def test_a_condition_that_cannot_be_evaluated_stops_and_says_why() -> None:
    details: list[str] = []

    class Note(Script):
        def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
            details.append(detail)
            debugger.breakpoints.clear()
            debugger.resume("continue")

    debugger = Debugger(Note(), {}, stop_on_entry=False)
    loaded = load_source(SOURCE, "prog.rp", backend=SimBackend(seed=0))
    debugger.builtins = loaded.builtins
    debugger.begin(loaded.program)
    debugger.add_breakpoint("10", "x + TRUE > 1")
    run(loaded, 1, out=lambda _: None, listeners=[debugger])
    assert details == [
        "breakpoint 1 at line 10 if x + TRUE > 1: its condition failed: cannot apply '+' to a number and a bool"
    ]


def test_the_summary_after_a_quit_says_the_debugger_was_quit(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    out, err = debug("run 2\nquit\n", str(PICKUP), "-n", "3", "--no-store", capsys=capsys, monkeypatch=monkeypatch)
    assert "  quit the debugger: the summary covers the 1 execution that finished" in out
    assert "Ctrl-C" not in out + err
    assert "rp: quit the debugger after 1 finished execution\n" in err


class _CtrlC(io.StringIO):
    """Standard input at which the user presses Ctrl-C instead of typing a command."""

    def readline(self, size: int | None = -1) -> str:
        raise KeyboardInterrupt


def test_ctrl_c_under_the_debugger_is_still_a_ctrl_c(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(sys, "stdin", _CtrlC())
    code = main(["debug", str(PICKUP), "--no-store"])
    out, err = capsys.readouterr()
    assert code == 130, out + err
    assert "  interrupted (Ctrl-C): the summary covers the 0 executions that finished" in out
    assert "rp: interrupted after 0 finished executions" in err
    assert "quit the debugger" not in out + err
