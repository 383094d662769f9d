"""The table of syntax mistakes: every example is worded by its own entry."""

from __future__ import annotations

import pytest
from lark.exceptions import UnexpectedInput

from rplang.errors import RpSyntaxError
from rplang.lexis import KEYWORDS
from rplang.parser import _lark, parse
from rplang.syntax_errors import KEYWORD_ROLES, MISTAKES, explain

EXAMPLES = [(m.label, example) for m in MISTAKES for example in m.examples]


@pytest.mark.parametrize(("label", "example"), EXAMPLES, ids=[f"{label}-{i}" for i, (label, _) in enumerate(EXAMPLES)])
def test_each_example_is_worded_by_its_entry(label: str, example: str) -> None:
    with pytest.raises(UnexpectedInput) as failure:
        _lark().parse(example)
    mistake, error = explain(failure.value, example, "example.rp")
    assert mistake.label == label, error.message
    assert error.span is None or error.span.file == "example.rp"


def test_every_entry_has_an_example_and_a_distinct_label() -> None:
    assert all(m.examples for m in MISTAKES)
    assert len({m.label for m in MISTAKES}) == len(MISTAKES)


@pytest.mark.parametrize(
    "source",
    [
        'PROGRAM p() { PRINT 1 "' + "x" * 10_000 + '"; }',
        "PROGRAM p() { x = 2 " + "km" * 10_000 + "; }",
        "PROGRAM " + "m" * 10_000 + " { }",
        "PROGRAM p() { " + "v" * 10_000 + " = 1 2; }",
    ],
    ids=["string", "unit", "routine name", "assigned name"],
)
def test_program_text_quoted_in_a_message_is_cut(source: str) -> None:
    with pytest.raises(RpSyntaxError) as failure:
        parse(source)
    assert len(failure.value.message) < 200 and "…" in failure.value.message


def test_every_reserved_word_says_what_it_is_for() -> None:
    assert set(KEYWORD_ROLES) == KEYWORDS


@pytest.mark.parametrize(
    "source",
    [
        "PROGRAM p() {\n  IF x == THEN PRINT 1;\n}",  # a missing operand, not a name
        "PROGRAM p() {\n  x = 1\n  step = 2;\n}",  # a missing ';' comes first
        "PROGRAM p() {\n  MOVE HERE;\n\nPROGRAM q() { }",  # a declaration inside a block
    ],
)
def test_a_keyword_used_as_a_keyword_is_not_called_a_name(source: str) -> None:
    with pytest.raises(RpSyntaxError) as failure:
        parse(source, "p.rp")
    assert "reserved word" not in failure.value.message
