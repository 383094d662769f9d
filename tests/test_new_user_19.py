"""Issue 19 as a new user meets it: each stumble of trying it from the README and docs/language.md alone."""

from __future__ import annotations

from pathlib import Path

import pytest

from rplang.cli import main


def test_a_byte_that_is_not_utf8_is_shown_under_its_caret(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "latin1.rp"
    program.write_bytes(b'PROGRAM p() {\n  PRINT "caf\xe9";\n}\n')
    assert main(["check", str(program)]) == 65
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == f"{program}:2:13: error: not UTF-8 text: byte 0xe9 cannot start or continue a character"
    assert lines[1:3] == [' 2 |   PRINT "caf\ufffd";', "   |             ^"]


def test_a_shown_line_prints_no_control_character(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "binary.rp"
    program.write_bytes(b"\x00\x1b[2JPROGRAM p() {\tMOVE 3; }\n")  # a NUL, a terminal's clear-screen, a tab
    assert main(["check", str(program)]) == 65
    err = capsys.readouterr().err
    assert " 1 | \ufffd\ufffd[2JPROGRAM p() { MOVE 3; }" in err
    assert "\x00" not in err and "\x1b" not in err
