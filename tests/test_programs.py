"""The shipped programs, tested the way a user tests theirs: with the ``rp`` fixture (docs/testing.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang.testing import RpTester

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"
PICKUP = PROGRAMS / "pickup_rod.rp"


def test_the_pickup_learns_both_change_functions(rp: RpTester) -> None:
    report = rp.run(PICKUP, executions=60, seed=1)
    distance, rotation = report.summary("Distance"), report.summary("Rotation")
    assert distance.last is not None and distance.last >= 0.9
    assert distance.searches <= 10
    assert rotation.corrections is not None and rotation.corrections < 1.2
    first, last = report.cycle_times()
    assert first is not None and last is not None and last <= first  # fewer searches, shorter cycles


@pytest.mark.parametrize(("program", "mapping"), [("pickup_rod.rp", "Rotation"), ("corrective_loop.rp", "Turn")])
def test_the_corrective_loop_reads_once_per_correction(rp: RpTester, program: str, mapping: str) -> None:
    # The paper's loop: one reading at each pose the corrections reach (atReference answers from it), not two.
    report = rp.run(PROGRAMS / program, executions=15, seed=4)
    records = [e.mappings[mapping] for e in report.executions]
    assert any(m.corrections >= 2 for m in records)
    assert [m.readings for m in records] == [m.corrections + 1 for m in records]


def test_the_search_finds_a_rod_the_estimate_misses(rp: RpTester) -> None:
    # Sensor1 scripted to read its reference value: the estimate says "at p_pickup", the rod is elsewhere.
    # (Sensor1 then no longer sees the rotation either, so the rotation may fail: errors are kept.)
    backend = rp.backend(PICKUP, seed=2)
    s_ref = backend.measure_reference(["Sensor1"], 10)["Sensor1"]
    report = rp.run(PICKUP, executions=5, seed=2, sensors={"Sensor1": round(s_ref)}, errors="keep")
    distance = [e.mappings["Distance"] for e in report.executions]
    assert all(m.x_est == 0 for m in distance)  # the dead band: no change recognised
    far = [m for m in distance if abs(m.x_true or 0) > 60]
    assert far and all(m.searched and m.hit is False for m in far)  # the rod far off: found by the search


def test_a_sensor_fault_fails_the_execution_at_the_reading(rp: RpTester) -> None:
    report = rp.run(PICKUP, executions=3, seed=1, sensors={"Sensor2": [1.0, None]}, errors="keep")
    assert report.failed, "the fault must end an execution"
    assert "Sensor2: a fault" in (report.failed[0].error or "")
    assert len(report.executions) == 3  # the run went on


def test_a_grasp_that_fails_is_reported_at_the_call(rp: RpTester) -> None:
    report = rp.run(PICKUP, executions=2, seed=1, actions={"vacuumOn": "no vacuum"}, errors="keep")
    assert len(report.failed) == 2
    assert "vacuumOn: no vacuum (scripted by the test)" in (report.failed[0].error or "")


def test_the_paper_fragments_run(rp: RpTester) -> None:
    assert not rp.run(PROGRAMS / "search_and_update.rp", executions=20, seed=3).failed
    turn = rp.run(PROGRAMS / "corrective_loop.rp", executions=20, seed=3).summary("Turn")
    assert turn.hit_rate is not None and turn.hit_rate >= 0.8


def test_a_broken_program_fails_with_its_own_message(pytester: pytest.Pytester) -> None:
    pytester.makefile(".rp", task="PROGRAM task() {\n  MOVE HERE + {z: 10};\n  x = Sensor9();\n}\n")
    pytester.makepyfile(
        """
        def test_task(rp):
            rp.run("task.rp", executions=2)
        """
    )
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    text = result.stdout.str()
    assert "task.rp:3:7: error: undefined procedure or function 'Sensor9' (did you mean 'Sensor2'?)" in text
    assert "During handling" not in text
    assert "rplang/testing.py" not in text and "Traceback" not in text


def test_a_folder_given_as_the_program_fails_the_test_with_one_message(pytester: pytest.Pytester) -> None:
    """'.' crashed in the cell file's lookup (ValueError from pathlib), before the program was read."""
    pytester.mkdir("sub")
    pytester.makepyfile(
        """
        import pytest

        @pytest.mark.parametrize("folder", [".", "sub"])
        def test_folder(rp, folder):
            rp.run(folder)
        """
    )
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=2)
    text = result.stdout.str()
    assert "rp: error: '.' is a directory; give a .rp file" in text
    assert "rp: error: 'sub' is a directory; give a .rp file" in text
    assert "Traceback" not in text and "ValueError" not in text


def test_a_runtime_error_fails_the_test_with_the_line(pytester: pytest.Pytester) -> None:
    pytester.makefile(".rp", far="PROGRAM far() {\n  MOVE HERE + {x: 5000};\n}\n")
    pytester.makepyfile(
        """
        def test_far(rp):
            rp.run("far.rp")
        """
    )
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    assert "far.rp:2:3: error: PTP motion refused" in result.stdout.str()
    assert "^^^^" in result.stdout.str()


def test_a_runtime_error_in_a_procedure_fails_the_test_with_its_call_chain(pytester: pytest.Pytester) -> None:
    pytester.makefile(
        ".rp", far="PROGRAM far() {\n  reach(5000);\n}\n\nPROCEDURE reach(d) {\n  MOVE HERE + {x: d};\n}\n"
    )
    pytester.makepyfile(
        """
        def test_far(rp):
            rp.run("far.rp")
        """
    )
    result = pytester.runpytest_subprocess()
    result.assert_outcomes(failed=1)
    text = result.stdout.str()
    assert "far.rp:6:3: error: PTP motion refused" in text
    assert "called from far.rp:2:3 in far" in text


def test_unknown_mapping_rows_are_suggested_from_one_index_of_the_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """The row names are indexed once, not once for every unknown row; the suggestions are the same."""
    from rplang import suggestions
    from rplang.api import load_source
    from rplang.engine.spec import ROWS
    from rplang.errors import ProgramError

    built: list[list[str]] = []
    plain = suggestions.NameIndex.__init__

    def counted(self: suggestions.NameIndex, candidates: object) -> None:
        names = list(candidates)  # type: ignore[call-overload]
        if names == list(ROWS):
            built.append(names)
        plain(self, names)

    monkeypatch.setattr(suggestions.NameIndex, "__init__", counted)
    source = (Path(__file__).parent / "programs" / "check" / "mapping_misspelt_rows.rp").read_text()
    with pytest.raises(ProgramError) as info:
        load_source(source, "m.rp")
    text = str(info.value)
    assert "'SNRR' (did you mean 'SNR'?)" in text and "'MODIFY' (did you mean 'MODIFIES'?)" in text
    assert "lacks the row RANGE" in text and "lacks the row SNR" not in text  # the misspelt rows are not missing
    assert built == []
