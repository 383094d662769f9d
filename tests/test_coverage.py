"""Coverage of .rp programs: statements and branches, rp run --coverage, and pytest --rp-cov."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from rplang.api import load, load_source, run
from rplang.backends.sim import SimBackend
from rplang.cli import main
from rplang.coverage import Coverage, lcov

ROOT = Path(__file__).resolve().parents[1]
PICKUP = ROOT / "programs" / "pickup_rod.rp"

SOURCE = """\
PROGRAM main() {
  IF n > 0 THEN
    PRINT "positive";
  IF n > 5 THEN {
    PRINT "big";
  } ELSE {
    PRINT "small";
  }
  WHILE FALSE {
    PRINT "never"; }
  helper();
}

PROCEDURE helper() {
  PRINT "helped";
}

PROCEDURE unused() {
  PRINT "nobody calls me";
}
"""


def covered(n: int, executions: int = 1, coverage: Coverage | None = None) -> Coverage:
    coverage = coverage or Coverage()
    loaded = load_source(f"CONST n = {n};\n" + SOURCE, "prog.rp", backend=SimBackend(seed=0))
    run(loaded, executions, out=lambda _: None, listeners=[coverage])
    return coverage


def test_statements_and_branches_are_counted() -> None:
    (result,) = covered(3, executions=2).results()
    assert result.file == "prog.rp"
    assert result.statements[(4, 5)] == 2  # PRINT "positive" (line 3 of SOURCE, after the CONST line)
    assert result.missing_lines == [6, 11, 20]  # PRINT "big", the WHILE's body and the unused procedure
    assert result.branches[(3, 3, "IF THEN")] == 2
    assert result.branches[(3, 3, "IF not taken")] == 0
    assert result.branches[(5, 3, "IF THEN")] == 0 and result.branches[(5, 3, "IF ELSE")] == 2
    assert result.branches[(10, 3, "WHILE body entered")] == 0
    assert result.branches[(15, 1, "PROCEDURE helper entered")] == 2
    assert result.branches[(19, 1, "PROCEDURE unused entered")] == 0


def test_runs_of_the_same_file_add_up() -> None:
    coverage = covered(-1)
    covered(9, coverage=coverage)
    (result,) = coverage.results()
    assert result.branches[(3, 3, "IF THEN")] == 1 and result.branches[(3, 3, "IF not taken")] == 1
    assert result.branches[(5, 3, "IF THEN")] == 1 and result.branches[(5, 3, "IF ELSE")] == 1
    assert result.missing_lines == [11, 20]


def test_the_table_json_and_lcov_name_what_was_missed() -> None:
    coverage = covered(3)
    table = coverage.table()
    assert table[0].split() == ["File", "Stmts", "Miss", "Branch", "BrMiss", "Cover", "Missing"]
    assert table[1].split()[:6] == ["prog.rp", "10", "3", "8", "4", "61%"]
    assert table[1].endswith("6, 11, 20, 3:IF not taken, 5:IF THEN, 10:WHILE body entered, 19:PROCEDURE unused entered")
    data = coverage.to_json()
    assert data["schema"] == "rplang.coverage/1"
    assert data["files"][0]["statements"] == {"total": 10, "run": 7, "missing_lines": [6, 11, 20]}
    text = lcov(coverage.results())
    assert text.startswith("TN:\nSF:prog.rp\n") and text.endswith("end_of_record\n")
    assert "BRDA:3,1,0,1\nBRDA:3,1,1,0\n" in text  # IF THEN taken once, IF not taken never
    assert "DA:11,0\n" in text and "LF:10\nLH:7\n" in text


def test_rp_run_writes_the_report_and_prints_the_table(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "cov.json"
    assert main(["run", str(PICKUP), "-n", "2", "--seed", "1", "--no-store", "--coverage", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "coverage of the program's statements and branches:" in printed
    data = json.loads(out.read_text())
    assert data["files"][0]["file"] == str(PICKUP)
    assert main(["run", str(PICKUP), "--no-store", "--coverage", str(tmp_path / "cov.xml")]) == 64
    wanted = f"coverage report '{tmp_path / 'cov.xml'}': name it .json for rp's JSON, or .lcov or .info for LCOV"
    assert capsys.readouterr().err == f"rp: error: {wanted} (nothing was run)\n"


def test_a_search_the_tests_never_exercise_shows_as_not_covered(pytester: pytest.Pytester) -> None:
    # The program's own test scripts the force sensor to read contact at once: the search never runs.
    pytester.path.joinpath("task.cell.toml").write_text((ROOT / "programs" / "pickup_rod.cell.toml").read_text())
    pytester.makefile(".rp", task=TASK)
    pytester.makepyfile(
        """
        def test_contact_at_once(rp):
            rp.run("task.rp", executions=3, seed=1, sensors={"ForceZ": 50.0})
        """
    )
    result = pytester.runpytest_subprocess("--rp-cov", "--rp-cov-report", "cov.lcov")
    result.assert_outcomes(passed=1)
    text = result.stdout.str()
    assert "rp coverage: statements and branches of the programs the tests ran" in text
    row = next(line for line in text.splitlines() if line.startswith("task.rp"))
    assert row.split()[1:6] == ["6", "4", "5", "3", "36%"]
    assert row.endswith("3, 8-10, 2:IF THEN, 7:PROCEDURE searchPart entered, 9:DO body entered")
    assert "coverage written to cov.lcov" in text
    assert "SF:task.rp\n" in (pytester.path / "cov.lcov").read_text()


TASK = """\
PROGRAM task() {
  IF ForceZ() < 5 THEN
    searchPart();
  PRINT "found";
}

PROCEDURE searchPart() {
  k = 1;
  DO
    k = k + 1;
  WHILE (ForceZ() < 5 AND k < 10)
}
"""


def test_an_imported_routine_counts_in_its_own_file(tmp_path: Path) -> None:
    (tmp_path / "lib.rp").write_text(
        'PROCEDURE helper() {\n  PRINT "helped";\n}\n\nPROCEDURE spare() {\n  PRINT "never";\n}\n'
    )
    main = tmp_path / "main.rp"
    main.write_text(
        'IMPORT "lib.rp";\n\nPROGRAM main() {\n  TRY {\n    helper();\n  } ON ERROR {\n    PRINT "failed";\n  }\n}\n'
    )
    coverage = Coverage()
    run(load(main, backend=SimBackend(seed=0)), 1, out=lambda _: None, listeners=[coverage])
    files = {Path(f.file).name: f for f in coverage.results()}
    assert set(files) == {"lib.rp", "main.rp"}
    assert files["lib.rp"].missing_lines == [6]
    assert files["lib.rp"].branches[(5, 1, "PROCEDURE spare entered")] == 0
    assert files["main.rp"].missing_lines == [7]
    assert files["main.rp"].branches[(4, 3, "ON ERROR handler entered")] == 0
