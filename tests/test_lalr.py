"""rplang.lalr: the parser's runtime on lark's tables gives lark's AST, and its cache file is checked."""

from __future__ import annotations

import marshal
from pathlib import Path

import pytest

from rplang import lalr, parser
from rplang.errors import RpError
from rplang.syntax_errors import MISTAKES

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted([*ROOT.glob("programs/*.rp"), *ROOT.glob("tests/programs/**/*.rp"), *ROOT.glob("tests/docs/*.rp")])
EXAMPLES = [example for mistake in MISTAKES for example in mistake.examples]


def fast(text: str) -> object:
    """The runtime's own result (no lark), or :class:`~rplang.lalr.Fallback`."""
    context = parser._FILE.set("t.rp")
    try:
        return parser._runtime().parse(text)
    finally:
        parser._FILE.reset(context)


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(ROOT)) for p in FILES])
def test_every_program_parses_to_larks_ast_or_falls_back_to_larks_error(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    try:
        expected = parser.lark_parse(text, "t.rp")
    except RpError:
        with pytest.raises(lalr.Fallback):
            fast(text)
        return
    assert fast(text) == expected  # the spans too: every node's file, lines and columns


def test_the_runtime_serves_the_programs_and_falls_back_on_every_syntax_mistake() -> None:
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    from parse import generated_program

    assert fast(generated_program()) == parser.lark_parse(generated_program(), "t.rp")
    for example in EXAMPLES:  # each is a syntax error: lark words it, the runtime only steps aside
        with pytest.raises(lalr.Fallback):
            fast(example)
        with pytest.raises(RpError):
            parser.parse(example)


@pytest.mark.parametrize(
    "text",
    [
        "PROGRAM p() { WAIT 2 s; s = 1; ms = s; }",  # a unit after a number, a name elsewhere
        "PROGRAM p() { x = items[2]; y = [1, 2]; }",  # an index's '[' touches, a list's does not
        'PROGRAM p() { iffy = 1; IF iffy > 0 THEN PRINT "a"; ElSe print "b"; }',  # keywords, any case
        'PROGRAM p() { /* a\n comment */ x = 1; // to the end\n PRINT "q\\"uote"; }',  # lines counted
    ],
)
def test_the_lexers_subtleties_are_larks(text: str) -> None:
    assert fast(text) == parser.lark_parse(text, "t.rp")


def test_a_cache_file_for_another_grammar_or_layout_or_broken_is_not_used(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    grammar = parser._grammar()
    assert lalr.cached_tables(grammar) is None  # nothing kept here yet
    tables = dict(parser._runtime_tables())
    lalr.keep_tables(tables)
    path = Path(lalr.cache_file(grammar))
    assert path.parent == tmp_path and lalr.cached_tables(grammar) == tables
    for broken in (b"", b"not marshal", marshal.dumps([1, 2])):
        path.write_bytes(broken)
        assert lalr.cached_tables(grammar) is None
    path.write_bytes(marshal.dumps({**tables, "format": lalr.FORMAT + 1}))
    assert lalr.cached_tables(grammar) is None
    path.write_bytes(marshal.dumps({**tables, "grammar": grammar + "\n// changed"}))
    assert lalr.cached_tables(grammar) is None  # same file name (same CRC) but not this grammar: not used
    path.write_bytes(marshal.dumps({**tables, "lark": [*tables["lark"][:2], tables["lark"][2] + 1]}))
    assert lalr.cached_tables(grammar) is None  # another lark (reinstalled or upgraded) made them: not used


def test_the_first_process_on_a_fresh_machine_keeps_the_tables(tmp_path: Path) -> None:
    """No lark cache and no kept tables (a fresh machine, a new grammar): lark builds the grammar from its text,
    naming rules by its Tokens, and the tables kept must still be plain data (once, marshal refused them: an
    internal error on every fresh machine's first rp check)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "TMPDIR": str(tmp_path)}
    program = str(ROOT / "programs" / "pickup_rod.rp")
    for _ in range(2):  # the first builds and keeps the tables, the second reads them
        result = subprocess.run(
            [sys.executable, "-m", "rplang", "check", program], capture_output=True, text=True, env=env, check=False
        )
        assert result.returncode == 0, result.stderr
        assert "internal error" not in result.stderr
    kept = [p.name for p in tmp_path.iterdir() if p.name.startswith(".rplang_lalr_")]
    assert len(kept) == 1 and not kept[0].endswith(".partial"), kept


def test_tables_that_marshal_cannot_keep_cost_only_the_next_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    tables = {**parser._runtime_tables(), "odd": object()}
    lalr.keep_tables(tables)  # no exception
    assert list(tmp_path.iterdir()) == []
