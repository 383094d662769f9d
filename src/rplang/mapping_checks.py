"""Static checks of MAPPING declarations: rows against the engine's schema, names against the program.

A mapping's rows are parsed generically (``KEY value… ;``); here each row's
syntax becomes the engine's neutral values (numbers, symbols, lists, linear
combinations of sensors), is validated by the engine's own schema
(:mod:`rplang.engine.spec`), and the names it uses are resolved: POSITION
must name a POSE or taught pose, SENSORS only the cell's sensors. The
result is the validated :class:`~rplang.engine.spec.MappingSpec`, or errors.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from typing import Any, Protocol

from rplang import ast
from rplang.engine.spec import (
    COMMA,
    ROWS,
    LinearCombination,
    MappingSpec,
    SpecError,
    Symbol,
    build_spec,
    missing_rows,
    validate_row,
)
from rplang.engine.spec import Value as RowNeutral
from rplang.errors import Span
from rplang.suggestions import NameIndex, Suggester, did_you_mean, suggest
from rplang.units import DIMENSIONS, UNIT_OF, UNITS, is_

#: The row names indexed once, for the suggestion an unknown row gets.
_ROW_INDEX = NameIndex(ROWS)


class Names(Protocol):
    """What the mapping checks need of the checker: report an error, and the declared poses and sensors."""

    def error(self, message: str, span: Span | None) -> None: ...

    def missing(self, message: str, span: Span | None) -> None: ...

    def kind_of(self, name: str) -> str | None: ...

    def poses(self) -> list[str]: ...

    def sensors(self) -> list[str]: ...

    def constant(self, name: str) -> float | bool | str | None:
        """The value of the CONST ``name`` where it is known before the run (a literal or arithmetic of
        literals and earlier constants), else None."""
        ...

    def dimension(self, value: ast.RowValue) -> tuple[str | None, str]:
        """A row's literal or CONST name: its dimension (``length``, ``angle``, ``time``; None: a bare number)
        and how a message shows it (``60 deg``, ``'band'``)."""
        ...


class RowValueError(Exception):
    """A row value that is not one of the engine's neutral values."""

    def __init__(self, message: str, span: Span) -> None:
        super().__init__(message)
        self.message, self.span = message, span


def check_mapping(decl: ast.Mapping, names: Names) -> MappingSpec | None:
    """The validated spec of ``decl``, or ``None`` after reporting its errors to ``names``."""
    rows: dict[str, tuple[RowNeutral, ...]] = {}
    misspelt: set[str] = set()  # the rows unknown rows were taken for: their error says it, not "lacks the row"
    ok = True
    for row in decl.rows:
        if row.key in rows:
            names.error(f"duplicate row {row.key} in mapping '{decl.name}'", row.key_span)
            ok = False
            continue
        if row.key not in ROWS:
            meant = Suggester(_ROW_INDEX).closest(row.key)
            if meant:
                misspelt.add(meant)
            names.error(
                f"unknown mapping row '{row.key}'{did_you_mean(meant)}; rows are {', '.join(ROWS)}", row.key_span
            )
            ok = False
            continue
        try:
            values = row_values(row, names)
            validate_row(row.key, values)
        except RowValueError as error:
            names.error(f"{row.key}: {error.message}", error.span)
            ok = False
            continue
        except SpecError as error:
            index = _syntax_index(values_or_none(row, names), error.index)
            span = row.values[index].span if index is not None and index < len(row.values) else row.span
            names.error(f"{row.key}: {error.message}", span)
            ok = False
            continue
        rows[row.key] = values
        _check_row_names(row, values, names)
    missing = [m for m in missing_rows(list(rows) + [r.key for r in decl.rows]) if m not in misspelt]
    if missing:
        plural = "s" if len(missing) > 1 else ""
        names.error(f"mapping '{decl.name}' lacks the row{plural} {', '.join(missing)}", decl.name_span)
        ok = False
    if not ok:
        return None
    try:
        spec = build_spec(decl.name, rows)
    except SpecError as error:  # rows that are right alone but not together
        names.error(error.message, decl.name_span)
        return None
    return spec if _units_agree(decl, spec, names) else None


# ---- the units a row's numbers are written in ---------------------------------------------

#: Rows whose numbers are in the DIMENSION's unit (mm or deg), and in seconds; every other row's are bare numbers
#: (signal units, counts, factors): a unit there is a mistake, not a conversion.
_AXIS_ROWS, _TIME_ROWS = ("RANGE", "TOLERANCE", "INITIAL"), ("AGE",)
_BARE_MEANS = {"SNR": " (signal units)", "REFERENCE": " (signal units)", "INITIAL": " (signal units)"}


def _units_agree(decl: ast.Mapping, spec: MappingSpec, names: Names) -> bool:
    """Each number written with a unit (or CONST that has one) in a row is of the dimension the row means it in:
    ``RANGE [-60 mm, 60 deg]`` on a TRANSLATION and ``SNR 3 mm`` are errors at the number, as a component's are.
    """
    axes = tuple(DIMENSIONS[UNITS[unit][1]] for unit in spec.units)  # each DIMENSION's: length or angle
    ok = True
    for row in decl.rows:
        for group, values in enumerate(_grouped(row)):
            axis = axes[group : group + 1] if row.groups and group < len(axes) else axes
            for value, in_axis in _numbers(row.key, values, row.key != "INITIAL"):
                got, shown = names.dimension(value)
                want = set(axis) if in_axis and row.key in _AXIS_ROWS else set()
                want |= {"time"} if row.key in _TIME_ROWS else set()
                if got is not None and got not in want:
                    names.error(_unit_message(row.key, want, got, shown), value.span)
                    ok = False
    return ok


def _unit_message(key: str, want: set[str], got: str, shown: str) -> str:
    if not want:
        return f"{key} takes a bare number{_BARE_MEANS.get(key, '')}, but {is_(got, shown)}: drop the unit"
    wanted = " or ".join(sorted(UNIT_OF[w] for w in want))
    what = "an INITIAL TABLE's x" if key == "INITIAL" else key
    return f"{what} is in {wanted}, but {is_(got, shown)}: write it in {wanted}"


def _grouped(row: ast.MappingRow) -> Iterator[tuple[ast.RowValue, ...]]:
    """The row's values, one group per dimension of an n-D row (``RANGE [-30, 30], [-10, 10]``)."""
    for start, end in zip((0, *row.groups), (*row.groups, len(row.values)), strict=True):
        yield row.values[start:end]


def _numbers(key: str, values: Iterable[ast.RowValue], in_axis: bool) -> Iterator[tuple[ast.RowValue, bool]]:
    """Every literal and name among the values, and whether it is in the axis's unit (``in_axis``): in INITIAL
    only a TABLE entry's x is (its s and a SLOPE are signal units)."""
    for value in values:
        if isinstance(value, ast.RowTuple) and key == "INITIAL":
            for i, item in enumerate(value.items):
                yield from _numbers(key, (item,), i == 0)
        elif isinstance(value, ast.RowList | ast.RowTuple):
            yield from _numbers(key, value.items, in_axis)
        elif isinstance(value, ast.Unary):
            yield from _numbers(key, (value.operand,), in_axis)
        elif isinstance(value, ast.Binary):
            yield from _numbers(key, (value.left, value.right), in_axis)
        else:
            yield value, in_axis


def _check_row_names(row: ast.MappingRow, values: tuple[RowNeutral, ...], names: Names) -> None:
    if row.key == "POSITION" and isinstance(values[0], Symbol):
        name = values[0].name
        kind = names.kind_of(name)
        table = kind == "TAUGHT" and name not in names.poses()  # a list of taught poses
        if kind not in ("POSE", "TAUGHT") or table:
            found = f", but '{name}' is a {'list of taught poses' if table else kind}" if kind else ""
            hint = "" if kind else suggest(name, names.poses())
            names.error(f"POSITION must name a POSE{found}{hint}", row.values[0].span)
    if row.key == "SENSORS":
        sensors = names.sensors()
        for combo, syntax in zip((v for v in values if v != COMMA), row.values, strict=False):
            used = (
                combo.sensors
                if isinstance(combo, LinearCombination)
                else ((combo.name,) if isinstance(combo, Symbol) else ())
            )
            for name in used:
                if name not in sensors:
                    names.missing(f"SENSORS: the cell has no sensor '{name}'{suggest(name, sensors)}", syntax.span)


def values_or_none(row: ast.MappingRow, names: Names) -> tuple[RowNeutral, ...] | None:
    """The row's neutral values, or None where they do not convert."""
    try:
        return row_values(row, names)
    except RowValueError:
        return None


def _syntax_index(values: tuple[RowNeutral, ...] | None, index: int | None) -> int | None:
    """The index among a row's written values of its neutral value ``index`` (the commas taken out)."""
    if values is None or index is None:
        return index
    return index - sum(1 for v in values[:index] if v == COMMA)


# ---- a row's syntax as the engine's neutral values --------------------------------------


def row_values(row: ast.MappingRow, names: Names) -> tuple[RowNeutral, ...]:
    """The row's values as the engine's neutral values, CONST names replaced by their values (not in
    POSITION and SENSORS, whose names are a pose's and sensors').

    ``INITIAL SLOPE -10`` parses as the expression ``SLOPE - 10`` (a row is a list of expressions):
    outside SENSORS, a name followed by ``- value`` or ``+ value`` is the name and a signed value.
    """
    result: list[RowNeutral] = []
    for start, end in zip((0, *row.groups), (*row.groups, len(row.values)), strict=True):
        items: list[ast.RowValue] = []
        for value in row.values[start:end]:
            while isinstance(value, ast.Binary) and signed_after_name(row.key, value):
                items.extend(_split_sign(value))
                value = items.pop()
            items.append(value)
        if start:
            result.append(COMMA)
        if row.key in _NAMES_THINGS:
            result.extend(neutral(item) for item in items)
        else:
            result.extend(_resolved(neutral(item), names) for item in items)
    return tuple(result)


#: Rows whose names are a pose's or sensors' (a CONST there is an error to report, not a value to use).
_NAMES_THINGS = ("POSITION", "SENSORS")


def signed_after_name(key: str, value: ast.RowValue) -> bool:
    """Is ``value``, in row ``key``, a name followed by a signed value (``SLOPE -10``), not an expression?

    Outside SENSORS (whose values are linear combinations of sensors) a row holds no arithmetic, so
    ``NAME - x`` and ``NAME + x`` are the name and ``-x`` / ``+x``: the checker reads them so and
    ``rp fmt`` writes them so.
    """
    return (
        key != "SENSORS"
        and isinstance(value, ast.Binary)
        and value.op in ("+", "-")
        and isinstance(value.left, ast.Var)
    )


def _split_sign(value: ast.Binary) -> list[ast.RowValue]:
    """``NAME - x`` as ``NAME`` and ``-x`` (a number folded, as the parser folds ``-10``)."""
    right = value.right
    if value.op == "-":
        right = (
            ast.Number(-right.value, right.unit, right.span)
            if isinstance(right, ast.Number)
            else ast.Unary("-", right, right.span)
        )
    return [value.left, right]


def _resolved(value: RowNeutral, names: Names) -> RowNeutral:
    """A CONST name as its value; a negated CONST name (``-k``) as the negated value; lists item by item."""
    if isinstance(value, Symbol):
        known = names.constant(value.name)
        return value if known is None else known
    if isinstance(value, LinearCombination) and len(value.terms) == 1:
        name, k = value.terms[0]
        known = names.constant(name)
        if isinstance(known, float) and not isinstance(known, bool):
            return k * known
    if isinstance(value, list):
        return [_resolved(v, names) for v in value]
    if isinstance(value, tuple):
        return tuple(_resolved(v, names) for v in value)
    return value


_SENSOR_EXPRESSION = "expected a linear combination of sensors such as Sensor1 - 0.5 * Sensor2"


def neutral(value: ast.RowValue) -> RowNeutral:
    """A row's syntax as the engine's neutral values (numbers, symbols, lists...)."""
    convert = _NEUTRAL.get(type(value))
    if convert is None:
        raise RowValueError("expected a number, a name, TRUE/FALSE, [..] or a sensor expression", value.span)
    return convert(value)


_NEUTRAL: Mapping[type, Callable[[Any], RowNeutral]] = {
    ast.Number: lambda v: v.value,
    ast.Bool: lambda v: v.value,
    ast.String: lambda v: v.value,
    ast.Var: lambda v: Symbol(v.name),
    ast.RowList: lambda v: [neutral(item) for item in v.items],
    ast.RowTuple: lambda v: tuple(neutral(item) for item in v.items),
    ast.Unary: lambda v: LinearCombination(tuple(_linear(v, 1.0))),
    ast.Binary: lambda v: LinearCombination(tuple(_linear(v, 1.0))),
}


def _linear(value: ast.RowValue, k: float) -> Iterator[tuple[str, float]]:
    """The terms (sensor, factor) of a linear combination of sensors, each scaled by ``k``."""
    if isinstance(value, ast.Var):
        yield value.name, k
    elif isinstance(value, ast.Unary) and value.op == "-":
        yield from _linear(value.operand, -k)
    elif isinstance(value, ast.Binary) and value.op in ("+", "-"):
        yield from _linear(value.left, k)
        yield from _linear(value.right, k if value.op == "+" else -k)
    elif isinstance(value, ast.Binary) and value.op == "*" and isinstance(value.left, ast.Number):
        yield from _linear(value.right, k * value.left.value)
    elif isinstance(value, ast.Binary) and value.op == "*" and isinstance(value.right, ast.Number):
        yield from _linear(value.left, k * value.right.value)
    else:
        raise RowValueError(_SENSOR_EXPRESSION, value.span)
