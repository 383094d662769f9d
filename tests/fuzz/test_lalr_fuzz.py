"""The parser's own LALR runtime (rplang.lalr) against lark on fuzzed text: the same AST, or lark's error.

For every input, :func:`rplang.parser.parse` (the runtime, lark where it falls back) and
:func:`rplang.parser.lark_parse` (lark alone) must agree: the same AST with the same spans, or the same
syntax error word for word. The inputs are the campaign's token soup and mutations of the corpus, which
glue keywords to names, drop spaces before units and brackets, cut comments and strings.
"""

from __future__ import annotations

import random

import pytest
from campaign import SEEDS, gentle_mutation, mutation, token_soup

from rplang.errors import RpError
from rplang.parser import lark_parse, parse

TEXTS = [p.read_text(encoding="utf-8") for p in SEEDS]


def outcome(how: object, text: str) -> tuple[str, object]:
    try:
        return "ast", how(text, "fuzz.rp")  # type: ignore[operator]
    except RpError as error:
        return "error", (type(error).__name__, str(error))


@pytest.mark.parametrize("kind", ["soup", "gentle", "mutation"])
def test_the_runtime_parses_as_lark_does(kind: str) -> None:
    rng = random.Random(f"lalr-{kind}")
    parsed = 0
    for _ in range(400):
        if kind == "soup":
            data = token_soup(rng)
        elif kind == "gentle":
            data = gentle_mutation(rng, TEXTS)
        else:
            data = mutation(rng, TEXTS)
        text = data.decode("utf-8", "replace")
        ours, lark = outcome(parse, text), outcome(lark_parse, text)
        assert ours == lark, text
        parsed += ours[0] == "ast"
    assert parsed > (0 if kind == "soup" else 40)  # the comparison saw programs, not only errors
