"""Units at run time (rplang.units): checked where the checker could not prove them, and only there."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from rplang import ast, units
from rplang.api import load, load_source, run
from rplang.backends.fake import PAPER_SENSORS, FakeBackend
from rplang.errors import CheckError, ErrorList, RpError, RpRuntimeError
from rplang.parser import parse
from rplang.reaching import assigned_names, reaching
from rplang.units import Quantity
from rplang.walk import walk

PROGRAMS = sorted((Path(__file__).parent.parent / "programs").glob("*.rp"))
#: A literal of each dimension (None: a bare number).
LITERALS = {None: "2", "length": "10 mm", "angle": "30 deg", "time": "5 s"}


def _fake() -> FakeBackend:
    return FakeBackend(dict(PAPER_SENSORS))  # type: ignore[arg-type]


def _run(source: str) -> list[str]:
    out: list[str] = []
    run(load_source(source, "u.rp", backend=_fake()), 1, out=out.append, stop_on_error=True)
    return out


@pytest.mark.parametrize("path", PROGRAMS, ids=[p.name for p in PROGRAMS])
def test_every_shipped_program_is_proven_statically(path: Path) -> None:
    assert load(path).program.runtime_units is False


def test_a_proven_program_builds_no_quantity(monkeypatch: pytest.MonkeyPatch) -> None:
    made: list[float] = []
    original = Quantity.__new__

    def counting(cls: type[Quantity], value: float, dim: str) -> Quantity:
        made.append(value)
        return original(cls, value, dim)

    monkeypatch.setattr(Quantity, "__new__", counting)
    proven = "PROGRAM main() { d = HERE.z + 10 mm; MOVE HERE + {z: 5 mm, a: 2 deg}; WAIT 10 ms; PRINT d > 0; }"
    assert _run(proven) and made == []
    unproven = "PROGRAM main() { xs = [10 mm]; MOVE HERE + {z: xs[1]}; PRINT xs[1]; }"
    assert _run(unproven) == ["10"] and made == [10.0]


@pytest.mark.parametrize(
    "source",
    [
        "PROGRAM main() { xs = [1 mm, 2 deg]; }",  # a list's items
        "PROCEDURE show(v) { PRINT v; } PROGRAM main() { show(3 mm); }",  # a parameter not used as one
        "PROGRAM main() { IF TRUE THEN { v = 1 mm; } ELSE { v = 1 deg; } }",  # a local of two dimensions
        "FUNCTION f(k) { IF k > 0 THEN RETURN 1 mm; RETURN 1 deg; } PROGRAM main() { PRINT f(1); }",
        "PROGRAM main() { xs = append([], 4 s); }",
    ],
)
def test_what_the_checker_cannot_follow_is_left_to_the_run(source: str) -> None:
    assert load_source(source, "u.rp", backend=_fake()).program.runtime_units is True


@pytest.mark.parametrize(
    "source",
    [
        "PROCEDURE up(d) { MOVE HERE + {z: d}; } PROGRAM main() { up(3 mm); up(2); }",
        "FUNCTION h(p) { RETURN p.z; } PROGRAM main() { MOVE HERE + {z: h(HERE) - 5 mm}; }",
        "PROGRAM main() { v = 1 mm; FOR i = 1 TO 3 { v = v + 1 mm; } PRINT [HERE, HERE]; }",
    ],
)
def test_what_the_checker_follows_is_proven(source: str) -> None:
    assert load_source(source, "u.rp", backend=_fake()).program.runtime_units is False


def _static(op: str, a: str | None, b: str | None) -> str | None:
    source = f"PROGRAM main() {{ PRINT {LITERALS[a]} {op} {LITERALS[b]}; }}"
    try:
        load_source(source, "u.rp", backend=_fake())
    except ErrorList as errors:
        (error,) = errors.errors
        assert isinstance(error, CheckError) and error.span is not None
        return f"{error.span.column - source.index(LITERALS[b], source.index(op)) - 1}: {error.message}"
    return None


def _dynamic(op: str, a: str | None, b: str | None) -> str | None:
    source = f"PROGRAM main() {{ xs = [{LITERALS[a]}, {LITERALS[b]}]; PRINT xs[1] {op} xs[2]; }}"
    try:
        _run(source)
    except RpRuntimeError as error:
        assert error.error_kind == "RUNTIME" and error.span is not None
        return f"{error.span.column - source.index('xs[2]', source.index(op)) - 1}: {error.message}"
    return None


@pytest.mark.parametrize(("a", "b"), list(itertools.product(LITERALS, LITERALS)))
@pytest.mark.parametrize("op", ["+", "-", "*", "/", "<", "=="])
def test_the_run_refuses_exactly_what_the_checker_refuses(op: str, a: str | None, b: str | None) -> None:
    """Same operands, hidden from the checker in a list: the same verdict, at the right operand, in the same
    words (the run shows the values, in base units)."""
    static, dynamic = _static(op, a, b), _dynamic(op, a, b)
    assert (static is None) == (dynamic is None) == (not units.clash(op, a, b))
    if static is not None and dynamic is not None:
        assert static.startswith("0: ") and dynamic.startswith("0: ")
        assert static == dynamic, (static, dynamic)


def test_a_quantity_keeps_its_dimension_through_the_operators() -> None:
    out = _run(
        "PROGRAM main() { xs = [10 mm, 2]; d = -xs[1] * xs[2] / 4 + abs(xs[1]); "
        "PRINT d; MOVE HERE + {z: d}; PRINT min(d, 1 mm) + 0 mm; PRINT xs[1] / xs[1] + 1 deg; }"
    )
    assert out == ["5", "1", "2"]
    with pytest.raises(RpError, match="component a is an angle"):
        _run("PROGRAM main() { xs = [10 mm, 2]; d = -xs[1] * xs[2] / 4; MOVE HERE + {a: d}; }")


def _call_verdicts(call: str) -> tuple[str | None, str | None]:
    """The checker's and the run's message for ``call`` (its arguments literal, then hidden in a list)."""
    static = dynamic = None
    try:
        load_source(f"PROGRAM main() {{ PRINT {call}; }}", "u.rp", backend=_fake())
    except ErrorList as errors:
        static = errors.errors[0].message
    name, arguments = call.split("(", 1)
    hidden = ", ".join(f"xs[{i + 1}]" for i in range(arguments.count(",") + 1))
    try:
        _run(f"PROGRAM main() {{ xs = [{arguments[:-1]}]; PRINT {name}({hidden}); }}")
    except RpRuntimeError as error:
        dynamic = error.message
    return static, dynamic


@pytest.mark.parametrize("a", list(LITERALS))
@pytest.mark.parametrize("name", ["sin", "cos", "tan", "sqrt", "abs", "floor"])
def test_a_builtin_refuses_at_run_time_what_the_checker_refuses(name: str, a: str | None) -> None:
    static, dynamic = _call_verdicts(f"{name}({LITERALS[a]})")
    refused = (name in ("sin", "cos", "tan") and a not in (None, "angle")) or (name == "sqrt" and a is not None)
    assert (static is not None) == (dynamic is not None) == refused, (static, dynamic)
    assert static == dynamic


@pytest.mark.parametrize(("a", "b"), list(itertools.product(LITERALS, LITERALS)))
@pytest.mark.parametrize("name", ["min", "max", "atan2"])
def test_two_argument_builtins_take_one_dimension(name: str, a: str | None, b: str | None) -> None:
    static, dynamic = _call_verdicts(f"{name}({LITERALS[a]}, {LITERALS[b]})")
    refused = a is not None and b is not None and a != b
    assert (static is not None) == (dynamic is not None) == refused, (static, dynamic)
    assert static == dynamic


def test_products_keep_their_dimensions_and_sqrt_takes_a_square() -> None:
    assert units.result_dim("*", "length", "length") == "length^2"
    assert units.result_dim("/", "length", "time") == "length/time"
    assert units.result_dim("/", None, "length") == "1/length"
    assert units.result_dim("/", "length", "length") is None
    assert units.result_dim("*", "length/time", "time") == "length"
    assert units.call_dim("sqrt", ["length^2"], [""]) == ("length", None)
    assert units.unit_of("length/time") == "mm/s"
    out = _run(
        "PROGRAM main() { xs = [3 mm, 4 mm]; d = sqrt(xs[1] * xs[1] + xs[2] * xs[2]); MOVE HERE + {x: d}; PRINT d; }"
    )
    assert out == ["5"]
    with pytest.raises(RpError, match=r"component x is a length .mm., but 12 mm\^2 is not a length"):
        _run("PROGRAM main() { xs = [3 mm, 4 mm]; MOVE HERE + {x: xs[1] * xs[2]}; }")


def test_a_builtin_formats_its_arguments_only_for_a_message(monkeypatch: pytest.MonkeyPatch) -> None:
    formatted: list[float] = []
    real = units.shown

    def counting(value: float, dim: str) -> str:
        formatted.append(value)
        return real(value, dim)

    monkeypatch.setattr(units, "shown", counting)
    args: list[object] = [Quantity(30.0, "angle")]
    assert units.builtin_dim("sin", args) is None and args == [30.0] and formatted == []  # fine: nothing formatted
    assert units.builtin_dim("max", [Quantity(1.0, "length"), Quantity(2.0, "length")]) == "length"
    assert formatted == []
    from rplang.builtins import BuiltinError

    with pytest.raises(BuiltinError, match=r"sin takes an angle .*, but 5 mm is a length"):
        units.builtin_dim("sin", [Quantity(5.0, "length")])
    assert formatted == [5.0]


def _check_errors(source: str) -> list[str]:
    """``line:column message`` of each error the checker reports, in order ([] if none)."""
    try:
        load_source(source, "u.rp", backend=_fake())
    except ErrorList as errors:
        return [f"{e.span.line}:{e.span.column} {e.message}" if e.span else e.message for e in errors.errors]
    return []


#: a duration parameter 't', and a WAIT of {expr} that is not a duration
WAITED = "FUNCTION twice(a) {{ RETURN 2 mm; }}\nPROCEDURE p(t) {{ WAIT t; WAIT {expr}; }}\nPROGRAM main() {{ p(1 s); }}"
NOT_A_DURATION = "2:31 WAIT needs a duration (s, ms), but this is "


@pytest.mark.parametrize(
    ("expr", "said"),
    [
        # computed from 't' (through a sign and arithmetic): where its dimension came from is said
        ("-(t * twice(t))", "in mm*s ('t' is a duration, at 2:23: WAIT t)"),
        # 't' only passed to a call, or in a list that is indexed: the value's dimension is not 't''s
        ("twice(t) + 1 mm", "a length"),
        ("-twice(t * 2)", "a length"),
        ("[t, 2 s][1] * 1 mm", "a length"),
    ],
)
def test_a_message_names_the_origin_of_the_parameters_an_expression_computes_with(expr: str, said: str) -> None:
    assert _check_errors(WAITED.format(expr=expr)) == [NOT_A_DURATION + said]


REASSIGNED = "PROCEDURE p(d) {{ {body} }}\nPROGRAM main() {{ p({arg}); }}"
#: the call's error when a use at column {} of line 1 that sees the caller's value makes 'd' a length
AS_A_LENGTH = (
    "2:20 argument 1 of 'p': 2 deg is an angle, but 'p' uses its parameter 'd' as a length (at 1:{}: d + 1 mm)"
)


@pytest.mark.parametrize(
    ("body", "arg", "errors"),
    [
        # a use after the reassignment judges the assigned value, and gives the parameter no dimension
        ("d = 3 deg; x = d + 1 mm;", "2 deg", ["1:37 cannot add a length (1 mm) to an angle ('d')"]),
        ("d = 3 deg; x = d + 1 deg; MOVE HERE + {c: d};", "2 mm", []),
        # a use before it sees the caller's value: that use gives the dimension, the later one its own
        ("x = d + 1 mm; d = 3 deg; y = d + 1 deg;", "2 deg", [AS_A_LENGTH.format(22)]),
        # a use that may see either (a branch that may not run, a loop's next pass) still sees the caller's
        ("IF HERE.z > 0 mm THEN d = 3 deg; x = d + 1 mm;", "2 deg", [AS_A_LENGTH.format(55)]),
        ("WHILE HERE.z > 0 mm { x = d + 1 mm; d = 3 deg; }", "2 deg", [AS_A_LENGTH.format(44)]),
        # a use no path reaches (after RETURN) gives the parameter no dimension
        ("d = 3 deg; RETURN; x = d + 1 mm;", "2 deg", []),
    ],
)
def test_a_use_after_a_parameter_is_reassigned_judges_the_assigned_value(
    body: str, arg: str, errors: list[str]
) -> None:
    assert _check_errors(REASSIGNED.format(body=body, arg=arg)) == errors


def test_a_use_that_may_see_the_callers_value_or_an_assigned_one_of_another_dimension_is_left_to_the_run() -> None:
    source = REASSIGNED.format(body="WHILE HERE.z > 0 mm { x = d + 1 mm; d = 3 deg; }", arg="2 mm")
    assert load_source(source, "u.rp", backend=_fake()).program.runtime_units is True
    proven = REASSIGNED.format(body="x = d + 1 mm; d = 3 deg; y = d + 1 deg;", arg="2 mm")
    assert load_source(proven, "u.rp", backend=_fake()).program.runtime_units is False


@pytest.mark.parametrize(
    ("body", "retried"),
    [
        ("TRY { x = d + 1 mm; d = 3 deg; } ON ERROR { RETRY; }", True),
        ("TRY { x = d + 1 mm; IF HERE.z > 0 mm THEN { d = 3 deg; } } ON ERROR { RETRY; }", True),
        ("TRY { x = d + 1 mm; d = 3 deg; } ON ERROR { }", False),
    ],
)
def test_a_read_in_a_retried_try_whose_block_reassigns_the_parameter_may_see_the_assigned_value(
    body: str, retried: bool
) -> None:
    """The block runs again after RETRY: its read of d may see the angle assigned on the last try, so the length
    it is used as is left to the run; without RETRY, only the caller's value reaches it, and it is proven."""
    source = REASSIGNED.format(body=body, arg="2 mm")
    assert load_source(source, "u.rp", backend=_fake()).program.runtime_units is retried


@pytest.mark.parametrize(
    ("body", "seen"),
    [
        ("d = 1 deg; PRINT d;", {"set"}),
        ("IF HERE.z > 0 mm THEN { d = 1 deg; RETURN; } PRINT d;", {"own"}),  # nothing is live after RETURN
        ("IF HERE.z > 0 mm THEN d = 1 deg; ELSE d = 2 deg; PRINT d;", {"set"}),
        ("DO { PRINT d; d = 1 deg; } WHILE HERE.z > 0 mm;", {"own", "set"}),
        ("FOR i = 1 TO 3 { PRINT d; d = 1 deg; }", {"own", "set"}),
        ("FOR d = 1 TO 3 { } PRINT d;", {"own", "set"}),  # a FOR may run no times
        ("TRY { d = 1 deg; } ON ERROR { PRINT d; }", {"own", "set"}),  # the handler: from any point of the block
        ("TRY { PRINT d; d = 1 deg; } ON ERROR { RETRY; }", {"own", "set"}),  # RETRY runs the block again
        # ... and so does an assignment nested in the block retried, or a FOR's
        ("TRY { PRINT d; IF HERE.z > 0 mm THEN { d = 1 deg; } } ON ERROR { RETRY; }", {"own", "set"}),
        ("TRY { PRINT d; FOR d = 1 TO 2 { } } ON ERROR { RETRY; }", {"own", "set"}),
        ("TRY { PRINT d; d = 1 deg; } ON ERROR { }", {"own"}),
        ("d = 1 deg; RETURN; PRINT d;", set()),  # no path reaches it
    ],
)
def test_a_read_of_a_parameter_sees_the_values_that_may_reach_it(body: str, seen: set[str]) -> None:
    (routine,) = parse(f"PROCEDURE p(d) {{ {body} }}").decls
    assert isinstance(routine, ast.Routine)
    sees = reaching(routine, (name for name, _ in assigned_names(routine.body)))
    (read,) = (n for s in routine.body for n in walk(s) if isinstance(n, ast.Var) and n.name == "d")
    assert sees[id(read)] == seen


def test_the_checker_walks_each_routine_s_values_once_for_both_passes(monkeypatch: pytest.MonkeyPatch) -> None:
    """What reaches each read, and the assignments (declared, then their types inferred in each pass)."""
    from rplang import checker
    from rplang import reaching as module

    walked: list[str] = []
    bodies: list[int] = []

    def counting(routine: ast.Routine, assigned: object) -> dict[int, frozenset[str]]:
        walked.append(routine.name)
        return reaching(routine, assigned)  # type: ignore[arg-type]

    def listing(body: tuple[ast.Stmt, ...]) -> object:
        bodies.append(id(body))
        return module.assignments(body)

    monkeypatch.setattr(checker, "reaching", counting)
    monkeypatch.setattr(checker, "assignments", listing)
    source = REASSIGNED.format(body="x = d + 1 mm; d = 3 deg; y = d + 1 deg;", arg="2 mm")
    load_source(source, "u.rp", backend=_fake())
    assert sorted(walked) == sorted(set(walked)) and walked  # each routine once, though checked twice
    assert sorted(bodies) == sorted(set(bodies)) and len(bodies) == len(walked)
