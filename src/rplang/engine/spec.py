"""The mapping specification and its schema (the paper's Table 1, and more).

A mapping names the reference pose (POSITION, also the task frame), the
DIMENSION in which the change occurs, the SENSORS whose (combined) signal
observes it, the SNR below which a change is not recognised, whether a robot
motion alters the signal (MODIFIES), and the RANGE every correction is
clamped to. Optional rows tune the engine.

The language hands rows over as *neutral values*, so this module never sees
a syntax tree:

* numbers are ``float`` (already in mm, deg or s), truth values ``bool``,
  strings ``str``;
* a bare name is a :class:`Symbol`;
* a linear expression of names (``Sensor1 - Sensor2``, ``0.5 * S``) is a
  :class:`LinearCombination`;
* ``[a, b]`` is a ``list``, ``(a, b)`` a ``tuple``;
* the comma between a row's value groups is :data:`COMMA`.

An *n-D mapping* (issue 17, the paper's closing remark of §4.1: "combine
multiple sensors to obtain an n-dimensional signal ... the Broyden method")
lists several degrees of freedom and as many sensor expressions or more,
one group each, separated by commas::

    DIMENSION TRANSLATION X, TRANSLATION Y, ROTATION Z;
    SENSORS   Sensor1, Sensor2, Sensor3;
    SNR       5;                          -- one value for all, or one per sensor expression
    RANGE     [-30, 30], [-30, 30], [-10, 10];  -- one for all, or one per dimension

Its spec keeps the first group in the 1-D fields (kind, axis, sensors, snr,
range) and every group in :attr:`MappingSpec.dimensions`, ``signals``,
``snrs`` and ``ranges`` (broadcast to full length); a 1-D mapping leaves
those empty, so its JSON, its store fingerprint and its decisions are the
ones they were before n-D mappings existed.

:func:`validate_row` checks one row and returns the fields it sets; it raises
:class:`SpecError` whose ``index`` says which value of the row is wrong, so
the language can point at it. :data:`ROWS` is the schema the checker uses.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any


class SpecError(ValueError):
    """A mapping row is wrong. ``index`` is the offending value's position, if any; ``row`` the row that is
    wrong, when rows were checked together (:func:`replace_rows`; None: a rule between rows)."""

    def __init__(self, message: str, index: int | None = None, row: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.index = index
        self.row = row


@dataclass(frozen=True, slots=True)
class Symbol:
    """A bare name written in a mapping row."""

    name: str


@dataclass(frozen=True, slots=True)
class LinearCombination:
    """``Σ coefficient · sensor`` — the mapping's signal before s_ref is taken off."""

    terms: tuple[tuple[str, float], ...]

    @property
    def sensors(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.terms)

    def __str__(self) -> str:
        parts = []
        for i, (name, k) in enumerate(self.terms):
            sign = "-" if k < 0 else ("+" if i else "")
            mag = "" if abs(k) == 1 else f"{abs(k):g} * "
            parts.append(f"{sign} {mag}{name}".strip() if i else f"{sign}{mag}{name}")
        return " ".join(parts)


Value = float | bool | str | Symbol | LinearCombination | list[Any] | tuple[Any, ...]

#: The comma between a row's value groups, as the language hands it over (no name can be written ",").
COMMA = Symbol(",")
#: The rows that take one value group per dimension or sensor expression (an n-D mapping).
GROUPED_ROWS = ("DIMENSION", "SENSORS", "SNR", "RANGE")
#: The estimators of an n-D mapping (:mod:`rplang.engine.ndchangefn`); its ESTIMATOR row names one of them.
ND_ESTIMATORS = ("local", "rbf")

#: The estimators of a one-dimensional mapping (:mod:`rplang.engine.changefn`).
LINE_ESTIMATORS = ("linear", "isotonic", "pchip", "hybrid")
ESTIMATORS = (*LINE_ESTIMATORS, *ND_ESTIMATORS)
#: Chosen by measurement: benchmarks/engine.py, the synthetic learning study.
DEFAULT_ESTIMATOR = "isotonic"
REFERENCE_MODES = ("fixed", "track")
#: Drift handling by default, chosen by measurement (benchmarks/drift.py, docs/drift.md); with ESTIMATOR
#: linear the paper's method stays whole: no forgetting, a fixed reference.
DEFAULT_FORGET = 0.97
DEFAULT_REFERENCE = "track"
KINDS = ("TRANSLATION", "ROTATION")
AXES = ("X", "Y", "Z")
#: In which frame a DIMENSION is meant: the POSITION's tool frame (the paper's task frame, the default) or the
#: world's axes through the POSITION.
FRAMES = ("tool", "world")
DEFAULT_FRAME = "tool"


@dataclass(frozen=True, slots=True)
class MappingSpec:
    """A validated mapping. Lengths in mm, angles in degrees, times in seconds."""

    name: str
    position: str  # name of the reference pose p_ref (the task frame)
    kind: str  # "TRANSLATION" or "ROTATION"
    axis: str  # "X", "Y" or "Z" of the task frame
    sensors: LinearCombination
    snr: float  # signal units (e.g. ADC counts)
    modifies: bool
    range: tuple[float, float]  # mm or deg
    estimator: str = DEFAULT_ESTIMATOR
    initial_slope: float = 1.0  # signal units per mm or deg
    initial_table: tuple[tuple[float, float], ...] = ()
    tolerance: float | None = None  # mm or deg; None: derived (Calibration.tolerance)
    samples: int = 1
    max_corrections: int = 20
    window: int | None = None
    age: float | None = None  # s
    forget: float | None = None  # λ: the weight of a tuple n tuples old is λ^n; None: the default (forgetting)
    reference: str | None = None  # "fixed" or "track" (Case 1: follow an additive drift); None: the default
    reference_signal: float | None = None  # s_ref given in the REFERENCE row (signal units); None: measured
    frame: str = DEFAULT_FRAME  # "tool" or "world": the frame the DIMENSION's axis is meant in
    extras: Mapping[str, Any] = field(default_factory=dict)
    # An n-D mapping: every (kind, axis), sensor expression, SNR (signal units) and RANGE (mm or deg); () for 1-D.
    dimensions: tuple[tuple[str, str], ...] = ()
    signals: tuple[LinearCombination, ...] = ()
    snrs: tuple[float, ...] = ()
    ranges: tuple[tuple[float, float], ...] = ()
    initial_slopes: tuple[float, ...] = ()  # INITIAL SLOPE [k1, k2, ...]: the initial Jacobian's diagonal

    @property
    def is_nd(self) -> bool:
        """Does the mapping span several dimensions or sensor expressions (the Broyden engine)?"""
        return bool(self.dimensions)

    @property
    def units(self) -> tuple[str, ...]:
        """Each dimension's unit (mm or deg)."""
        return tuple("mm" if kind == "TRANSLATION" else "deg" for kind, _ in self.dimensions or ((self.kind, ""),))

    @property
    def forget_factor(self) -> float:
        """λ in effect: the FORGET row, else 0.97 — or 1 (never forget) for the paper's linear estimator."""
        if self.forget is not None:
            return self.forget
        return 1.0 if self.estimator == "linear" else DEFAULT_FORGET

    @property
    def reference_mode(self) -> str:
        """The REFERENCE row, else "track" — or "fixed" for the paper's linear estimator."""
        if self.reference is not None:
            return self.reference
        return "fixed" if self.estimator == "linear" else DEFAULT_REFERENCE

    @property
    def unit(self) -> str:
        return "mm" if self.kind == "TRANSLATION" else "deg"

    def clamp(self, correction: float) -> float:
        low, high = self.range
        return min(high, max(low, correction))


# ---- row parsers ------------------------------------------------------------------


#: The largest magnitude of a number in a row (mm, deg, signal units): far beyond any cell, and small enough
#: that the estimators' sums of squares and products stay finite (an INITIAL TABLE x of 1e308 overflowed them).
LARGEST_ROW_NUMBER = 1e9


def _number(value: Value, what: str, index: int = 0) -> float:
    if isinstance(value, bool) or not isinstance(value, float | int):
        raise SpecError(f"expected {what}, got {_show(value)}", index)
    if not abs(value) <= LARGEST_ROW_NUMBER:  # also NaN and inf
        raise SpecError(f"expected {what} of at most {LARGEST_ROW_NUMBER:g} in magnitude, got {_show(value)}", index)
    return float(value)


def _show(value: Value) -> str:
    if isinstance(value, Symbol):
        return f"the name '{value.name}'"
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, LinearCombination):
        return f"'{value}'"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, tuple):
        return "a tuple"
    if isinstance(value, str):
        return f'"{value}"'
    return f"{value:g}"


def _count(values: Sequence[Value], n: int, what: str) -> None:
    if len(values) != n:
        raise SpecError(f"expected {what}", n if len(values) > n else None)


def _groups(values: Sequence[Value]) -> list[tuple[int, Sequence[Value]]]:
    """The row's value groups between commas, each with the index of its first value."""
    groups: list[tuple[int, Sequence[Value]]] = []
    start = 0
    for i, value in enumerate([*values, COMMA]):
        if value == COMMA:
            groups.append((start, values[start:i]))
            start = i + 1
    return groups


def _grouped(
    parse: Callable[[Sequence[Value]], dict[str, Any]], first: Sequence[str], every: str
) -> Callable[[Sequence[Value]], dict[str, Any]]:
    """A row of one value group per dimension: the first group's fields, and ``every`` group's (if several)."""

    def parse_groups(values: Sequence[Value]) -> dict[str, Any]:
        fields: list[dict[str, Any]] = []
        for start, group in _groups(values):
            try:
                fields.append(parse(group))
            except SpecError as error:
                index = None if error.index is None else start + error.index
                raise SpecError(error.message, index) from None
        value = {k: fields[0][k] for k in first}
        several = tuple(f[first[0]] if len(first) == 1 else tuple(f[k] for k in first) for f in fields)
        value[every] = several if len(fields) > 1 else ()
        return value

    return parse_groups


def _position(values: Sequence[Value]) -> dict[str, Any]:
    _count(values, 1, "the name of a POSE")
    if not isinstance(values[0], Symbol):
        raise SpecError(f"expected the name of a POSE, got {_show(values[0])}", 0)
    return {"position": values[0].name}


def _dimension(values: Sequence[Value]) -> dict[str, Any]:
    expected = "TRANSLATION X|Y|Z or ROTATION X|Y|Z"
    _count(values, 2, expected)
    kind, axis = values
    if not isinstance(kind, Symbol) or kind.name.upper() not in KINDS:
        raise SpecError(f"expected {expected}, got {_show(kind)}", 0)
    if not isinstance(axis, Symbol) or axis.name.upper() not in AXES:
        raise SpecError(f"expected the axis X, Y or Z, got {_show(axis)}", 1)
    return {"kind": kind.name.upper(), "axis": axis.name.upper()}


def _sensors(values: Sequence[Value]) -> dict[str, Any]:
    expected = "a sensor or a linear combination of sensors (e.g. Sensor1 - Sensor2)"
    _count(values, 1, expected)
    value = values[0]
    if isinstance(value, Symbol):
        value = LinearCombination(((value.name, 1.0),))
    if not isinstance(value, LinearCombination) or not value.terms:
        raise SpecError(f"expected {expected}, got {_show(value)}", 0)
    return {"sensors": value}


def _snr(values: Sequence[Value]) -> dict[str, Any]:
    _count(values, 1, "one positive number")
    snr = _number(values[0], "a positive number")
    if snr <= 0:
        raise SpecError(f"expected a positive number, got {snr:g}", 0)
    return {"snr": snr}


def _modifies(values: Sequence[Value]) -> dict[str, Any]:
    _count(values, 1, "TRUE or FALSE")
    if not isinstance(values[0], bool):
        raise SpecError(f"expected TRUE or FALSE, got {_show(values[0])}", 0)
    return {"modifies": values[0]}


def _range(values: Sequence[Value]) -> dict[str, Any]:
    expected = "an interval [low, high] with low < 0 < high"
    _count(values, 1, expected)
    value = values[0]
    if not isinstance(value, list) or len(value) != 2:
        raise SpecError(f"expected {expected}, got {_show(value)}", 0)
    low, high = (_number(v, "a number", 0) for v in value)
    if not low < 0 < high:
        raise SpecError(f"expected {expected}, got [{low:g}, {high:g}]", 0)
    return {"range": (low, high)}


def _estimator(values: Sequence[Value]) -> dict[str, Any]:
    expected = "one of " + ", ".join(ESTIMATORS)
    _count(values, 1, expected)
    value = values[0]
    if not isinstance(value, Symbol) or value.name.lower() not in ESTIMATORS:
        raise SpecError(f"expected {expected}, got {_show(value)}", 0)
    return {"estimator": value.name.lower()}


def _initial(values: Sequence[Value]) -> dict[str, Any]:
    expected = "SLOPE k or TABLE [(x, s), ...]"
    if len(values) != 2 or not isinstance(values[0], Symbol):
        raise SpecError(f"expected {expected}", 0 if values else None)
    how = values[0].name.upper()
    if how == "SLOPE" and isinstance(values[1], list):  # an n-D mapping's: one per dimension
        slopes = tuple(_number(v, "a non-zero slope", 1) for v in values[1])
        if not slopes or 0 in slopes:
            raise SpecError("expected a list of non-zero slopes, one per dimension", 1)
        return {"initial_slope": slopes[0], "initial_slopes": slopes}
    if how == "SLOPE":
        slope = _number(values[1], "a non-zero slope", 1)
        if slope == 0:
            raise SpecError("expected a non-zero slope", 1)
        return {"initial_slope": slope}
    if how == "TABLE":
        table = values[1]
        if not isinstance(table, list) or not table:
            raise SpecError("expected a list of (x, s) pairs", 1)
        pairs = []
        for item in table:
            if not isinstance(item, tuple) or len(item) != 2:
                raise SpecError("expected each entry of the TABLE to be a pair (x, s)", 1)
            pairs.append((_number(item[0], "a number", 1), _number(item[1], "a number", 1)))
        return {"initial_table": tuple(pairs)}
    raise SpecError(f"expected {expected}, got {_show(values[0])}", 0)


def _positive(name: str, integer: bool) -> Callable[[Sequence[Value]], dict[str, Any]]:
    what = "a positive whole number" if integer else "a positive number"

    def parse(values: Sequence[Value]) -> dict[str, Any]:
        _count(values, 1, what)
        number = _number(values[0], what)
        if number <= 0 or (integer and number != int(number)):
            raise SpecError(f"expected {what}, got {number:g}", 0)
        return {name: int(number) if integer else number}

    return parse


def _forget(values: Sequence[Value]) -> dict[str, Any]:
    expected = "a factor λ with 0 < λ <= 1 (0.95: the last 20 tuples count most; 1: never forget)"
    _count(values, 1, expected)
    factor = _number(values[0], expected)
    if not 0 < factor <= 1:
        raise SpecError(f"expected {expected}, got {factor:g}", 0)
    return {"forget": factor}


def _reference(values: Sequence[Value]) -> dict[str, Any]:
    """``REFERENCE FIXED|TRACK``, ``REFERENCE s`` (s_ref given, in signal units) or both: ``REFERENCE 512 FIXED``."""
    expected = "FIXED or TRACK, s_ref as a number, or both (REFERENCE 512 FIXED)"
    if not 1 <= len(values) <= 2:
        raise SpecError(f"expected {expected}", 2 if len(values) > 2 else None)
    fields: dict[str, Any] = {}
    for index, value in enumerate(values):
        if isinstance(value, Symbol) and value.name.lower() in REFERENCE_MODES and "reference" not in fields:
            fields["reference"] = value.name.lower()
        elif isinstance(value, float | int) and not isinstance(value, bool) and "reference_signal" not in fields:
            fields["reference_signal"] = _number(value, "a number", index)
        else:
            raise SpecError(f"expected {expected}, got {_show(value)}", index)
    return fields


def _frame(values: Sequence[Value]) -> dict[str, Any]:
    expected = "TOOL (the POSITION's tool frame) or WORLD"
    _count(values, 1, expected)
    value = values[0]
    if not isinstance(value, Symbol) or value.name.lower() not in FRAMES:
        raise SpecError(f"expected {expected}, got {_show(value)}", 0)
    return {"frame": value.name.lower()}


@dataclass(frozen=True, slots=True)
class RowSchema:
    """One row of the schema: whether it is required, how it parses, what it means."""

    parse: Callable[[Sequence[Value]], dict[str, Any]]
    required: bool
    doc: str


ROWS: dict[str, RowSchema] = {
    "POSITION": RowSchema(_position, True, "reference pose p_ref; also the task frame"),
    "DIMENSION": RowSchema(
        _grouped(_dimension, ("kind", "axis"), "dimensions"),
        True,
        "TRANSLATION X|Y|Z or ROTATION X|Y|Z of the task frame; several, comma-separated: an n-D mapping",
    ),
    "SENSORS": RowSchema(
        _grouped(_sensors, ("sensors",), "signals"),
        True,
        "one sensor or a linear combination of sensors; n-D: one per dimension or more, comma-separated",
    ),
    "SNR": RowSchema(
        _grouped(_snr, ("snr",), "snrs"), True, "a change is recognised when |s - s_ref| > SNR; n-D: one or one each"
    ),
    "MODIFIES": RowSchema(_modifies, True, "does a robot motion alter the signal?"),
    "RANGE": RowSchema(
        _grouped(_range, ("range",), "ranges"),
        True,
        "every correction is clamped to [low, high] (mm or deg); n-D: one or one per dimension",
    ),
    "ESTIMATOR": RowSchema(
        _estimator, False, "linear (the paper), isotonic (the default), pchip or hybrid; n-D: local or rbf"
    ),
    "INITIAL": RowSchema(
        _initial, False, "SLOPE k (default 1, the bisecting line; n-D: [k1, k2, ...]) or TABLE [(x, s), ...]"
    ),
    "TOLERANCE": RowSchema(_positive("tolerance", False), False, "estimate error rated within tolerance (mm or deg)"),
    "SAMPLES": RowSchema(_positive("samples", True), False, "readings per signal (a trimmed mean from 3 on)"),
    "MAXCORRECTIONS": RowSchema(_positive("max_corrections", True), False, "corrective motions allowed (default 20)"),
    "WINDOW": RowSchema(_positive("window", True), False, "keep only the newest n tuples"),
    "AGE": RowSchema(_positive("age", False), False, "keep only tuples younger than this (s)"),
    "FORGET": RowSchema(_forget, False, "weigh a tuple n tuples old by λ^n (default 0.97; 1: never)"),
    "REFERENCE": RowSchema(
        _reference, False, "TRACK (default) an additive drift of s_ref from updates, or FIXED; a number gives s_ref"
    ),
    "FRAME": RowSchema(_frame, False, "the frame DIMENSION is meant in: TOOL (the POSITION's, default) or WORLD"),
}


def validate_row(key: str, values: Sequence[Value]) -> dict[str, Any]:
    """Check one row against :data:`ROWS`; return the fields it sets."""
    schema = ROWS.get(key.upper())
    if schema is None:
        raise SpecError(f"unknown mapping row '{key}'")
    if key.upper() not in GROUPED_ROWS and COMMA in values:
        raise SpecError(
            f"expected one value group: commas separate the groups of an n-D mapping's {', '.join(GROUPED_ROWS)}",
            list(values).index(COMMA),
        )
    return schema.parse(values)


def missing_rows(keys: Sequence[str]) -> list[str]:
    """The required rows not among ``keys``, in schema order."""
    present = {k.upper() for k in keys}
    return [k for k, s in ROWS.items() if s.required and k not in present]


def build_spec(name: str, rows: Mapping[str, Sequence[Value]]) -> MappingSpec:
    """Validate every row and build the spec; raises the first :class:`SpecError`."""
    missing = missing_rows(list(rows))
    if missing:
        raise SpecError(f"mapping '{name}' lacks the row{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    fields: dict[str, Any] = {}
    for key, values in rows.items():
        fields.update(validate_row(key, values))
    return _consistent(MappingSpec(name=name, **fields))


def replace_rows(spec: MappingSpec, rows: Mapping[str, Sequence[Value]]) -> MappingSpec:
    """``spec`` with ``rows`` written over it (a sweep point's), each validated as in a program (a wrong one's
    SpecError names its ``row``), then the rules between rows."""
    fields: dict[str, Any] = {}
    for key, values in rows.items():
        try:
            fields.update(validate_row(key, values))
        except SpecError as error:
            raise SpecError(error.message, error.index, key) from None
    return _consistent(dataclasses.replace(spec, **fields))


def _consistent(spec: MappingSpec) -> MappingSpec:
    """The rules between rows."""
    if spec.forget is not None and spec.forget < 1.0 and spec.estimator == "linear":
        raise SpecError("FORGET weighs tuples, which the paper's linear interpolation cannot: use ESTIMATOR isotonic")
    if spec.dimensions or spec.signals or spec.snrs or spec.ranges or spec.initial_slopes:
        return _consistent_nd(spec)
    if spec.estimator in ND_ESTIMATORS:
        raise SpecError(f"{spec.name}: ESTIMATOR {spec.estimator} is for n-D mappings; one dimension takes one of "
                        + ", ".join(LINE_ESTIMATORS))  # fmt: skip
    return spec


def _consistent_nd(spec: MappingSpec) -> MappingSpec:
    """An n-D mapping's groups: shapes that agree, broadcast to full length."""
    dimensions = spec.dimensions or ((spec.kind, spec.axis),)
    signals = spec.signals or (spec.sensors,)
    n, m, name = len(dimensions), len(signals), spec.name
    if len(set(dimensions)) < n:
        raise SpecError(f"{name}: DIMENSION names a degree of freedom twice")
    if m < n:
        raise SpecError(
            f"{name}: {n} dimensions but {m} sensor expression{'s' if m > 1 else ''} "
            "(an n-D mapping needs at least one sensor expression per dimension)"
        )
    snrs = spec.snrs or (spec.snr,)
    if len(snrs) not in (1, m):
        raise SpecError(f"{name}: {len(snrs)} SNR values for {m} sensor expressions (give one, or one each)")
    ranges = spec.ranges or (spec.range,)
    if len(ranges) not in (1, n):
        raise SpecError(f"{name}: {len(ranges)} RANGE intervals for {n} dimensions (give one, or one each)")
    if spec.estimator not in (DEFAULT_ESTIMATOR, *ND_ESTIMATORS):
        raise SpecError(f"{name}: an n-D mapping's ESTIMATOR is one of {', '.join(ND_ESTIMATORS)}")
    if spec.initial_table:
        raise SpecError(f"{name}: INITIAL TABLE is not yet supported for an n-D mapping (INITIAL SLOPE is)")
    if spec.reference_signal is not None:
        raise SpecError(
            f"{name}: REFERENCE gives one s_ref, an n-D mapping has one per sensor expression: let it be measured, "
            "or call reference(M) where the object is at its reference"
        )
    if len(spec.initial_slopes) not in (0, n):
        raise SpecError(f"{name}: INITIAL SLOPE lists {len(spec.initial_slopes)} slopes for {n} dimensions")
    return dataclasses.replace(
        spec, dimensions=dimensions, signals=signals,
        snrs=snrs * (m if len(snrs) == 1 else 1), ranges=ranges * (n if len(ranges) == 1 else 1),
    )  # fmt: skip


def spec_to_json(spec: MappingSpec) -> dict[str, Any]:
    """The spec as plain JSON values (stores, exports and reports keep it so)."""
    data = dataclasses.asdict(spec)
    data["sensors"] = [[n, k] for n, k in spec.sensors.terms]
    data["extras"] = {}
    if spec.is_nd:
        data["signals"] = [[[n, k] for n, k in signal.terms] for signal in spec.signals]
    else:  # a 1-D mapping's JSON as before n-D mappings existed
        for key in ("dimensions", "signals", "snrs", "ranges", "initial_slopes"):
            del data[key]
    return data


def spec_from_json(data: Mapping[str, Any]) -> MappingSpec:
    """The inverse of :func:`spec_to_json`; keys a newer rplang added are ignored."""
    fields = dict(data)
    fields["sensors"] = LinearCombination(tuple((str(n), float(k)) for n, k in fields["sensors"]))
    fields["range"] = tuple(fields["range"])
    fields["initial_table"] = tuple(tuple(p) for p in fields.get("initial_table", ()))
    fields["dimensions"] = tuple(tuple(d) for d in fields.get("dimensions", ()))
    fields["signals"] = tuple(
        LinearCombination(tuple((str(n), float(k)) for n, k in signal)) for signal in fields.get("signals", ())
    )
    fields["snrs"] = tuple(fields.get("snrs", ()))
    fields["ranges"] = tuple(tuple(r) for r in fields.get("ranges", ()))
    fields["initial_slopes"] = tuple(fields.get("initial_slopes", ()))
    known = {f.name for f in dataclasses.fields(MappingSpec)}
    return MappingSpec(**{k: v for k, v in fields.items() if k in known})
