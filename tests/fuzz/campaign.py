"""The program fuzzer of issue 21's campaign, shared by the CI test and the long opt-in run.

Three kinds of input, each drawn from a seeded :class:`random.Random`:

* **random bytes** — anything, most of it not even UTF-8;
* **token soup** — the language's own words, operators, hostile numbers and
  names of the paper's cell, strung together at random, so that the parser
  gets past its first token and the checker sees near-programs;
* **mutations of the corpus** — the shipped programs and every program of
  ``tests/programs``, cut, spliced, with tokens dropped, doubled, swapped or
  replaced (numbers by hostile ones), and bytes flipped.

:func:`attempt` feeds one input through what ``rp run`` does — decode, parse,
check, two executions on the simulated paper cell, the JSON report, for one
input in four the trace — and records the outcome.
The oracle: every failure is one of the project's errors
(:class:`~rplang.errors.RpError`), every one of them has a position and
formats without raising; anything else is a *foreign* exception, and the
campaign's count of those must be 0.
"""

from __future__ import annotations

import io
import json
import random
import re
import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from rplang.api import load_source, run
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.errors import ProgramError, RpError, format_error
from rplang.report import dumps
from rplang.source import decode
from rplang.trace import Tracer

ROOT = Path(__file__).resolve().parents[2]
PAPER_CELL = load_cell(ROOT / "programs" / "pickup_rod.cell.toml")
#: Seeds of the mutations: every program the project ships or tests, but the one that spends the whole string
#: budget (100 MB of concatenation) by design.
SEEDS = sorted(
    p for p in [*ROOT.glob("programs/*.rp"), *ROOT.glob("tests/programs/**/*.rp")] if p.name != "string_budget.rp"
)
#: Statements per execution: enough for the corpus's programs, few enough that an endless loop costs ~10 ms.
MAX_STEPS = 2_000
EXECUTIONS = 2

HOSTILE_NUMBERS = (
    "1e309", "1e308", "-1e308", "1.7976931348623157e308", "5e-324", "1e-400", "0", "0.0", "-0", "1e300",
    "9" * 400, "1e6", "1000001", "360", "-180", "1e308 m", "1e306 m", "2 s", "1e15", "3 rad",
)  # fmt: skip
WORDS = (
    "PROGRAM", "PROCEDURE", "FUNCTION", "CONST", "POSE", "MAPPING", "IF", "THEN", "ELSE", "DO", "WHILE", "FOR",
    "TO", "STEP", "RETURN", "WAIT", "PRINT", "HALT", "MOVE", "LIN", "PTP", "HERE", "TRUE", "FALSE", "AND", "OR",
    "NOT", "SENSORS", "POSITION", "KIND", "AXIS", "MODIFIES", "RANGE", "TOLERANCE", "SNR", "ESTIMATOR",
    "TRANSLATION", "ROTATION", "X", "Y", "Z", "linear", "Sensor1", "Sensor2", "ForceZ", "vacuumOn", "vacuumOff",
    "getCorrection", "update", "atReference", "reference", "signal", "sqrt", "round", "floor", "sin", "tan",
    "distance", "time", "x", "y", "z", "a", "b", "c", "p", "main", "Distance", "mm", "cm", "m", "deg", "s", "ms",
    "IMPORT", "TRY", "ON", "ERROR", "RETRY", "RAISE", "IN", "len", "append", "errorMessage", "errorKind", "SENSOR",
    "ACTION", "MOTION", "USER", "RUNTIME", '"lib/search.rp"',
)  # fmt: skip
NAMES = tuple(w for w in WORDS if not w.isupper())
PUNCTUATION = (*'(){}[];:,.+-*/<>=!"', "==", "!=", "<=", ">=", "//", "/*", "*/", "\n", " ", "\t")
SOUP = (*WORDS, *PUNCTUATION, *HOSTILE_NUMBERS, '"a string"', '"\\q"', "\x00", "\u2028", "é")
_TOKEN = re.compile(r'\s+|//[^\n]*|/\*.*?\*/|"(?:[^"\\\n]|\\.)*"|\d+(?:\.\d*)?(?:[eE][+-]?\d+)?|\w+|.', re.S)
_NUMBER = re.compile(r"\d+(?:\.\d*)?(?:[eE][+-]?\d+)?$")


def random_bytes(rng: random.Random) -> bytes:
    return rng.randbytes(rng.choice((0, 1, 8, 64, 512, 4096)))


def token_soup(rng: random.Random) -> bytes:
    count = rng.choice((3, 12, 40, 150))
    prefix = "PROGRAM main() {" if rng.random() < 0.5 else ""
    return (prefix + " ".join(rng.choice(SOUP) for _ in range(count))).encode()


def gentle_mutation(rng: random.Random, texts: list[str]) -> bytes:
    """Words, numbers and operators swapped for their kin: most still check, and run into the interpreter."""
    tokens = _TOKEN.findall(rng.choice(texts))
    for _ in range(rng.randint(1, 3)):
        tokens = _replace_in_kind(rng, tokens)
    return "".join(tokens).encode()


def mutation(rng: random.Random, texts: list[str]) -> bytes:
    """Cuts, splices, tokens dropped, doubled, swapped or replaced by any other, now and then a flipped bit."""
    tokens = _TOKEN.findall(rng.choice(texts))
    for _ in range(rng.randint(1, 3)):
        tokens = _mutate(rng, tokens, texts)
    data = "".join(tokens).encode()
    if data and rng.random() < 0.05:  # a flipped byte: not UTF-8, now and then
        i = rng.randrange(len(data))
        data = data[:i] + bytes([data[i] ^ (1 << rng.randrange(8))]) + data[i + 1 :]
    return data


_OPERATORS = ("+", "-", "*", "/", "<", ">", "<=", ">=", "==", "!=")
_KIN = (
    (_NUMBER.match, (*HOSTILE_NUMBERS, "1", "2", "-1", "0.5", "100", "1e3", "45")),
    (lambda t: t in _OPERATORS, _OPERATORS),
    (lambda t: t in ("LIN", "PTP"), ("LIN", "PTP")),
    (lambda t: t in "abcxyz" and len(t) == 1, tuple("abcxyz")),
    (lambda t: t in ("TRUE", "FALSE"), ("TRUE", "FALSE", "NOT TRUE")),
    (lambda t: t.isidentifier() and not t.isupper(), NAMES),
)


def _replace_in_kind(rng: random.Random, tokens: list[str]) -> list[str]:
    """One token replaced by another of its kind (a number by a number, an operator by an operator...)."""
    candidates = [k for k, t in enumerate(tokens) if not t.isspace() and not t.startswith(("//", "/*"))]
    if not candidates:
        return tokens
    k = rng.choice(candidates)
    for matches, kin in _KIN:
        if matches(tokens[k]):
            return [*tokens[:k], rng.choice(kin), *tokens[k + 1 :]]
    return tokens


def _mutate(rng: random.Random, tokens: list[str], texts: list[str]) -> list[str]:
    if not tokens:
        return [rng.choice(SOUP)]
    i = rng.randrange(len(tokens))
    j = min(len(tokens), i + rng.randint(1, 8))
    kind = rng.randrange(8)
    if kind == 0:  # a run of tokens dropped
        return tokens[:i] + tokens[j:]
    if kind == 1:  # a run doubled
        return tokens[:j] + tokens[i:j] + tokens[j:]
    if kind == 2:  # a token replaced
        return [*tokens[:i], rng.choice(SOUP), *tokens[i + 1 :]]
    if kind == 3:  # a token inserted
        return [*tokens[:i], rng.choice(SOUP), " ", *tokens[i:]]
    if kind == 4:  # two tokens swapped
        k = rng.randrange(len(tokens))
        tokens = list(tokens)
        tokens[i], tokens[k] = tokens[k], tokens[i]
        return tokens
    if kind == 5:  # spliced with another program
        other = _TOKEN.findall(rng.choice(texts))
        return tokens[:i] + other[rng.randrange(len(other) or 1) :]
    if kind == 6:  # cut short
        return tokens[:i]
    numbers = [k for k, t in enumerate(tokens) if _NUMBER.match(t)]  # a number made hostile
    k = rng.choice(numbers) if numbers else i
    return [*tokens[:k], rng.choice(HOSTILE_NUMBERS), *tokens[k + 1 :]]


@dataclass
class Tally:
    """What the inputs did, and every input that broke the oracle (to print and to replay)."""

    outcomes: Counter[str] = field(default_factory=Counter)
    foreign: list[str] = field(default_factory=list)
    slowest: tuple[float, str] = (0.0, "")

    @property
    def inputs(self) -> int:
        return sum(self.outcomes.values())

    def summary(self) -> str:
        kinds = ", ".join(f"{k} {v:,}" for k, v in sorted(self.outcomes.items()))
        return (
            f"{self.inputs:,} inputs: {kinds}; {len(self.foreign)} foreign; "
            f"slowest {self.slowest[0]:.2f} s ({self.slowest[1]})"
        )


def attempt(data: bytes, label: str, tally: Tally, traced: bool = False) -> None:
    """Run one input as ``rp run`` would, and tally its outcome (or the oracle's complaint).

    ``traced``: as ``rp run --trace --trace-file``, every JSON line of the trace parsed back.
    """
    name = f"{label}.rp"
    text = ""
    started = time.perf_counter()
    try:
        text = decode(data, name)
        loaded = load_source(text, name, backend=SimBackend(PAPER_CELL, seed=len(data)))
        jsonl = io.StringIO()
        tracer = Tracer(io.StringIO(), jsonl, {name: text}) if traced else None
        report = run(loaded, EXECUTIONS, out=lambda _: None, max_steps=MAX_STEPS, tracer=tracer)
        json.loads(dumps(report.to_json()))
        for line in jsonl.getvalue().splitlines():
            json.loads(line)
        for record in report.failed:
            assert record.failure is not None
            _placed(record.failure, text, name, tally)
        tally.outcomes["ran" if not report.failed else "failed at run time"] += 1
    except RpError as error:
        _placed(error, text, name, tally)
        tally.outcomes["refused" if isinstance(error, ProgramError) else "failed at run time"] += 1
    except Exception:
        tally.foreign.append(f"{label}: {data[:300]!r}\n{traceback.format_exc()}")
        tally.outcomes["foreign"] += 1
    took = time.perf_counter() - started
    if took > tally.slowest[0]:
        tally.slowest = (took, label)


def _placed(error: RpError, text: str, name: str, tally: Tally) -> None:
    """Each diagnostic has a position and formats with its line; otherwise the input counts as foreign."""
    unplaced = [item.message for item in error.diagnostics() if item.span is None]
    if unplaced:
        tally.foreign.append(f"{name}: an error without a position: {unplaced[0]}\n{text[:300]}")
    format_error(error, {name: text}, limit=50)


def campaign(seed: int, count: int, tally: Tally | None = None) -> Tally:
    """``count`` inputs from ``seed``: 10 % random bytes, 20 % token soup, 35 % each kind of mutation.

    An input's label (``gentle-7-123``: kind, seed, index) is enough to make it again.
    """
    tally = tally if tally is not None else Tally()
    rng = random.Random(seed)
    texts = [p.read_text(encoding="utf-8") for p in SEEDS]
    for i in range(count):
        roll = rng.random()
        if roll < 0.10:
            data, kind = random_bytes(rng), "bytes"
        elif roll < 0.30:
            data, kind = token_soup(rng), "soup"
        elif roll < 0.65:
            data, kind = mutation(rng, texts), "mutant"
        else:
            data, kind = gentle_mutation(rng, texts), "gentle"
        attempt(data, f"{kind}-{seed}-{i}", tally, traced=i % 4 == 0)
    return tally
