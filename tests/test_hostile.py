"""Hostile inputs to the front end (issue 21): work that stays linear, counted, never timed."""

from __future__ import annotations

import difflib
import tracemalloc
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rplang import errors
from rplang.api import load_source
from rplang.backends.fake import FakeBackend
from rplang.cli import MAX_PRINTED_ERRORS, main
from rplang.errors import EX_DATAERR, MAX_SHOWN_LINE, ErrorList, ProgramError, format_diagnostic, format_error
from rplang.parser import parse
from rplang.source import MAX_SOURCE_BYTES
from rplang.suggestions import MAX_COMPARISONS, Suggester


def _errors_of(source: str) -> ErrorList:
    with pytest.raises(ErrorList) as failure:
        load_source(source, "hostile.rp", backend=FakeBackend())
    return failure.value


# ---- did-you-mean --------------------------------------------------------------------


class _CountingMatcher(difflib.SequenceMatcher[str]):
    compared = 0

    def set_seq1(self, a: Any) -> None:
        type(self).compared += 1
        super().set_seq1(a)


def test_did_you_mean_spends_a_bounded_number_of_comparisons(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(difflib, "SequenceMatcher", _CountingMatcher)  # suggestions imports it when it asks
    _CountingMatcher.compared = 0
    lines = 3000  # every name against every name: 9 million comparisons
    source = "PROGRAM p() {\n" + "".join(f"  speed{i} = sped{i};\n" for i in range(lines)) + "}\n"
    found = _errors_of(source).errors
    assert len(found) == lines
    assert 0 < _CountingMatcher.compared <= MAX_COMPARISONS
    assert found[0].message == "undefined name 'sped0' (did you mean 'speed0'?)"  # the first mistakes still get one
    assert found[-1].message == f"undefined name 'sped{lines - 1}'"


def test_the_same_misspelling_is_searched_once(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(difflib, "SequenceMatcher", _CountingMatcher)  # suggestions imports it when it asks
    _CountingMatcher.compared = 0
    once = Suggester(["speed", "count", "total"])
    assert once("sped") == " (did you mean 'speed'?)"
    first = _CountingMatcher.compared
    assert once("sped") == " (did you mean 'speed'?)" and _CountingMatcher.compared == first


names = st.text(alphabet="abcAB_1", min_size=1, max_size=9)


@given(st.lists(names, max_size=30, unique=True), st.integers(0, 30), names)
def test_suggestions_are_difflibs_over_the_pools_in_order(pool: list[str], split: int, name: str) -> None:
    folded = {c.lower(): c for c in pool}
    if name.lower() in folded and folded[name.lower()] != name:
        expected = f" (did you mean '{folded[name.lower()]}'?)"
    else:
        close = difflib.get_close_matches(name, pool, n=1, cutoff=0.7)
        expected = f" (did you mean '{close[0]}'?)" if close else ""
    assert Suggester(pool[:split], pool[split:])(name) == expected


# ---- formatting many errors, and long lines --------------------------------------------


def test_each_file_is_split_into_lines_once(monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[int] = []

    class CountingLines(errors.SourceLines):
        def __init__(self, source: str) -> None:
            made.append(1)
            super().__init__(source)

    source = "PROGRAM p() {\n" + "  MOVE 3;\n" * 2000 + "}\n"
    failure = _errors_of(source)
    monkeypatch.setattr(errors, "SourceLines", CountingLines)
    text = format_error(failure, {"hostile.rp": source})
    assert len(made) == 1
    assert text.count("MOVE needs a pose, got a number") == 2000
    assert text.splitlines()[1] == " 2 |   MOVE 3;"


def test_the_cli_prints_the_first_errors_and_counts_the_others(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "moves.rp"
    program.write_text("PROGRAM p() {\n" + "  MOVE 3;\n" * 200 + "}\n", encoding="utf-8")
    assert main(["check", str(program)]) == EX_DATAERR
    err = capsys.readouterr().err
    assert err.count("MOVE needs a pose") == MAX_PRINTED_ERRORS
    assert f"… and {200 - MAX_PRINTED_ERRORS} more\n200 errors" in err


def test_a_long_line_is_cut_around_the_caret() -> None:
    column = 100_000
    line = "x" * (column - 1) + "@" + "y" * 100_000
    shown = format_diagnostic(ProgramError("here", errors.Span("f.rp", 1, column, 1, column + 1)), line)
    _, text, caret = shown.splitlines()
    assert len(text) <= MAX_SHOWN_LINE + 10 and text.startswith(" 1 | …") and text.endswith("…")
    assert caret.index("^") == text.index("@") and caret.count("^") == 1


def test_a_short_line_is_shown_whole() -> None:
    shown = format_diagnostic(ProgramError("here", errors.Span("f.rp", 1, 5, 1, 8)), "abc defgh ij")
    assert shown.splitlines()[1:] == [" 1 | abc defgh ij", "   |     ^^^"]


# ---- the lexer and the size limit --------------------------------------------------------


@pytest.mark.parametrize(
    "source",
    ["PROGRAM p() { }\n/*" + "x*" * 500_000 + "*/\n", 'PROGRAM p() { PRINT "' + "a\\n" * 330_000 + '"; }\n'],
    ids=["comment", "string"],
)
def test_a_megabyte_comment_or_string_lexes_in_little_memory(source: str) -> None:
    tracemalloc.start()
    try:
        parse(source)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 20 * len(source)  # the old patterns took 150 bytes per character


def test_a_source_over_the_limit_is_refused_before_lexing() -> None:
    with pytest.raises(ProgramError) as failure:
        parse("/*" + "x" * MAX_SOURCE_BYTES + "*/")
    assert failure.value.exit_code == EX_DATAERR
    assert f"the largest accepted is {MAX_SOURCE_BYTES:,} bytes" in failure.value.message


def test_the_cli_refuses_a_file_over_the_limit(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "huge.rp"
    program.write_bytes(b"PROGRAM p() { }\n//" + b"x" * MAX_SOURCE_BYTES)
    assert main(["check", str(program)]) == EX_DATAERR
    err = capsys.readouterr().err
    assert f"{program}:1:1: error: the source is {MAX_SOURCE_BYTES + 18:,} bytes" in err


# ---- bytes that are not UTF-8 -------------------------------------------------------------


@pytest.mark.parametrize(
    ("data", "where"),
    [
        (b'PROGRAM p() {\n  x = "caf\xe9";\n}\n', "2:11"),
        (b'PROGRAM p() {\n  x = "\xc3\xa9t\xc3\xa9 \xff";\n}\n', "2:12"),  # two good two-byte characters before it
        (b"\xfe\xffPROGRAM p() { }", "1:1"),
    ],
)
def test_a_source_that_is_not_utf8_exits_65_at_the_first_bad_byte(
    data: bytes, where: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "latin1.rp"
    program.write_bytes(data)
    for command in (["check"], ["run", "--no-store"]):
        assert main([*command, str(program)]) == EX_DATAERR
        err = capsys.readouterr().err
        assert f"{program}:{where}: error: not UTF-8 text" in err and "Traceback" not in err


def test_the_line_shown_is_the_line_lark_counts() -> None:
    source = "PROGRAM p() {\f// a form feed, and a \u2028 in a comment\r\n  x = ;\r\n}\n"
    with pytest.raises(errors.RpSyntaxError) as failure:
        parse(source, "f.rp")
    shown = format_diagnostic(failure.value, source).splitlines()
    assert shown[0].startswith("f.rp:2:7: error: unexpected ';'")
    assert shown[1:] == [" 2 |   x = ;", "   |       ^"]


def test_a_call_chain_cut_by_one_says_one_more_call() -> None:
    """``… 1 more call``, not ``… 1 more calls``: the count's noun agrees with it everywhere (messages.counted)."""
    from rplang.errors import MAX_SHOWN_CALLS, CallSite, RpRuntimeError, Span

    error = RpRuntimeError("boom", Span("f.rp", 1, 1, 1, 2))
    error.calls = tuple(CallSite(Span("f.rp", n, 1, n, 2), "p") for n in range(1, MAX_SHOWN_CALLS + 2))
    shown = format_diagnostic(error)
    assert "\n  … 1 more call\n" in shown and shown.count("called from") == MAX_SHOWN_CALLS
