"""Key paths: what a sweep point changes, named as in the cell file and the program.

Three kinds, by the first part of the path:

* ``mapping.NAME.ROW`` — a row of a mapping, as the program would write it
  (``mapping.Distance.ESTIMATOR = "linear"``, ``mapping.*.FORGET = 0.97``);
  validated by the same schema (:mod:`rplang.engine.spec`).
* ``run.calibration`` — ``"learn"`` (the default), ``"frozen"`` (f_est stays
  the initial estimate, nothing is added to S: *no learning*) or ``"oracle"``
  (f_est is this run's true change function, sampled noise-free, frozen).
* anything else — a key of the simulator's cell file, in the file's own
  units (``sensors.Sensor1.noise`` in volts, ``cell.units``); validated by
  the cell file's own validator, so a point's cell is exactly the cell file
  with that key written into it.

A part may be ``*`` (every table there: every mapping, every sensor) or
``{A,B}`` (these). A key that names nothing — no such sensor, mapping or
row, or a key the cell file does not know — is refused before anything
runs (:class:`KeyPathError`), and so is a wrong cell value given with
``--set`` (:mod:`rplang.sweep.planning`); one in a grid file is a bad
point, found when its runs start, recorded, and the sweep goes on.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rplang.engine.spec import ROWS, MappingSpec, SpecError, Symbol, Value, replace_rows, validate_row

CALIBRATION_MODES = ("learn", "frozen", "oracle")
#: Rows that say what the task measures, not how it learns: a sweep does not change them.
FIXED_ROWS = ("POSITION", "DIMENSION", "SENSORS", "MODIFIES")
#: A value that stands for the run's own seed (``cell.units = "seed"``: every seed its own sensor units).
SEED = "seed"


class KeyPathError(ValueError):
    """A key path names nothing in the cell or the program, or a point's value for it is wrong: ``key`` is
    then the concrete path it wrote (``mapping.Distance.ESTIMATOR``), where its message points."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


@dataclass(frozen=True)
class Key:
    """A resolved key path: ``text`` as written, ``kind`` cell/mapping/run, and the concrete paths it sets."""

    text: str
    kind: str
    targets: tuple[tuple[str, ...], ...]

    @property
    def paths(self) -> tuple[str, ...]:
        """Each target as a key path names it: ``sensors.Sensor1.noise``, ``mapping.Distance.FORGET``."""
        return tuple(".".join(t) if self.kind == "cell" else f"{self.kind}.{'.'.join(t)}" for t in self.targets)


def resolve(text: str, cell: Mapping[str, Any] | None, mappings: Mapping[str, MappingSpec]) -> Key:
    """Resolve ``text`` against the cell's tables (None: the backend has no cell file) and the program's mappings."""
    parts = tuple(text.split("."))
    if not text or any(not p for p in parts):
        raise KeyPathError("expected a dotted key path such as sensors.Sensor1.noise or mapping.Distance.ESTIMATOR")
    if parts[0] == "run":
        if parts[1:] != ("calibration",):
            raise KeyPathError("the only run key is run.calibration (learn, frozen or oracle)")
        return Key(text, "run", (("calibration",),))
    if parts[0] == "mapping":
        return Key(text, "mapping", _mapping_targets(parts[1:], mappings))
    if cell is None:
        raise KeyPathError("the backend has no cell file to change (cell keys need the simulator)")
    return Key(text, "cell", _cell_targets(parts, cell))


def _choices(part: str, names: Sequence[str], what: str) -> list[str]:
    """The names one path part stands for: ``*``, ``{A,B}`` or one name, each of which must exist."""
    if part == "*":
        return list(names)
    chosen = [p.strip() for p in part[1:-1].split(",")] if part.startswith("{") and part.endswith("}") else [part]
    for name in chosen:
        if name not in names:
            raise KeyPathError(f"no {what} '{name}' (there are: {', '.join(names) or 'none'})")
    return chosen


def _mapping_targets(parts: tuple[str, ...], mappings: Mapping[str, MappingSpec]) -> tuple[tuple[str, ...], ...]:
    if len(parts) != 2:
        raise KeyPathError("expected mapping.NAME.ROW, e.g. mapping.Distance.ESTIMATOR")
    names, row = _choices(parts[0], list(mappings), "mapping"), parts[1].upper()
    if row not in ROWS:
        raise KeyPathError(f"no mapping row '{parts[1]}' (rows: {', '.join(ROWS)})")
    if row in FIXED_ROWS:
        raise KeyPathError(f"{row} says what the task measures; a sweep changes how it learns, not that")
    return tuple((name, row) for name in names)


def _cell_targets(parts: tuple[str, ...], cell: Mapping[str, Any]) -> tuple[tuple[str, ...], ...]:
    paths: list[tuple[str, ...]] = [()]
    for part in parts[:-1]:
        grown = []
        for path in paths:
            node = _node(cell, path)
            if part in node and not isinstance(node[part], dict):  # "no table named 'speed' (there are: none)"
                raise KeyPathError(f"{'.'.join((*path, part))} is a value, not a table: the key path ends there")
            tables = [k for k, v in node.items() if isinstance(v, dict)]
            if not path and "cell" not in tables:
                tables.append("cell")  # [cell] may be left out of a file, but its keys (units) can be set
            where = ".".join(path) or "the cell file"
            grown += [(*path, name) for name in _choices(part, tables, f"table in {where} named")]
        paths = grown
    leaf = parts[-1]
    if leaf == "*" or leaf.startswith("{"):
        raise KeyPathError("the last part of a cell key names one key")
    for path in paths:
        value = _node(cell, path).get(leaf)
        if isinstance(value, dict) and not _is_choice(value):
            raise KeyPathError(f"{'.'.join((*path, leaf))} is a table: name one of its keys")
    return tuple((*path, leaf) for path in paths)


def _node(cell: Mapping[str, Any], path: tuple[str, ...]) -> Mapping[str, Any]:
    node: Any = cell
    for part in path:
        node = node.get(part, {})
    return node  # type: ignore[no-any-return]


def _is_choice(value: Mapping[str, Any]) -> bool:
    """A one-key table that is a value, not a table of keys ({uniform = [a, b]}, {table = [...]})."""
    return len(value) == 1 and next(iter(value)) in ("uniform", "normal", "gp2d12", "linear", "table")


def cell_variant(cell: Mapping[str, Any], settings: Sequence[tuple[Key, object]]) -> dict[str, Any]:
    """The cell's tables with every cell key of ``settings`` written in (the base is not changed)."""
    data: dict[str, Any] = copy.deepcopy(dict(cell))
    for key, value in settings:
        if key.kind != "cell":
            continue
        for target in key.targets:
            node = data
            for part in target[:-1]:
                node = node.setdefault(part, {})
            node[target[-1]] = value
    return data


def mapping_variant(
    mappings: Mapping[str, MappingSpec], settings: Sequence[tuple[Key, object]]
) -> dict[str, MappingSpec]:
    """The program's mappings with every mapping row of ``settings`` written over them, validated as rows.

    The rows that stand are validated by :func:`replace_rows`; a value a later setting writes over (``mapping.*``
    and one mapping's row both set) is validated as it is overwritten: a wrong one is refused all the same.
    """
    rows: dict[str, dict[str, list[Value]]] = {}
    for key, value in settings:
        if key.kind == "mapping":
            for name, row in key.targets:
                written = rows.setdefault(name, {})
                try:
                    if row in written:
                        validate_row(row, written[row])
                    written[row] = row_values(row, value)
                except SpecError as error:
                    raise _row_error(name, row, error) from None
    variant = dict(mappings)
    for name, written in rows.items():
        try:
            variant[name] = replace_rows(mappings[name], written)
        except SpecError as error:  # a wrong value is known by its row; a rule between rows by its mapping
            if error.row is not None:
                raise _row_error(name, error.row, error) from None
            raise KeyPathError(f"mapping {name}: {error.message}") from None
    return variant


def _row_error(name: str, row: str, error: SpecError) -> KeyPathError:
    return KeyPathError(f"mapping.{name}.{row}: {error.message}", f"mapping.{name}.{row}")


def row_values(row: str, value: object) -> list[Value]:
    """A TOML value as the neutral values a program's row hands over (a name is a Symbol); another kind of value (a
    table) is a SpecError, refused with its row as a wrong value is."""
    if isinstance(value, dict) and row == "INITIAL" and len(value) == 1:
        how, given = next(iter(value.items()))
        if how == "table" and isinstance(given, list):
            given = [tuple(p) if isinstance(p, list) else p for p in given]
        return [Symbol(str(how).upper()), given]
    if isinstance(value, str):
        return [Symbol(value)]
    if isinstance(value, bool | int | float | list):
        return [float(value) if isinstance(value, int) and not isinstance(value, bool) else value]
    raise SpecError(f"a sweep cannot write {type(value).__name__} values")  # a wrong value, known by its row


def calibration_mode(settings: Sequence[tuple[Key, object]]) -> str:
    """run.calibration of a point (default "learn"), checked."""
    mode = "learn"
    for key, value in settings:
        if key.kind == "run":
            mode = str(value)
    if mode not in CALIBRATION_MODES:
        expected = f"expected one of {', '.join(CALIBRATION_MODES)}, got {mode!r}"
        raise KeyPathError(f"run.calibration: {expected}", "run.calibration")
    return mode


def with_seed(settings: Sequence[tuple[Key, object]], seed: int) -> list[tuple[Key, object]]:
    """``settings`` with every value "seed" replaced by the run's seed."""
    return [(key, seed if value == SEED else value) for key, value in settings]
