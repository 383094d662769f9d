"""The rp command as a user runs it: exit codes, messages with carets, no tracebacks."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from rplang import __version__
from rplang.cli import main

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = sorted((ROOT / "programs").glob("*.rp"))
PROGRAM = str(ROOT / "programs" / "pickup_rod.rp")


def rp(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_shipped_programs_check() -> None:
    result = rp("check", *map(str, PROGRAMS))
    assert result.returncode == 0, result.stderr
    assert result.stdout.count(": ok") == len(PROGRAMS)


@pytest.mark.parametrize("program", PROGRAMS, ids=[p.name for p in PROGRAMS])
def test_shipped_programs_run(program: Path, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["run", str(program), "-n", "3", "--seed", "1", "--store", str(tmp_path / "s.sqlite")]) == 0
    assert "3 executions" in capsys.readouterr().out


def test_version(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert __version__ in capsys.readouterr().out


@pytest.mark.parametrize("args", [["run"], ["frobnicate"], ["run", "x.rp", "-n", "zero"], ["run", "x.rp", "-n", "0"]])
def test_usage_errors_exit_64(args: list[str], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(args) == 64
    err = capsys.readouterr().err
    assert "rp: error:" in err and "Traceback" not in err


def test_missing_file_is_a_usage_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", str(tmp_path / "nope.rp")]) == 64
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("command", "option", "what"),
    [
        *((command, None, "") for command in ("run", "check", "sweep")),  # the program
        *((command, "--cell", "the cell file ") for command in ("run", "check", "sweep")),
        ("sweep", "--grid", "the grid "),
        ("run", "--robot", "the robot file "),
    ],
)
def test_every_missing_input_file_the_command_line_names_exits_64(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, option: str | None, what: str
) -> None:
    """A program, a cell file, a grid or a robot file alike: a wrong command line, one message (a missing cell
    file exited 65, as if it were there and wrong)."""
    missing = tmp_path / ("missing.rp" if option is None else "missing.toml")
    program = str(missing if option is None else ROOT / "programs" / "pickup_rod.rp")
    given = [] if option is None else [option, str(missing)]
    ur = ["--backend", "ur", "--dry-run"] if option == "--robot" else []
    out = ["-o", str(tmp_path / "r.jsonl")] if command == "sweep" else []
    assert main([command, program, *given, *ur, *out]) == 64
    assert capsys.readouterr().err == f"rp: error: cannot read {what}'{missing}': no such file\n"


@pytest.mark.parametrize(
    ("command", "option", "what"),
    [
        ("run", "--cell", "the cell file "),
        ("sweep", "--grid", "the grid "),
        ("run", "--robot", "the robot file "),
        ("run", "--store", "the calibration store "),
    ],
)
def test_a_directory_given_as_an_input_file_exits_64(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, option: str, what: str
) -> None:
    """As a directory given as the program does, and as a missing file does (a --cell or --grid one exited 65)."""
    ur = ["--backend", "ur", "--dry-run"] if option == "--robot" else []
    out = ["-o", str(tmp_path / "r.jsonl")] if command == "sweep" else []
    assert main([command, str(ROOT / "programs" / "pickup_rod.rp"), option, str(tmp_path), *ur, *out]) == 64
    assert capsys.readouterr().err == f"rp: error: cannot read {what}'{tmp_path}': a directory, not a file\n"


@pytest.mark.parametrize("given", [["list"], ["list", "--store"], ["show", "--store"]])
def test_a_directory_given_to_rp_calib_as_the_store_exits_64(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], given: list[str]
) -> None:
    """As --store does for rp run (both exited 65 with SQLite's "(Is a directory)")."""
    assert main(["calib", *given, str(tmp_path), *(["Distance"] if "show" in given else [])]) == 64
    assert (
        capsys.readouterr().err
        == f"rp: error: cannot read the calibration store '{tmp_path}': a directory, not a file\n"
    )


PLOT_AND_IMPORT = [(["plot", "{}", "-o", "out"], "report"), (["calib", "import", "{store}", "{}"], "file to import")]


@pytest.mark.parametrize(("command", "what"), PLOT_AND_IMPORT)
def test_a_missing_or_folder_input_of_rp_plot_and_rp_calib_import_reads_as_any_other(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: list[str], what: str
) -> None:
    """One wording and exit 64 (rp plot DIR exited 65 with '[Errno 21] Is a directory'; rp calib import printed
    Python's 'No such file or directory' text)."""
    store = str(tmp_path / "s.sqlite")
    assert main(["run", PROGRAM, "-n", "1", "--quiet", "--store", store]) == 0
    for given, why in ((tmp_path / "none.json", "no such file"), (tmp_path, "a directory, not a file")):
        args = [part.format(given, store=store) for part in command]
        assert main(args) == 64
        assert capsys.readouterr().err == f"rp: error: cannot read the {what} '{given}': {why}\n"


@pytest.mark.parametrize(("command", "what"), PLOT_AND_IMPORT)
def test_a_non_utf8_or_unreadable_input_of_rp_plot_and_rp_calib_import_reads_as_a_cell_file_does(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: list[str], what: str
) -> None:
    """The file's mistake, exit 65, at its first bad byte (rp calib import said it in its own words with exit 64,
    rp plot in Python's codec text; an unreadable file exited 64 from rp calib import)."""
    store = str(tmp_path / "s.sqlite")
    assert main(["run", PROGRAM, "-n", "1", "--quiet", "--store", store]) == 0
    given = tmp_path / "bad.json"
    given.write_bytes(b'{"schema":\n "\xff"}\n')
    args = [part.format(given, store=store) for part in command]
    assert main(args) == 65
    assert f"{given}:2:3: error: not UTF-8 text: byte 0xff cannot start or continue a character" in (
        capsys.readouterr().err
    )

    def refused(path: Path) -> bytes:
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(Path, "read_bytes", refused)
    assert main(args) == 65
    assert capsys.readouterr().err == f"rp: error: {given}: cannot read the {what}: Permission denied\n"


def test_a_failed_rp_calib_import_leaves_no_new_store_behind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The file is read before the store is opened (a new, empty prog.calib.sqlite was left beside the program)."""
    program = tmp_path / "prog.rp"
    program.write_text(Path(PROGRAM).read_text())
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"x,s\n\xff\n")
    unknown = tmp_path / "unknown.csv"  # read well, but it names a mapping the (new) store lacks
    unknown.write_text("mapping,x,s\nfoo,1,2\n")
    columns = tmp_path / "columns.csv"
    columns.write_text("a,b\n1,2\n")
    given = [(tmp_path / "missing.csv", 64), (tmp_path, 64), (bad, 65), (unknown, 64), (columns, 65)]
    for file, code in given:
        assert main(["calib", "import", str(program), str(file)]) == code
        capsys.readouterr()
        assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv", "columns.csv", "prog.rp", "unknown.csv"]


@pytest.mark.parametrize("option", ["--store", "--cell", "--report", "--trace-file"])
def test_a_path_option_given_empty_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, option: str
) -> None:
    """``--store ''`` read as not given (the default store written quietly beside the program), ``--cell ''`` as
    the folder '.'."""
    program = tmp_path / "prog.rp"
    program.write_text(Path(PROGRAM).read_text())
    (tmp_path / "prog.cell.toml").write_text((Path(PROGRAM).parent / "pickup_rod.cell.toml").read_text())
    monkeypatch.chdir(tmp_path)
    for given in ([option, ""], [f"{option}="]):
        assert main(["run", str(program), "-n", "1", *given]) == 64
        assert capsys.readouterr().err == (
            f"rp: error: argument {option}: an empty path; give the file's name (see 'rp run --help')\n"
        )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["prog.cell.toml", "prog.rp"]


# An empty path however it is typed: abbreviated, short, with '=', in every subcommand that takes one.
EMPTY_PATHS = [
    (["run", "P", "--stor", ""], "--store"),
    (["run", "P", "--rep="], "--report"),
    (["debug", "P", "--trace-f", ""], "--trace-file"),
    (["check", "--ce", "", "P"], "--cell"),
    (["calib", "export", "P", "-o", ""], "-o/--output"),
    (["calib", "export", "P", "-o="], "-o/--output"),
    (["calib", "list", "--store", ""], "--store"),
    (["calib", "show", "P", "Distance", "--pl", ""], "--plot"),
    (["calib", "reref", "P", "Distance", "--st="], "--store"),
    (["plot", "report.json", "-o", ""], "-o/--output"),
    (["view", "P", "-o", ""], "-o/--output"),
    (["sweep", "P", "-o", ""], "-o/--output"),
    (["sweep", "P", "--gr", ""], "--grid"),
]


@pytest.mark.parametrize(("argv", "option"), EMPTY_PATHS, ids=[" ".join(a) for a, _ in EMPTY_PATHS])
def test_an_empty_path_option_is_refused_however_it_is_typed(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str], option: str
) -> None:
    """``--stor ''`` and ``-o ''`` slipped past a check of the words as typed (the default store was written)."""
    program = tmp_path / "prog.rp"
    program.write_text(Path(PROGRAM).read_text())
    monkeypatch.chdir(tmp_path)
    assert main([str(program) if word == "P" else word for word in argv]) == 64
    command = " ".join(argv[: 2 if argv[0] == "calib" else 1])
    assert capsys.readouterr().err == (
        f"rp: error: argument {option}: an empty path; give the file's name (see 'rp {command} --help')\n"
    )
    assert [p.name for p in tmp_path.iterdir()] == ["prog.rp"]


def test_every_option_that_names_a_file_is_a_path_option() -> None:
    """A new option taking a FILE, DIR or PATH is refused empty too: it must convert its value by cli._path."""
    import argparse

    from rplang.cli import _parser, _path

    def options(parser: argparse.ArgumentParser) -> list[argparse.Action]:
        found = []
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for each in action.choices.values():
                    found.extend(options(each))
            elif action.option_strings:
                found.append(action)
        return found

    kinds = ("FILE", "DIR", "PATH", "OUT", "SWEEP")  # SWEEP.toml
    named = [a for a in options(_parser()) if str(a.metavar).split(".")[0] in kinds]
    assert len(named) >= 20
    assert [a.option_strings for a in named if a.type is not _path] == []


@pytest.mark.parametrize("command", [["check"], ["run", "-n", "1", "--no-store"]], ids=["check", "run"])
def test_rp_check_and_run_beside_a_broken_cell_show_the_programs_syntax_errors_too(
    command: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only the cell file's error was shown: a user fixed it, checked (or ran) again, and only then met the
    program's. ``rp run`` says as much as ``rp check``, with the same exit code."""
    cell = (Path(PROGRAM).parent / "pickup_rod.cell.toml").read_text() + "units = = 3\n"
    broken = f"{len(cell.splitlines())}:9: error: not valid TOML: Invalid value"
    text = Path(PROGRAM).read_text()
    for name, program in (("bad", text.replace("  MOVE offsetest;", "  MOVE offsetest", 1)), ("good", text)):
        (tmp_path / f"{name}.cell.toml").write_text(cell)
        (tmp_path / f"{name}.rp").write_text(program)
    bad, good = tmp_path / "bad", tmp_path / "good"

    def check(program: Path) -> tuple[list[str], list[str]]:
        assert main([command[0], f"{program}.rp", *command[1:]]) == 65
        err = capsys.readouterr().err.splitlines()
        return [line for line in err if ": error: " in line], [line for line in err if "note: " in line]

    assert check(bad) == (
        [f"{bad}.cell.toml:{broken}", f"{bad}.rp:37:17: error: expected ';' after the MOVE statement"],
        [f"  note: of {bad}.rp only the syntax and IMPORTs were checked; its names, types and units are checked "
         "once the cell reads"],
    )  # fmt: skip
    assert check(good) == (
        [f"{good}.cell.toml:{broken}"],
        [f"  note: {good}.rp parses, IMPORTs included; its names, types and units are checked once the cell reads"],
    )


def test_a_cell_that_does_not_read_is_shown_before_the_program_whatever_their_names(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The cell file is read first and stops everything: its error leads (errors were sorted by file name, and a
    --cell named after the program printed after the program's)."""
    (tmp_path / "z.toml").write_text("[cell\n")
    (tmp_path / "a.rp").write_text("PROGRAM p() { MOVE }\n")
    assert main(["check", "--cell", str(tmp_path / "z.toml"), str(tmp_path / "a.rp")]) == 65
    err = capsys.readouterr().err
    assert [line.split(":")[0] for line in err.splitlines() if ": error: " in line] == [
        str(tmp_path / "z.toml"),
        str(tmp_path / "a.rp"),
    ]


def test_an_error_list_reads_file_by_file_in_the_order_given_each_by_position() -> None:
    from rplang.errors import ErrorList, NoSuchEntry, ProgramError, Span

    def at(file: str, line: int, column: int = 1) -> ProgramError:
        return ProgramError(f"{file} {line}", Span(file, line, column, line, column + 1))

    given = [at("z.toml", 3), at("b.rp", 9), at("a.rp", 1), at("b.rp", 2, 5), at("z.toml", 1), NoSuchEntry("no p")]
    shown = [str(e) for e in ErrorList(given).errors]
    assert shown == ["no p", "z.toml:1:1: z.toml 1", "z.toml:3:1: z.toml 3", "b.rp:2:5: b.rp 2", "b.rp:9:1: b.rp 9",
                     "a.rp:1:1: a.rp 1"]  # fmt: skip
    assert ErrorList(given[:1]).message == "1 error found"


def test_rp_calib_export_counts_in_words(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "s.sqlite")
    out = tmp_path / "one.json"
    assert main(["run", PROGRAM, "-n", "1", "--quiet", "--store", store]) == 0
    assert main(["calib", "reset", store, "Rotation"]) == 0
    capsys.readouterr()
    assert main(["calib", "export", store, "-o", str(out)]) == 0
    assert capsys.readouterr().out.startswith(f"{out}: 1 mapping exported as json")


# The four mistakes the issue names, made in the paper's program.
MISTAKES = {
    "deleted ';'": ("  MOVE offsetest;", "  MOVE offsetest", "expected ';' after the MOVE statement"),
    "misspelt mapping": (
        "getCorrection(Distance)",
        "getCorrection(Distnce)",
        "undefined name 'Distnce' (did you mean 'Distance'?)",
    ),
    "unclosed '{'": (
        "PROCEDURE releaseRod() {\n  vacuumOff();\n}",
        "PROCEDURE releaseRod() {\n  vacuumOff();\n",
        "unclosed '{'",
    ),
    "wrong arity": ("    searchRod();", "    searchRod(1, 2);", "'searchRod' takes 0 arguments, but 2 were given"),
}


@pytest.mark.parametrize("mistake", MISTAKES, ids=list(MISTAKES))
def test_mistakes_in_the_paper_program(mistake: str, tmp_path: Path) -> None:
    old, new, message = MISTAKES[mistake]
    text = (ROOT / "programs" / "pickup_rod.rp").read_text()
    assert old in text
    broken = tmp_path / "pickup_rod.rp"
    broken.write_text(text.replace(old, new, 1))
    result = rp("check", str(broken))
    assert result.returncode == 65
    assert "Traceback" not in result.stderr
    first = result.stderr.splitlines()[0]
    assert first.startswith(f"{broken}:") and f"error: {message}" in first
    assert " | " in result.stderr and "^" in result.stderr  # the line and its caret


def test_every_error_is_reported_at_once(tmp_path: Path) -> None:
    bad = tmp_path / "bad.rp"
    bad.write_text("PROGRAM main() {\n  MOVE 3;\n  y = nope;\n  nothing();\n}\n")
    result = rp("check", str(bad))
    assert result.returncode == 65
    assert result.stderr.count("error:") == 3
    assert result.stderr.strip().endswith("3 errors")


def test_endless_loop_ends_with_70_at_the_loop(tmp_path: Path) -> None:
    spin = tmp_path / "spin.rp"
    spin.write_text("PROGRAM spin() {\n  x = 0;\n  DO\n    x = x + 1;\n  WHILE TRUE\n}\n")
    result = rp("run", str(spin), "--max-steps", "5000")
    assert result.returncode == 70
    assert f"{spin}:3:3: error: step budget of 5,000 statements exhausted" in result.stderr


def test_runaway_recursion_ends_with_70(tmp_path: Path) -> None:
    rec = tmp_path / "rec.rp"
    rec.write_text("FUNCTION f(n) {\n  RETURN f(n + 1);\n}\nPROGRAM main() {\n  PRINT f(0);\n}\n")
    result = rp("run", str(rec))
    assert result.returncode == 70
    assert "lack a base case" in result.stderr and "Traceback" not in result.stderr


def test_entry_selection(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    two = tmp_path / "two.rp"
    two.write_text('// two programs\nPROGRAM a() { PRINT "a"; }\nPROGRAM b() { PRINT "b"; }\n')
    assert main(["run", str(two), "--entry", "b"]) == 0
    assert capsys.readouterr().out.startswith("b\n")
    assert main(["run", str(two), "--entry", "c"]) == 64  # the command line's mistake (it was 65, the file's)
    assert capsys.readouterr().err == f"rp: error: no PROGRAM named 'c' in {two}; its programs: a, b\n"


@pytest.mark.parametrize(
    ("entry", "hint"),
    [
        ("pik", " (did you mean 'pickupRod'?)"),  # its letters in order: too short to be close as a misspelling
        ("pickupRd", " (did you mean 'pickupRod'?)"),  # close
        ("main", ""),  # neither: the list says what there is
        ("", ""),  # an empty name holds any program's letters: no suggestion
    ],
)
def test_an_entry_that_names_no_program_is_a_usage_error_with_the_nearest_name(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], entry: str, hint: str
) -> None:
    """rp run and rp sweep alike; the program's own errors are reported beside it, and then it is the file's (65)."""
    listed = f"no PROGRAM named '{entry}' in {PROGRAM}{hint}; its programs: pickupRod"
    for command in (["run", PROGRAM, "--no-store"], ["sweep", PROGRAM, "-n", "1", "-o", str(tmp_path / "o")]):
        assert main([*command, "--entry", entry]) == 64
        assert capsys.readouterr().err == f"rp: error: {listed}\n"
    typo = tmp_path / "typo.rp"
    typo.write_text(Path(PROGRAM).read_text().replace("getCorrection(Distance)", "getCorrection(Distnce)"))
    assert main(["check", str(typo)]) == 65
    capsys.readouterr()
    assert main(["run", str(typo), "--no-store", "--entry", entry]) == 65
    err = capsys.readouterr().err
    assert err.startswith(f"rp: error: {listed.replace(PROGRAM, str(typo))}\n{typo}:36:29: error: undefined name")


def test_halt_exits_zero_with_a_message(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    prog = tmp_path / "h.rp"
    prog.write_text("PROGRAM main() {\n  HALT;\n}\n")
    assert main(["run", str(prog), "-n", "5"]) == 0
    assert f"halted by HALT at {prog}:2" in capsys.readouterr().out


def test_unknown_backend_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(PROGRAMS[0]), "--backend", "nosuch"]) == 64
    assert "unknown backend 'nosuch'" in capsys.readouterr().err


def test_the_papers_experiment_prints_its_summary(tmp_path: Path) -> None:
    report = tmp_path / "report.json"
    store = str(tmp_path / "s.sqlite")
    program = str(ROOT / "programs" / "pickup_rod.rp")
    result = rp("run", program, "-n", "40", "--seed", "1", "--report", str(report), "--store", store)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert "40 executions of pickupRod on the sim backend" in lines[0] and "seed 1" in lines[0]
    assert lines[1].split()[:6] == ["mapping", "used", "to", "right", "first", "time"]
    assert lines[2].split()[:2] == ["Distance", "locate"] and lines[3].split()[:2] == ["Rotation", "correct"]
    assert lines[4].startswith("  right first time: ") and lines[5].startswith("  reliable from: ")  # the legend
    assert "cycle time" in lines[6] and "first 10" in lines[6]
    import json

    data = json.loads(report.read_text())
    assert data["schema"] == "rplang.report/2" and len(data["executions"]) == 40
    assert set(data["summary"]["mappings"]) == {"Distance", "Rotation"}
    documented = (ROOT / "docs" / "report.md").read_text().split("```json\n", 1)[1].split("```", 1)[0]
    assert _key_paths(json.loads(documented)) == _key_paths(data)  # docs/report.md's example has every key, no other


def _key_paths(value: object, at: str = "") -> set[str]:
    """Every key path of a report ('summary.mappings.*.hit_rate'); a list by its first item, a spec as a whole
    (the documented example elides its rows), mapping names as '*' (the example shows one calibration)."""
    if isinstance(value, list):
        return _key_paths(value[0], f"{at}[]") if value else set()
    if not isinstance(value, dict) or at.endswith(".spec"):
        return set()
    named = at.endswith(("mappings", "calibrations"))
    paths = set()
    for key, item in value.items():
        path = f"{at}.{'*' if named else key}"
        paths |= {path, *_key_paths(item, path)}
    return paths


def test_a_move_outside_the_workspace_stops_with_70_at_the_move(tmp_path: Path) -> None:
    far = tmp_path / "far.rp"
    far.write_text("PROGRAM reach() {\n  MOVE HERE + {z: 10};\n  MOVE HERE + {x: 5000};\n}\n")
    result = rp("run", str(far), "-n", "2")
    assert result.returncode == 70
    assert f"{far}:3:3: error: PTP motion refused: x = " in result.stderr
    assert "outside the workspace" in result.stderr and "Traceback" not in result.stderr
    assert "2 executions failed" in result.stdout


def test_a_typo_in_a_cell_file_is_65_naming_the_key(tmp_path: Path) -> None:
    program = tmp_path / "task.rp"
    program.write_text("PROGRAM task() { MOVE HERE; }\n")
    cell = tmp_path / "task.cell.toml"  # found beside the program
    text = (ROOT / "programs" / "pickup_rod.cell.toml").read_text()
    cell.write_text(text.replace("rotation_speed = 60", "rotaton_speed = 60"))
    for command in ("check", "run"):
        result = rp(command, str(program))
        assert result.returncode == 65, result.stderr
        assert f"{cell}:26:1: error: motion.rotaton_speed: unknown key" in result.stderr  # the key's place
        assert "\n 26 | rotaton_speed = 60" in result.stderr and "\n    | ^^^^^^^^^^^^^\n" in result.stderr
    other = tmp_path / "other.toml"
    other.write_text(text)
    assert rp("run", str(program), "--cell", str(other)).returncode == 0
    assert (
        rp("run", str(program), "--cell", str(tmp_path / "missing.toml")).returncode == 64
    )  # a wrong command line, as a missing program


def test_stop_on_error_ends_the_run_at_the_first_failure(tmp_path: Path) -> None:
    far = tmp_path / "far.rp"
    far.write_text("PROGRAM reach() {\n  MOVE HERE + {x: 5000};\n}\n")
    result = rp("run", str(far), "-n", "5", "--stop-on-error")
    assert result.returncode == 70
    assert result.stderr.count("error:") == 1 and "executions failed" not in result.stdout


def test_json_and_quiet(tmp_path: Path) -> None:
    prog = tmp_path / "p.rp"
    prog.write_text('PROGRAM p() {\n  PRINT "hello";\n  MOVE HERE + {z: 5};\n}\n')
    result = rp("run", str(prog), "-n", "3", "--no-store", "--json")
    assert result.returncode == 0
    import json

    assert json.loads(result.stdout)["summary"]["executions"] == 3  # stdout is the report alone
    assert result.stderr.count("hello") == 3  # PRINT went to standard error
    quiet = rp("run", str(prog), "-n", "3", "--no-store", "--quiet")
    assert quiet.returncode == 0 and quiet.stdout == "hello\nhello\nhello\n"


def test_the_progress_bar_shows_on_a_terminal_only(tmp_path: Path) -> None:
    import os
    import pty

    args = ["run", str(ROOT / "programs" / "pickup_rod.rp"), "-n", "30", "--no-store"]
    piped = rp(*args)
    assert "━" not in piped.stdout and "30 executions" in piped.stdout
    leader, follower = pty.openpty()
    child = subprocess.Popen([sys.executable, "-m", "rplang", *args], stdout=follower, stderr=follower)
    os.close(follower)
    chunks = []
    while True:
        try:
            chunk = os.read(leader, 4096)
        except OSError:
            break
        if not chunk:
            break
        chunks.append(chunk)
    child.wait(timeout=120)
    os.close(leader)
    seen = b"".join(chunks).decode(errors="replace")
    assert child.returncode == 0
    assert "━" in seen and "/30" in seen  # the bar, counting executions
    assert "30 executions of pickupRod" in seen  # and then the summary


def test_plots_of_a_run(tmp_path: Path) -> None:
    report = tmp_path / "r.json"
    store = tmp_path / "s.sqlite"
    program = str(ROOT / "programs" / "pickup_rod.rp")
    out = tmp_path / "plots"
    result = rp("run", program, "-n", "15", "--store", str(store), "--report", str(report), "--plot", str(out))
    assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in out.iterdir())
    expected = [f"{m}-{kind}.png" for m in ("Distance", "Rotation") for kind in ("estimate", "hits")]
    assert names == [*expected, "run.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000 for p in out.iterdir())
    again = rp("plot", str(report), "-o", str(tmp_path / "again"))
    assert again.returncode == 0 and len(again.stdout.split()) == 5
    shown = rp("calib", "show", str(store), "Distance", "--plot", str(tmp_path / "d.png"))
    assert shown.returncode == 0 and (tmp_path / "d.png").read_bytes()[:4] == b"\x89PNG"
    bad = tmp_path / "bad.json"
    bad.write_text('{"schema": "something else"}')
    refused = rp("plot", str(bad))
    assert refused.returncode == 65 and "not an rp run report" in refused.stderr


def test_trace_shows_statements_readings_and_decisions(tmp_path: Path) -> None:
    import json

    lines = tmp_path / "t.jsonl"
    program = str(ROOT / "programs" / "pickup_rod.rp")
    result = rp("run", program, "-n", "2", "--seed", "1", "--no-store", "--trace", "--trace-file", str(lines))
    assert result.returncode == 0, result.stderr
    text = result.stderr
    assert "── execution 1 ──" in text and "── execution 2 ──" in text
    assert "pickup_rod.rp:36: offsetest = getCorrection(Distance);    @ {x: 400" in text
    assert "    read Sensor1 = " in text and "    PTP to {x: " in text
    assert "Distance: signal " in text and "→ x_est" in text
    assert "Rotation: signal " in text
    events = [json.loads(line) for line in lines.read_text().splitlines()]
    kinds = {e["event"] for e in events}
    assert {"execution", "statement", "reading", "motion", "action", "engine"} <= kinds
    decisions = {e["decision"] for e in events if e["event"] == "engine"}
    assert {"reference", "estimate", "update", "correction", "at_reference"} <= decisions
    for decision in ("update", "correction", "at_reference"):  # every decision that can add tuples says how many
        assert all(isinstance(e["tuples_added"], int) for e in events if e.get("decision") == decision)
    statement = next(e for e in events if e["event"] == "statement")
    assert statement["file"].endswith("pickup_rod.rp") and statement["line"] == 36 and len(statement["pose"]) == 6


def test_a_long_failing_run_counts_all_its_executions(tmp_path: Path) -> None:
    far = tmp_path / "far.rp"
    far.write_text("PROGRAM reach() {\n  MOVE HERE + {x: 5000};\n}\n")
    result = rp("run", str(far), "-n", "250", "--no-store")  # more executions than the summary keeps records of
    assert result.returncode == 70
    assert "rp: execution 1 of 250 failed:" in result.stderr
    assert "250 executions failed" in result.stdout


def test_a_report_is_valid_json_whatever_the_numbers(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Issue 21 item 2: WAIT 1e309 once printed half a JSON document and a traceback."""
    import json

    from rplang.report import dumps

    program = tmp_path / "wait.rp"
    program.write_text("PROGRAM p() { WAIT 1e308; WAIT 1e308; }\n")
    assert main(["run", str(program), "--no-store", "--json"]) == 70
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert data["executions"][0]["error"].endswith("would run the cell's clock past the range of numbers")
    assert "Traceback" not in err and "wait.rp:1:27:" in err
    assert json.loads(dumps({"t": [math.inf, 1.5, {"s": -math.nan}]})) == {"t": [None, 1.5, {"s": None}]}


def test_rp_check_checks_a_library_alone_and_rp_run_refuses_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    lib = tmp_path / "search.rp"
    lib.write_text("CONST pitch = 20 mm;\nPROCEDURE probe(p) {\n  MOVE LIN p + {z: 30};\n}\n")
    assert main(["check", str(lib)]) == 0
    assert capsys.readouterr().out == f"{lib}: ok (a library: no PROGRAM to run)\n"
    assert main(["run", str(lib), "--no-store"]) == 65
    assert "no PROGRAM in this file: nothing to run" in capsys.readouterr().err
    lib.write_text("PROCEDURE probe(p) {\n  MOVE HERE + 5;\n}\n")  # a library with a mistake: only the mistake
    assert main(["check", str(lib)]) == 65
    err = capsys.readouterr().err
    assert f"{lib}:2:15: error: cannot add a number to a pose" in err and "no PROGRAM" not in err


@pytest.mark.parametrize(
    ("words", "message"),
    [
        (["reset", "p.rp"], "rp calib reset: the MAPPING after TARGET is missing (see 'rp calib reset --help')"),
        (["import", "p.rp"], "rp calib import: the FILE after TARGET is missing"),
        (["list", "p.cell.toml"], "'p.cell.toml' is a cell or robot file: give the program (its store is beside it)"),
    ],
)
def test_a_calib_target_mistake_says_what_to_give(
    capsys: pytest.CaptureFixture[str], words: list[str], message: str
) -> None:
    assert main(["calib", *words]) == 64
    assert capsys.readouterr().err.startswith(f"rp: error: {message}")


@pytest.mark.parametrize(
    ("option", "value", "message"),
    [
        ("--report", "{tmp}/nowhere/r.json", "cannot write the report to '{tmp}/nowhere/r.json': no folder"),
        ("--report", "{tmp}", "cannot write the report to '{tmp}': it is a folder"),
        (
            "--coverage",
            "{tmp}/c.txt",
            "coverage report '{tmp}/c.txt': name it .json for rp's JSON, or .lcov or .info for LCOV (nothing was run)",
        ),
        ("--plot", "{tmp}/p.rp", "cannot write the plots to '{tmp}/p.rp': it is a file"),
    ],
)
def test_an_output_that_cannot_be_written_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str, message: str
) -> None:
    program = tmp_path / "p.rp"
    program.write_text(Path(PROGRAM).read_text())
    store = tmp_path / "s.sqlite"
    args = ["run", str(program), "-n", "2", "-q", "--store", str(store), option, value.format(tmp=tmp_path)]
    assert main(args) == 64
    assert capsys.readouterr().err.startswith(f"rp: error: {message.format(tmp=tmp_path)}")
    assert not store.exists()  # nothing ran: no store was made


def test_an_output_failing_after_the_run_says_the_calibration_is_kept(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import rplang.plot

    def full(data: object, folder: str) -> list[Path]:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(rplang.plot, "plot_report", full)
    store = tmp_path / "s.sqlite"
    assert main(["run", PROGRAM, "-n", "2", "-q", "--store", str(store), "--plot", str(tmp_path / "plots")]) == 64
    assert capsys.readouterr().err.splitlines() == [
        f"rp: error: cannot write the plots into '{tmp_path / 'plots'}': No space left on device",
        f"  note: the 2 executions ran; their calibration is in {store}",
    ]


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--cell", PROGRAM], 64, f"rp: error: '{PROGRAM}' is a program, not a cell file: give the cell file"),
        (["--cell", str(ROOT / "programs" / "pickup_rod.robot.toml")], 65, "is this a robot file? (--robot takes one"),
        (
            ["--backend", "ur", "--dry-run", "--robot", str(ROOT / "programs" / "pickup_rod.cell.toml")],
            65,
            "is this a cell file? (--cell takes one)",
        ),
    ],
)
def test_one_kind_of_file_given_for_another_is_named(
    capsys: pytest.CaptureFixture[str], args: list[str], code: int, message: str
) -> None:
    assert main(["run", PROGRAM, "-n", "1", "--no-store", *args]) == code
    assert message in capsys.readouterr().err
