"""IMPORT: a library's declarations in the importer, and every import mistake at its file's position (exit 65)."""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang.api import load
from rplang.backends.fake import FakeBackend
from rplang.cli import main
from rplang.errors import EX_DATAERR, EX_OK


def _write(root: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")


def _check(root: Path, capsys: pytest.CaptureFixture[str], file: str = "main.rp") -> tuple[int, str]:
    code = main(["check", "--backend", "fake", str(root / file)])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_a_diamond_is_read_once_and_libraries_import_relative_to_themselves(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "lib/a.rp";\nIMPORT "lib/b.rp";\nPROGRAM main() { PRINT twice(base); }\n',
            "lib/a.rp": 'IMPORT "common/base.rp";\nFUNCTION twice(v) { RETURN 2 * v; }\n',
            "lib/b.rp": 'IMPORT "common/base.rp";\nPROGRAM other() { }\n',
            "lib/common/base.rp": "CONST base = 21;\n",
        },
    )
    loaded = load(tmp_path / "main.rp", backend=FakeBackend())
    names = [d.name for d in loaded.program.module.decls]
    assert names == ["base", "twice", "main"]  # base once; lib/b.rp's PROGRAM is not imported
    assert loaded.program.entry.name == "main"


def test_a_missing_file_is_an_error_at_the_import(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(tmp_path, {"main.rp": 'IMPORT "lib/a.rp";\nPROGRAM main() { }\n', "lib/a.rp": 'IMPORT "gone.rp";\n'})
    code, out = _check(tmp_path, capsys)
    assert code == EX_DATAERR
    assert f"{tmp_path / 'lib' / 'a.rp'}:1:8: error: cannot import 'gone.rp': no such file" in out


def test_a_cycle_names_both_imports(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "a.rp";\nPROGRAM main() { }\n',
            "a.rp": '// a\nIMPORT "b.rp";\n',
            "b.rp": 'IMPORT "a.rp";\n',
        },
    )
    code, out = _check(tmp_path, capsys)
    assert code == EX_DATAERR
    assert f"{tmp_path / 'b.rp'}:1:8: error: import cycle: 'a.rp' imports 'b.rp', which imports 'a.rp' here" in out
    assert f"the cycle begins at {tmp_path / 'a.rp'}:2:8" in out


def test_a_place_in_another_file_names_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A clash names both declarations; the use that gave a library's parameter its dimension is placed in the
    library (it read "at 2:19", a line of the program's file, which says something else)."""
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "lib.rp";\nCONST pitch = 5;\nPROGRAM main() { lift(30 deg); }\n',
            "lib.rp": "\nCONST pitch = 20 mm;\nPROCEDURE lift(d) {\n  MOVE HERE + {z: d};\n}\n",
        },
    )
    code, out = _check(tmp_path, capsys)
    assert code == EX_DATAERR
    main_rp, lib = tmp_path / "main.rp", tmp_path / "lib.rp"
    assert f"{main_rp}:2:7: error: duplicate declaration of 'pitch' (first declared at {lib}:2:7)" in out
    assert (
        f"{main_rp}:3:23: error: argument 1 of 'lift': 30 deg is an angle, but 'lift' uses its parameter 'd' as a "
        f"length (at {lib}:4:19: {{z: d}})"
    ) in out


def test_errors_inside_a_library_point_into_it(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "lib.rp";\nPROGRAM main() { probe(); }\n',
            "lib.rp": "PROCEDURE probe() {\n  MOVE 3;\n  WAIT 5 mm;\n}\n",
            "syntax.rp": 'IMPORT "broken.rp";\nPROGRAM main() { }\n',
            "broken.rp": "PROCEDURE p() {\n  x = ;\n}\n",
        },
    )
    code, out = _check(tmp_path, capsys)
    assert code == EX_DATAERR
    assert f"{tmp_path / 'lib.rp'}:2:8: error: MOVE needs a pose, got a number" in out
    assert f"{tmp_path / 'lib.rp'}:3:8: error: WAIT needs a duration" in out
    assert " 2 |   MOVE 3;" in out  # the library's own line under the message
    code, out = _check(tmp_path, capsys, "syntax.rp")
    assert code == EX_DATAERR and f"{tmp_path / 'broken.rp'}:2:7: error: unexpected ';'" in out


def test_a_program_importing_a_library_runs(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "lib.rp";\nPROGRAM main() { PRINT 2 * pitch; }\n',
            "lib.rp": "CONST pitch = 20 mm;\n",
        },
    )
    assert main(["run", "--backend", "fake", "-q", str(tmp_path / "main.rp")]) == EX_OK
    assert capsys.readouterr().out.splitlines()[0] == "40"


def test_errors_are_shown_file_by_file_in_the_order_the_files_are_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """The library before the program that imports it, each file's errors by line (they were sorted by file name:
    main.rp's before zz.rp's, though zz.rp is read first), whichever the checker found first."""
    _write(
        tmp_path,
        {
            "main.rp": 'IMPORT "zz.rp";\nPROGRAM main() { MOVE 3; probe(); }\nCONST probe2 = 1;\nCONST probe2 = 2;\n',
            "zz.rp": "PROCEDURE probe() {\n  WAIT 5 mm;\n  MOVE 3;\n}\n",
        },
    )
    code, out = _check(tmp_path, capsys)
    errors = [line.split(": error: ")[0] for line in out.splitlines() if ": error: " in line]
    main_rp, zz_rp = tmp_path / "main.rp", tmp_path / "zz.rp"
    assert (code, errors) == (EX_DATAERR, [f"{zz_rp}:2:8", f"{zz_rp}:3:8", f"{main_rp}:2:23", f"{main_rp}:4:7"])
