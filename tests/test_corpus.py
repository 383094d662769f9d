"""The golden corpus: every ``tests/programs/**/*.rp`` states what it must do.

Directives, each in a ``//`` comment of the program:

* ``// expect: TEXT`` — the next line PRINT must produce;
* ``// expect error: LINE:COL message`` — a syntax or check error (exit 65);
  ``// expect error: lib/x.rp:LINE:COL message`` — one in a file the case imports (the path relative to the
  case's folder; without one, the error must be in the case's own file);
* ``// expect runtime error: LINE:COL message`` — a runtime error (exit 70);
* ``// executions: N`` — run N executions (default 1);
* ``// sensor NAME: v1, v2, ...`` — scripted readings on the fake backend
  (``none`` is a fault); ``// reference NAME: v`` — its reference reading.

The message in an error directive must be contained in the real one; the
set of errors must match exactly. The runner drives the same code path as
``rp run`` and also checks the exit code each error class stands for.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from rplang.api import load_source, run
from rplang.backends.fake import PAPER_SENSORS, FakeBackend
from rplang.errors import EX_DATAERR, EX_OK, EX_SOFTWARE, RpError

CORPUS = Path(__file__).parent / "programs"
#: Every program of the corpus but the libraries its cases import (``lib/`` folders).
CASES = sorted(p for p in CORPUS.rglob("*.rp") if "lib" not in p.relative_to(CORPUS).parts)
_DIRECTIVE = re.compile(
    r"//\s*(expect runtime error|expect error|expect|executions|sensor|reference)\b\s*([^:]*):\s?(.*)$"
)


@dataclass
class Expectation:
    output: list[str] = field(default_factory=list)
    errors: list[tuple[str, int, int, str]] = field(default_factory=list)  # file ("" the case's own), line, col
    exit_code: int = EX_OK
    executions: int = 1
    sensors: dict[str, list[float | None]] = field(default_factory=dict)
    reference: dict[str, float] = field(default_factory=dict)


def parse_expectations(text: str) -> Expectation:
    exp = Expectation()
    for line in text.splitlines():
        match = _DIRECTIVE.search(line)
        if not match:
            continue
        kind, name, rest = match.group(1), match.group(2).strip(), match.group(3).rstrip()
        if kind == "expect":
            exp.output.append(rest)
        elif kind in ("expect error", "expect runtime error"):
            where = re.match(r"(?:(\S+\.rp):)?(\d+):(\d+)\s+(.*)", rest)
            assert where, f"malformed directive: {line}"
            exp.errors.append((where.group(1) or "", int(where.group(2)), int(where.group(3)), where.group(4)))
            exp.exit_code = EX_DATAERR if kind == "expect error" else EX_SOFTWARE
        elif kind == "executions":
            exp.executions = int(rest)
        elif kind == "sensor":
            exp.sensors[name] = [None if v.strip() == "none" else float(v) for v in rest.split(",")]
        elif kind == "reference":
            exp.reference[name] = float(rest)
    return exp


def test_the_corpus_is_large_enough() -> None:
    assert len(CASES) >= 60


@pytest.mark.parametrize("path", CASES, ids=[str(p.relative_to(CORPUS)) for p in CASES])
def test_program(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    exp = parse_expectations(text)
    scripts: dict[str, object] = dict(PAPER_SENSORS)
    scripts.update(exp.sensors)
    backend = FakeBackend(scripts, reference=exp.reference)  # type: ignore[arg-type]
    output: list[str] = []
    errors: list[tuple[str, int, int, str]] = []
    code = EX_OK
    try:
        loaded = load_source(text, str(path), backend=backend)
        run(loaded, exp.executions, out=output.append, stop_on_error=True)
    except RpError as error:
        code = error.exit_code
        for item in error.diagnostics():
            assert item.span is not None, f"error without a position: {item.message}"
            file = "" if item.span.file == str(path) else os.path.relpath(item.span.file, path.parent)
            errors.append((file, item.span.line, item.span.column, item.message))
        if code == EX_SOFTWARE:
            assert backend.stopped, "the backend was not stopped after a runtime error"
    assert output == exp.output
    got = sorted(errors)
    want = sorted(exp.errors)
    assert len(got) == len(want), f"errors: {got}"
    for (gf, gl, gc, gm), (wf, wl, wc, wm) in zip(got, want, strict=True):
        assert (gf, gl, gc) == (wf, wl, wc), f"error at {gf}:{gl}:{gc} ({gm}), expected {wf}:{wl}:{wc} ({wm})"
        assert wm in gm, f"at {gf}:{gl}:{gc}: {gm!r} does not contain {wm!r}"
    assert code == exp.exit_code
