"""rp fmt: meaning-preserving (same AST), idempotent, comments and blank lines kept; the repository is formatted."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rplang.errors import RpError
from rplang.fmt import format_source
from rplang.lexis import KEYWORDS, tokenize
from rplang.parser import parse
from rplang.walk import shape

ROOT = Path(__file__).resolve().parent.parent


def _parses(path: Path) -> bool:
    try:
        parse(path.read_text(encoding="utf-8"), str(path))
    except RpError:
        return False
    return True


CORPUS = sorted(p for p in (ROOT / "tests" / "programs").rglob("*.rp") if _parses(p))
PROGRAMS = sorted((ROOT / "programs").glob("*.rp"))
FENCE = re.compile(r"^```rp\n(.*?)^```", re.M | re.S)


def _assert_formats_well(text: str) -> str:
    formatted = format_source(text, "t.rp")
    assert shape(parse(formatted, "t.rp")) == shape(parse(text, "t.rp"))
    assert format_source(formatted, "t.rp") == formatted
    comments = [t.text for t in tokenize(text) if t.kind == "comment"]
    assert [t.text for t in tokenize(formatted) if t.kind == "comment"] == comments
    return formatted


def test_the_corpus_is_large_enough_to_mean_something() -> None:
    assert len(CORPUS) > 60


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_corpus_programs_format_to_the_same_ast_and_stay_put(path: Path) -> None:
    _assert_formats_well(path.read_text(encoding="utf-8"))


# ---- re-spaced corpus programs: the same tokens with any whitespace, comments and keyword case between them


_SEPARATORS = [" ", "  ", "\t", "\n", "\n\n\n", " // note\n", " /* a */ ", "\n  /* two\n lines */\n", "\n// own line\n"]


@st.composite
def respaced(draw: st.DrawFn) -> str:
    path = draw(st.sampled_from(CORPUS))
    tokens = tokenize(path.read_text(encoding="utf-8"))
    out = []
    for token, following in zip(tokens, [*tokens[1:], None], strict=True):
        text = token.text
        if token.kind == "keyword":
            text = draw(st.sampled_from([text.upper(), text.lower(), text.capitalize()]))
        out.append(text)
        if token.kind == "comment" and text.startswith("//"):
            out.append("\n")
        elif following is not None and following.text == "[" and following.offset == token.offset + len(token.text):
            pass  # an index's '[' touches what it indexes (items[1]); a space would make it a list
        else:
            out.append(draw(st.sampled_from(_SEPARATORS)))
    return "".join(out)


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(respaced())
def test_respaced_programs_keep_their_meaning_and_formatting_is_idempotent(text: str) -> None:
    _assert_formats_well(text)


# ---- generated programs


_names = st.sampled_from(["a", "b", "k", "dx", "probe", "s"])
_numbers = st.sampled_from(["0", "1", "2.5", ".5", "1e3", "20 mm", "2 CM", "10 deg", "500 ms"])


def _expressions() -> st.SearchStrategy[str]:
    atoms = st.one_of(
        _names, _numbers, st.just("HERE"), st.just("TRUE"), st.just('"t\\"x"'), st.just("{x: 1, z: -2}"), st.just("[]")
    )

    def wrap(e: str) -> str:
        return f"({e})" if " " in e else e

    def grow(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        operators = st.sampled_from(["+", "-", "*", "/", "<", "==", "AND", "or"])
        return st.one_of(
            st.tuples(inner, operators, inner).map(lambda p: f"{wrap(p[0])} {p[1]} {wrap(p[2])}"),
            inner.map(lambda e: f"-{wrap(e)}"),
            inner.map(lambda e: f"NOT {wrap(e)}"),
            inner.map(lambda e: f"({e})"),
            inner.map(lambda e: f"abs({e})"),
            st.tuples(inner, inner).map(lambda p: f"max({p[0]},{p[1]})"),
            inner.map(lambda e: f"({e}).x"),
            st.tuples(inner, inner).map(lambda p: f"[{p[0]},{p[1]}]"),
            st.tuples(_names, inner).map(lambda p: f"{p[0]}[{p[1]}]"),
            inner.map(lambda e: f"len([{e}])"),
        )

    return st.recursive(atoms, grow, max_leaves=6)


def _statements() -> st.SearchStrategy[str]:
    expr = _expressions()
    simple = st.one_of(
        st.tuples(_names, expr).map(lambda p: f"{p[0]} = {p[1]};"),
        expr.map(lambda e: f"move lin {e};"),
        expr.map(lambda e: f"PRINT {e}, 1;"),
        expr.map(lambda e: f"wait {e};"),
        st.just("graspIt();"),
        st.just("retry ;"),
        expr.map(lambda e: f"RETRY {e};"),
        expr.map(lambda e: f'raise "x" + ({e});'),
    )

    def grow(inner: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
        block = st.lists(inner, max_size=3).map(lambda body: "{\n" + "\n".join(body) + "\n}")
        return st.one_of(
            st.tuples(expr, inner).map(lambda p: f"IF {p[0]} THEN\n{p[1]}"),
            st.tuples(expr, block, block).map(lambda p: f"if {p[0]} then {p[1]} else {p[2]}"),
            st.tuples(expr, inner).map(lambda p: f"IF {p[0]} THEN {p[1]} ELSE\n{p[1]}"),
            # a braceless DO body cannot hold a WHILE loop (the grammar's rule): simple statements only
            st.tuples(st.lists(simple, max_size=3), expr).map(lambda p: "DO\n" + "\n".join(p[0]) + f"\nWHILE {p[1]}"),
            st.tuples(block, expr).map(lambda p: f"DO {p[0]} WHILE {p[1]};"),
            st.tuples(expr, block).map(lambda p: f"while {p[0]} {p[1]}"),
            st.tuples(_names, expr, block).map(lambda p: f"FOR {p[0]} = 1 TO {p[1]} STEP 2 {p[2]}"),
            st.tuples(_names, expr, block).map(lambda p: f"for {p[0]} in [{p[1]}] {p[2]}"),
            st.tuples(block, st.sampled_from(["", " sensor", " Action"]), block).map(
                lambda p: f"TRY {p[0]}\non error{p[1]} {p[2]}"
            ),
        )

    return st.recursive(simple, grow, max_leaves=5)


@st.composite
def generated(draw: st.DrawFn) -> str:
    body = "\n".join(draw(st.lists(_statements(), min_size=1, max_size=4)))
    text = (
        'import "lib/a.rp";\nIMPORT  "b.rp" ;\n'
        "CONST c = 2;  // a constant\nPOSE p = {x: 1};\n\n"
        "MAPPING M {\n  position p;\n DIMENSION TRANSLATION X;\n  SENSORS Sensor1 - 0.5*Sensor2;\n"
        "  SNR 5; MODIFIES FALSE;\n  RANGE [-240,240];\n}\n"
        f"PROGRAM main() {{\n{body}\n}}\nFUNCTION f(a, b) {{ RETURN a + b; }}\n"
    )
    parse(text)  # the generator writes only programs that parse
    return text


@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(generated())
def test_generated_programs_keep_their_meaning_and_formatting_is_idempotent(text: str) -> None:
    _assert_formats_well(text)


# ---- the layout itself


def test_layout_of_a_messy_program() -> None:
    messy = (
        'program   main ( ) {\nx=1+2*-3;   // c\n  if x<3 then\nprint "a" ,x ;\n'
        "else { move lin here+{ x : 1 } ; }\n\n\n\nfor i=1 to 10 step 2 { wait 500MS; }\n"
        "do\nx = x -\n1;\nwhile x > 0\n}\n"
    )
    assert format_source(messy) == (
        "PROGRAM main() {\n"
        "  x = 1 + 2 * -3;  // c\n"
        "  IF x < 3 THEN\n"
        '    PRINT "a", x;\n'
        "  ELSE { MOVE LIN HERE + {x: 1}; }\n"
        "\n"
        "  FOR i = 1 TO 10 STEP 2 { WAIT 500 ms; }\n"
        "  DO\n"
        "    x = x -\n"
        "      1;\n"
        "  WHILE x > 0\n"
        "}\n"
    )


def test_mapping_rows_constants_and_trailing_comments_align() -> None:
    text = (
        "CONST a = 1; // one\nCONST bbb = 2;   // two\n                 // more on two\n"
        "MAPPING M {\nposition p;  sensors Sensor1;\n  DIMENSION TRANSLATION X;\n}\n"
    )
    assert format_source(text) == (
        "CONST a   = 1;  // one\n"
        "CONST bbb = 2;  // two\n"
        "                // more on two\n"
        "MAPPING M {\n"
        "  POSITION  p; SENSORS Sensor1;\n"
        "  DIMENSION TRANSLATION X;\n"
        "}\n"
    )


def test_a_program_that_does_not_parse_is_not_formatted() -> None:
    with pytest.raises(RpError, match="expected"):
        format_source("PROGRAM p( { }")


# ---- the repository is formatted, and rp fmt's exit codes


@pytest.mark.parametrize("path", PROGRAMS, ids=lambda p: p.name)
def test_every_program_in_programs_is_formatted(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert format_source(text, str(path)) == text


def test_every_rp_block_in_the_docs_is_formatted() -> None:
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    blocks = [block for doc in docs for block in FENCE.findall(doc.read_text(encoding="utf-8"))]
    assert len(blocks) >= 3
    for block in blocks:
        assert format_source(block) == block


def _rp(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, check=False)


def test_rp_fmt_check_exit_codes(tmp_path: Path) -> None:
    assert _rp("fmt", "--check", *map(str, PROGRAMS)).returncode == 0
    messy = tmp_path / "messy.rp"
    messy.write_text("program p() { move  here; }\n")
    result = _rp("fmt", "--check", str(messy))
    assert result.returncode == 1
    assert "+PROGRAM p() { MOVE HERE; }" in result.stdout
    assert messy.read_text() == "program p() { move  here; }\n"  # --check changes nothing
    assert _rp("fmt", str(messy)).returncode == 0
    assert messy.read_text() == "PROGRAM p() { MOVE HERE; }\n"
    broken = tmp_path / "broken.rp"
    broken.write_text("PROGRAM p( { }\n")
    result = _rp("fmt", str(broken))
    assert result.returncode == 65
    assert "broken.rp:1:12: error:" in result.stderr
    assert "Traceback" not in result.stderr


def test_keywords_are_the_grammars() -> None:
    grammar = (ROOT / "grammar" / "rp.lark").read_text()
    assert set(re.findall(r'"([A-Z]+)"i', grammar)) == KEYWORDS


def test_units_are_the_parsers() -> None:
    from rplang.lexis import UNITS as LEXIS_UNITS
    from rplang.parser import UNITS

    assert set(UNITS) == LEXIS_UNITS
