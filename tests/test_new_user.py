"""The stumbles of a new user's first hour (issue 13), each held by a test through the rp command."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rplang.cli import main

ROOT = Path(__file__).resolve().parents[1]
PICKUP = ROOT / "programs" / "pickup_rod.rp"


def rp(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, cwd=cwd, timeout=120)


@pytest.mark.parametrize("seed", ["-3", str(2**63), "1e3"])
def test_a_seed_outside_0_to_2_63_is_a_usage_error(seed: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(PICKUP), "--seed", seed, "--no-store"]) == 64
    err = capsys.readouterr().err
    assert "argument --seed:" in err and "Traceback" not in err and "internal error" not in err


def test_the_largest_seed_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "s.sqlite")  # the store keeps the seed in a 64-bit column
    assert main(["run", str(PICKUP), "--seed", str(2**63 - 1), "--store", store]) == 0
    assert f"seed {2**63 - 1}" in capsys.readouterr().out


LASER = "MAPPING M {\n  SENSORS Laser;\n}\nPROGRAM p() { PRINT 1; }\n"


def test_check_says_which_cell_it_checked_against(tmp_path: Path) -> None:
    program = tmp_path / "lift_place.rp"
    program.write_text(LASER)
    result = rp("check", str(program))
    assert result.returncode == 65
    lines = result.stderr.splitlines()
    at = lines.index(f"{program}:2:11: error: SENSORS: the cell has no sensor 'Laser'")
    assert lines[at + 3].startswith("  note: checked against the default cell 'paper' (no lift_place.cell.toml beside")
    assert lines[-1] == "2 errors" and result.stderr.count("note:") == 1  # under the error it explains, only
    (tmp_path / "lift_place.cell.toml").write_text((ROOT / "programs" / "pickup_rod.cell.toml").read_text())
    beside = rp("check", str(program))  # a cell the user chose needs no note
    assert beside.returncode == 65 and "note:" not in beside.stderr
    for command in ("check", "run"):
        fake = rp(command, str(program), "--backend", "fake")
        assert fake.returncode == 65 and "note: checked against the fake backend" in fake.stderr


def test_a_run_on_the_default_cell_says_so(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM p() {\n  MOVE HERE;\n}\n")
    assert main(["run", str(program)]) == 0
    assert "  ran on the default cell 'paper' (no task.cell.toml beside the program; or give --cell)\n" in (
        capsys.readouterr().out
    )
    assert main(["run", str(PICKUP), "--no-store"]) == 0  # its cell lies beside it
    assert "ran on" not in capsys.readouterr().out


def test_an_unknown_call_notes_the_default_cell(tmp_path: Path) -> None:
    program = tmp_path / "laser.rp"
    program.write_text("PROGRAM p() {\n  x = Laser();\n}\n")
    err = rp("check", str(program)).stderr
    assert "undefined procedure or function 'Laser'" in err and "note: checked against the default cell" in err


def test_cell_with_the_fake_backend_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    cell = str(ROOT / "programs" / "pickup_rod.cell.toml")
    assert main(["run", str(PICKUP), "--backend", "fake", "--cell", cell, "--no-store"]) == 64
    assert "the fake backend has no cell (drop --cell)" in capsys.readouterr().err


def test_the_fake_backend_leaves_the_programs_store_alone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # `rp run FILE --backend fake` (the README's synopsis) added the fake's scripted readings to FILE's store,
    # which the next simulated (or real) run then continued from: Distance 99 -> 101 tuples, unannounced.
    program = tmp_path / "pickup_rod.rp"
    program.write_text(PICKUP.read_text())
    (tmp_path / "pickup_rod.cell.toml").write_text(PICKUP.with_suffix(".cell.toml").read_text())
    assert main(["run", str(program), "-n", "2", "--backend", "fake"]) == 0
    assert "calibration: in memory only (--backend fake; --store FILE keeps it)" in capsys.readouterr().out
    assert not (tmp_path / "pickup_rod.calib.sqlite").exists()
    assert main(["run", str(program), "--backend", "fake", "--fresh"]) == 64
    assert "--backend fake learns in memory unless you name a --store" in capsys.readouterr().err
    named = tmp_path / "fake.sqlite"  # asked for by name, it is kept
    main(["run", str(program), "-n", "2", "--backend", "fake", "--store", str(named)])
    assert named.exists() and f"calibration store: {named} (new calibration)" in capsys.readouterr().out


def test_a_failure_in_a_continued_run_says_which_of_this_runs_executions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "halt.rp"  # every execution fails at run time
    rows = "POSITION p; DIMENSION TRANSLATION X; SENSORS Sensor1; SNR 3; MODIFIES FALSE; RANGE [-10, 10];"
    program.write_text(f"POSE p = {{x: 600, z: 150}};\nMAPPING M {{ {rows} }}\nPROGRAM main() {{\n  x = [1][5];\n}}\n")
    store = str(tmp_path / "s.sqlite")
    assert main(["run", str(program), "-n", "3", "--store", store]) == 70
    assert "rp: execution 1 of 3 failed:" in capsys.readouterr().err
    assert main(["run", str(program), "-n", "2", "--store", store]) == 70  # said "execution 4 of 2"
    assert "rp: execution 4 (this run's 1 of 2) failed:" in capsys.readouterr().err


def test_a_closed_pipe_keeps_the_failure_status(tmp_path: Path) -> None:
    # The reader is gone before rp writes a byte: every write fails, deterministically (`rp check bad.rp | head -1`).
    bad = tmp_path / "bad.rp"
    bad.write_text("PROGRAM p() {\n" + "  PRINT 1 + ;\n" * 200 + "}\n")
    for command in (["check", str(bad)], ["run", str(bad)]):
        read, write = os.pipe()
        os.close(read)
        child = subprocess.run([sys.executable, "-m", "rplang", *command], stdout=write, stderr=write, timeout=120)
        os.close(write)
        assert child.returncode == 65


def test_a_closed_pipe_after_success_is_still_success(tmp_path: Path) -> None:
    read, write = os.pipe()
    os.close(read)
    child = subprocess.run([sys.executable, "-m", "rplang", "check", str(PICKUP)], stdout=write, timeout=120)
    os.close(write)
    assert child.returncode == 0


@pytest.mark.parametrize("command", ["run", "check", "view", "debug", "fmt", "sweep"])
@pytest.mark.parametrize("folder", [".", "/"])
def test_a_folder_given_as_the_program(capsys: pytest.CaptureFixture[str], command: str, folder: str) -> None:
    """A folder without a name ('.', '/') too: rp view looked for its cell file beside it first and crashed."""
    assert main([command, folder]) == 64
    assert capsys.readouterr().err == f"rp: error: '{folder}' is a directory; give a .rp file\n"


@pytest.mark.parametrize("command", ["run", "check", "view", "debug", "fmt", "sweep"])
def test_an_empty_name_given_as_the_program_is_no_such_file(capsys: pytest.CaptureFixture[str], command: str) -> None:
    """Not a directory: pathlib reads '' as '.', and rp view said "'' is a directory" where rp run said no file."""
    assert main([command, ""]) == 64
    assert capsys.readouterr().err == "rp: error: cannot read '': no such file\n"


def test_an_empty_name_is_no_such_file_in_every_reader() -> None:
    """The four places that take a file's name refuse '' alike (one helper): not the folder '.', and exit 64."""
    from rplang.backends.sim.cell import read_cell_data
    from rplang.calib import store_path
    from rplang.errors import EX_USAGE, NoSuchFile, read_input
    from rplang.paths import cell_beside, store_path_for

    readers = {
        "cannot read '': no such file": [read_input, cell_beside, store_path_for],
        "cannot read the cell file '': no such file": [read_cell_data],
        "cannot read the calibration store '': no such file": [store_path],
    }
    for message, each in readers.items():
        for reader in each:
            with pytest.raises(NoSuchFile) as info:
                reader("")
            assert (info.value.message, info.value.exit_code) == (message, EX_USAGE), reader


@pytest.mark.parametrize("command", ["run", "fmt"])
def test_a_cell_file_given_as_the_program(capsys: pytest.CaptureFixture[str], command: str) -> None:
    """The advice fits every command (fmt takes no --cell)."""
    cell = str(ROOT / "programs" / "pickup_rod.cell.toml")
    assert main([command, cell]) == 64
    assert f"is a cell file, not a program: give the .rp file (a run or a check takes the cell with --cell {cell})" in (
        capsys.readouterr().err
    )


def test_an_error_inside_a_procedure_names_its_call_chain(tmp_path: Path) -> None:
    program = tmp_path / "proc.rp"
    program.write_text("PROCEDURE inner(n) {\n  PRINT 1 / n;\n}\nPROCEDURE outer() {\n  inner(0);\n}\n"
                       "PROGRAM main() {\n  outer();\n}\n")  # fmt: skip
    result = rp("run", str(program), "--no-store")
    assert result.returncode == 70
    lines = result.stderr.splitlines()
    at = lines.index(f"{program}:2:13: error: division by zero")
    assert lines[at + 3 : at + 5] == [f"  called from {program}:5:3 in outer", f"  called from {program}:8:3 in main"]


def test_runaway_recursion_shows_the_ends_of_its_chain(tmp_path: Path) -> None:
    program = tmp_path / "rec.rp"
    program.write_text("FUNCTION f(n) {\n  RETURN f(n + 1);\n}\nPROGRAM main() {\n  PRINT f(0);\n}\n")
    err = rp("run", str(program), "--no-store").stderr
    assert err.count("called from") == 12 and "… 187 more calls" in err
    assert err.rstrip().endswith(f"called from {program}:5:9 in main")


def test_a_short_run_gives_one_cycle_time_mean_and_a_legend(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(PICKUP), "-n", "5", "--no-store"]) == 0
    out = capsys.readouterr().out
    assert "cycle time: " in out and " s mean over 5 executions\n" in out
    assert "first 10" not in out and "last 10" not in out
    assert "right first time: found without searching" in out and "data points learned" in out
    distance = next(line for line in out.splitlines() if line.startswith("  Distance"))
    assert distance.split()[1:2] == ["locate"] and distance.split()[3] == "-"  # no "last 20" of 5 executions


def test_ctrl_c_summarises_and_writes_what_finished(tmp_path: Path) -> None:
    import json
    import signal
    import time

    from rplang.store import Store

    trace, report, plots, store = tmp_path / "t.jsonl", tmp_path / "r.json", tmp_path / "plots", tmp_path / "s.sqlite"
    args = ["run", str(PICKUP), "-n", "1000000", "--trace-file", str(trace), "--report", str(report)]
    child = subprocess.Popen(
        [sys.executable, "-m", "rplang", *args, "--plot", str(plots), "--store", str(store)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 120  # a generous bound on start-up, not a timing assertion
    while (not trace.exists() or trace.read_text().count('"event": "execution"') < 3) and time.monotonic() < deadline:
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    out, err = child.communicate(timeout=120)
    assert child.returncode == 130, err
    assert "Traceback" not in err and "rp: interrupted after " in err
    data = json.loads(report.read_text())
    done = data["summary"]["executions"]
    assert data["interrupted"] is True and done >= 2 and len(data["executions"]) == done
    assert f"{done} executions of pickupRod" in out
    assert f"interrupted (Ctrl-C): the summary covers the {done} executions that finished" in out
    assert (plots / "run.png").exists()
    with Store(store, read_only=True) as kept:  # every finished execution committed, the running one not
        assert kept.last_execution() == done


def test_the_hits_legend_lies_outside_the_data(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from typing import Any

    from rplang import plot
    from rplang.api import load, run
    from rplang.backends.sim import SimBackend

    report = run(load(PICKUP, backend=SimBackend(seed=1)), executions=30, out=lambda line: None)
    report.interrupted = True
    figures: dict[str, Any] = {}
    save = plot._save

    def keep(plt: Any, fig: Any, path: Path) -> Path:
        fig.canvas.draw()
        axes = fig.axes[0]
        legends = [*fig.legends, *(a.get_legend() for a in fig.axes if a.get_legend() is not None)]
        figures[path.name] = (axes.get_window_extent(), [g.get_window_extent() for g in legends], axes.get_title())
        return save(plt, fig, path)

    monkeypatch.setattr(plot, "_save", keep)
    plot.plot_report(report.to_json(), tmp_path)
    area, legends, title = figures["Distance-hits.png"]
    assert legends and not any(legend.overlaps(area) for legend in legends)
    assert "(run interrupted)" in title


@pytest.mark.parametrize(
    "text", ["  WHLIE (x < 3) {\n  }", "  WHLIE x < 3 DO", "  x = 1; Whiel x < 3 { }", "  WHLIE (TRUE) x = 1;"]
)
def test_a_misspelt_keyword_is_named(text: str, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    program = tmp_path / "w.rp"
    program.write_text("PROGRAM p() {\n  x = 1;\n" + text + "\n}\n")
    assert main(["check", str(program)]) == 65
    assert "is not a keyword (did you mean 'WHILE'?)" in capsys.readouterr().err


def test_a_call_shaped_misspelt_keyword_is_named_at_the_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "w.rp"
    program.write_text("PROGRAM p() {\n  WHLIE (TRUE) x = 1;\n}\n")
    assert main(["check", str(program)]) == 65
    assert f"{program}:2:3: error: 'WHLIE' is not a keyword (did you mean 'WHILE'?)" in capsys.readouterr().err


def test_a_call_missing_its_semicolon_is_no_misspelt_keyword(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "c.rp"
    program.write_text("FUNCTION prnt(a) { RETURN a; }\nPROGRAM p() {\n  prnt(1) x = 2;\n}\n")  # near PRINT
    assert main(["check", str(program)]) == 65
    err = capsys.readouterr().err
    assert "not a keyword" not in err and "expected ';'" in err


def test_a_name_inside_an_expression_is_no_misspelt_keyword(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "d.rp"
    program.write_text("PROGRAM p() {\n  dot = 1;\n  x = dot y;\n}\n")
    assert main(["check", str(program)]) == 65
    assert "not a keyword" not in capsys.readouterr().err


def test_the_trace_shows_code_without_its_comments(tmp_path: Path) -> None:
    program = tmp_path / "c.rp"
    program.write_text('PROGRAM p() {\n  x = 1; // one\n  PRINT "a // b"; /* why */\n}\n')
    err = rp("run", str(program), "--trace").stderr
    assert f"{program}:2: x = 1;    @" in err and f'{program}:3: PRINT "a // b";    @' in err


def test_a_program_without_a_mapping_makes_no_store(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "c.rp"
    program.write_text("PROGRAM p() {\n  PRINT 1;\n}\n")
    assert main(["run", str(program)]) == 0
    assert list(tmp_path.iterdir()) == [program]
    assert "no MAPPING; no store was made" in capsys.readouterr().out


@pytest.fixture
def store_file(tmp_path: Path) -> Path:
    store = tmp_path / "s.sqlite"
    assert main(["run", str(PICKUP), "-n", "3", "--seed", "1", "--store", str(store), "-q"]) == 0
    return store


def test_calib_takes_the_store_as_target_or_as_store(store_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert main(["calib", "list", str(store_file)]) == 0
    as_target = capsys.readouterr().out
    assert main(["calib", "list", "--store", str(store_file)]) == 0
    assert capsys.readouterr().out == as_target
    assert "calibration begun" in as_target and " ago" in as_target  # not an ambiguous "age"
    assert main(["calib", "show", "--store", str(store_file), "Distance"]) == 0
    assert capsys.readouterr().out.startswith("Distance: ")
    assert main(["calib", "show", "--store", str(store_file)]) == 64
    assert main(["calib", "list", "x.rp", "--store", str(store_file)]) == 64
    assert "not both" in capsys.readouterr().err


def test_csv_export_has_no_float_noise(store_file: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from rplang.engine.record import DataTuple
    from rplang.store import Store

    with Store(store_file) as store:
        found = store.find("Distance")
        assert found is not None
        store.add_tuples(found.id, [DataTuple(14.9 - 41.8, 0.1 + 0.2, 1.0, "import", 0)])
    capsys.readouterr()
    assert main(["calib", "export", str(store_file)]) == 0
    out = capsys.readouterr().out
    assert "Distance,-26.9,0.3,1,import,0" in out and "000000" not in out


def test_str_of_an_error_list_holds_every_message() -> None:
    from rplang.api import load_source
    from rplang.errors import ErrorList

    with pytest.raises(ErrorList) as info:
        load_source("PROGRAM p() {\n  MOVE 3;\n  y = nope;\n}\n", "t.rp")
    assert str(info.value).splitlines() == [
        "2 errors found:", "  t.rp:2:8: MOVE needs a pose, got a number", "  t.rp:3:7: undefined name 'nope'",
    ]  # fmt: skip


def test_sim_backend_takes_a_cell_path(tmp_path: Path) -> None:
    from rplang.backends.sim import SimBackend
    from rplang.errors import ConfigError

    cell = ROOT / "programs" / "corrective_loop.cell.toml"
    assert SimBackend(cell).cell.name == SimBackend(str(cell)).cell.name == "paper, rod at the reference position"
    bad = tmp_path / "bad.cell.toml"
    bad.write_text("[motion]\nspeed = 'fast'\n")
    with pytest.raises(ConfigError, match=r"bad\.cell\.toml"):
        SimBackend(bad)
    with pytest.raises(ValueError, match="a seed is a whole number"):
        SimBackend(seed=-1)


def test_an_interrupted_session_hands_over_the_finished_executions(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rplang import store as store_module
    from rplang.api import load, run
    from rplang.backends.sim import SimBackend
    from rplang.report import ExecutionRecord
    from rplang.session import Interrupted
    from rplang.store import Store

    # Each execution committed, so told, as it ends: Ctrl-C lands right after the second (a group commit would
    # tell them later; tests/test_store.py interrupts a group mid-execution).
    monkeypatch.setattr(store_module, "GROUP_COMMIT_S", 0.0)

    def ctrl_c_after_two(record: ExecutionRecord) -> None:
        if record.number == 2:
            raise KeyboardInterrupt

    loaded = load(PICKUP, backend=SimBackend(seed=1))
    with Store(tmp_path / "s.sqlite") as store, pytest.raises(Interrupted) as info:
        run(loaded, 10, store=store, on_execution=ctrl_c_after_two, out=lambda line: None)
    report = info.value.report
    assert isinstance(info.value, KeyboardInterrupt) and report.interrupted and report.count == 2
    assert report.to_json()["interrupted"] is True and set(report.tuples) == {"Distance", "Rotation"}
    with Store(tmp_path / "s.sqlite", read_only=True) as kept:
        assert kept.last_execution() == 2


@pytest.mark.parametrize(
    ("argv", "helped"),
    [
        (["run", str(PICKUP), "--nope"], "rp run"),
        (["calib", "export", str(PICKUP), "Distance"], "rp calib export"),
        (["--nope"], "rp"),
    ],
)
def test_an_unknown_argument_points_at_the_help_that_lists_the_options(
    argv: list[str], helped: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 64  # 'rp --help' does not list rp run's options
    assert capsys.readouterr().err.endswith(f" (see '{helped} --help')\n")
