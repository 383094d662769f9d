"""A sweep's definition: the seeds, the grid, a random sample, named configurations — and its points.

A grid file (``--grid SWEEP.toml``)::

    executions = 100          # per run
    seeds = 20                # 20 seeds derived from `seed` by numpy's SeedSequence, or a list: [1, 2, 3], "1..20"
    seed = 0                  # the root of the derived seeds
    block = 10                # optional: per-block hit rates (a learning curve) in every result

    [grid]                    # every combination of these values
    "sensors.{Sensor1,Sensor2}.noise" = [0.010, 0.020]
    mapping.Distance.ESTIMATOR = ["linear", "isotonic"]
    cell.units = "0..19"      # "a..b": the whole numbers a to b

    [sample]                  # and/or: `points` random points (drawn from `seed`)
    points = 50
    "sensors.Sensor1.noise" = { uniform = [0.005, 0.02] }   # or log_uniform, integers, or a list to choose from

    [configurations.paper]    # named sets of keys: one more axis, "configuration"
    "mapping.*.ESTIMATOR" = "linear"   # a key with * or {...} is quoted in TOML
    [configurations.default]

The points are configurations × grid × sample points; every point runs
with every seed, so all configurations meet the same seeds (the same rods,
the same noise). A run's seed is a plain integer: ``rp run --seed S`` with
the point's keys reproduces it.

Every key remembers its :class:`Origin` — ``--set``, or the table of a grid file — and every point where
each of its settings was written, so that a mistake found later (a key that names nothing, when the sweep
is planned; a wrong value, when its point runs) points at the grid file's line and column as a cell
file's mistakes do (:mod:`rplang.backends.tomlplaces` finds them, only when a message is made or a point
may need one).
"""

from __future__ import annotations

import datetime
import itertools
import json
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from rplang.backends.tomlfile import GRID_KEYS, other_file, parse_toml, read_text, show_value
from rplang.errors import ConfigError, RpError, Span, UsageError

if TYPE_CHECKING:
    from rplang.backends.tomlplaces import Places
_RANGE = re.compile(r"^(-?\d+)\.\.(-?\d+)$")
DISTRIBUTIONS = ("uniform", "log_uniform", "integers")


class Fail(Protocol):
    """Makes the error about ``key`` of a grid file's table or of --set; ``index``: an entry of its list."""

    def __call__(self, key: str, message: str, *, index: int | None = None, at: str = "value") -> RpError: ...


@dataclass(frozen=True)
class Origin:
    """Where keys were written: ``--set`` (or code), or the table ``table`` of the grid file ``file``."""

    file: str | None = None
    table: str = "--set"

    def path(self, key: str) -> str:
        """``key``'s path in the grid file, as flattened tables name it: ``grid.sensors.Sensor1.noise``."""
        return ".".join(part for part in (self.table, key) if part)

    def within(self, name: str) -> Origin:
        """The origin of the keys of the table ``name`` within this one (a configuration's)."""
        return replace(self, table=self.path(name))

    def span(self, key: str, index: int | None = None, at: str = "value", scanned: Places | None = None) -> Span | None:
        """Where ``key`` (its ``index``-th value, if a list) is written in the grid file, else the header of the
        table it is missing from; None for --set (or a file that cannot be read)."""
        if self.file is None:
            return None
        from rplang.backends.tomlplaces import places

        found = scanned if scanned is not None else places(self.file)
        if found is None:
            return None
        return found.where(self.path(key), index, at) or (found.where(self.table) if self.table else None)

    def error(self, key: str, message: str, *, index: int | None = None, at: str = "value") -> RpError:
        """The error about ``key``: a grid file's at its line and column (else naming the file), --set's exit 64."""
        if self.file is None:
            return UsageError(f"{self.table}: {key}: {message}")
        span, shown = self.span(key, index, at), self.path(key)
        return ConfigError(f"{shown}: {message}", span) if span else ConfigError(f"{self.file}: {shown}: {message}")


SET = Origin()


@dataclass(frozen=True)
class Axis:
    """One key of the grid and its values; ``origin`` says where it was written (for messages)."""

    key: str
    values: tuple[object, ...]
    origin: Origin = SET


@dataclass(frozen=True)
class Sample:
    """``points`` random points; per key a distribution ({uniform = [a, b]} ...) or a list to choose from."""

    points: int
    keys: Mapping[str, object]
    origin: Origin = Origin(None, "sample")


#: Where one setting of a point was written: the origin of its key, the key, and the entry of its list.
Source = tuple[Origin, str, int | None]


@dataclass(frozen=True)
class Point:
    """One point: its configuration (or None), the axis values, every key it sets and where each is written."""

    index: int
    configuration: str | None
    values: tuple[tuple[str, object], ...]
    settings: tuple[tuple[str, object], ...]
    sources: tuple[Source, ...] = ()

    def label(self) -> dict[str, object]:
        """What names the point in results: its configuration and axis values."""
        named: dict[str, object] = {"configuration": self.configuration} if self.configuration is not None else {}
        return {**named, **dict(self.values)}


@dataclass(frozen=True)
class Sweep:
    """A study: ``program`` run ``executions`` times per (seed, point)."""

    program: str
    executions: int = 100
    seeds: int | tuple[int, ...] = 20
    seed: int = 0
    grid: tuple[Axis, ...] = ()
    sample: Sample | None = None
    configurations: Mapping[str, Mapping[str, object]] = field(default_factory=dict)
    cell: str | None = None
    backend: str | None = None
    entry: str | None = None
    max_steps: int | None = None
    block: int | None = None
    origin: Origin = SET  # where the configurations were written (their table: configurations)

    def run_seeds(self) -> tuple[int, ...]:
        """The runs' seeds: the given list, or derived from ``seed`` by SeedSequence (31 bits: any key takes them)."""
        if not isinstance(self.seeds, int):
            return self.seeds
        import numpy as np

        children = np.random.SeedSequence(self.seed).spawn(self.seeds)
        return tuple(int(c.generate_state(1, np.uint32)[0]) >> 1 for c in children)

    def axes(self) -> list[tuple[str, tuple[object, ...]]]:
        """Every axis of the points, in order: configuration, the grid's keys, the sample's keys."""
        axes: list[tuple[str, tuple[object, ...]]] = []
        if self.configurations:
            axes.append(("configuration", tuple(self.configurations)))
        axes += [(a.key, a.values) for a in self.grid]
        if self.sample is not None:
            axes += [(key, ()) for key in self.sample.keys]
        return axes

    def configuration(self, name: str) -> Origin:
        """Where the keys of configuration ``name`` were written."""
        return self.origin.within(name) if self.origin.file else self.origin

    def points(self) -> list[Point]:
        """configurations × grid × sample points, numbered from 0."""
        configs: list[tuple[str | None, Mapping[str, object]]] = list(self.configurations.items()) or [(None, {})]
        drawn = _draw(self.sample, self.seed) if self.sample is not None else [()]
        sample = self.sample.origin if self.sample is not None else SET
        points = []
        picks = itertools.product(*(range(len(a.values)) for a in self.grid))
        for index, ((name, settings), picked, sampled) in enumerate(itertools.product(configs, picks, drawn)):
            axis_values = (*((a.key, a.values[i]) for a, i in zip(self.grid, picked, strict=True)), *sampled)
            sources: list[Source] = [(self.configuration(name), key, None) for key in settings] if name else []
            sources += [(a.origin, a.key, i) for a, i in zip(self.grid, picked, strict=True)]
            sources += [(sample, key, None) for key, _ in sampled]
            points.append(Point(index, name, axis_values, (*settings.items(), *axis_values), tuple(sources)))
        return points


def _draw(sample: Sample, seed: int) -> list[tuple[tuple[str, object], ...]]:
    import numpy as np

    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2**31,)))  # apart from the runs' seeds
    points = []
    for _ in range(sample.points):
        values = []
        for key, how in sample.keys.items():
            if isinstance(how, list):
                values.append((key, how[int(rng.integers(len(how)))]))
                continue
            assert isinstance(how, dict)
            ((kind, (low, high)),) = how.items()
            if kind == "uniform":
                values.append((key, float(rng.uniform(low, high))))
            elif kind == "log_uniform":
                values.append((key, float(math.exp(rng.uniform(math.log(low), math.log(high))))))
            else:
                values.append((key, int(rng.integers(low, high, endpoint=True))))
        points.append(tuple(values))
    return points


# ---- reading a grid file and the command line's --set -------------------------------------------


def load_grid(path: str | Path, program: str, **options: Any) -> Sweep:
    """A :class:`Sweep` of ``program`` from a grid file; ``options`` (Sweep fields) override the file's."""
    file = str(path)
    return sweep_from_table(parse_toml(read_text(path, "grid"), file), file, program, **options)


def sweep_from_table(data: Mapping[str, Any], file: str, program: str, **options: Any) -> Sweep:
    """A :class:`Sweep` from a grid file's tables; every mistake a ConfigError naming the file and key, at the
    line and column where the file writes it."""
    top, grids, samples, configs = (Origin(file, table) for table in ("", "grid", "sample", "configurations"))
    for key in data:
        if key not in GRID_KEYS:
            raise top.error(key, f"unknown key (known: {', '.join(GRID_KEYS)}){other_file(key)}", at="key")
    grid = data.get("grid", {})
    sample = data.get("sample")
    configurations = data.get("configurations", {})
    for name, node in (("grid", grid), ("configurations", configurations), ("sample", sample or {})):
        if not isinstance(node, dict):
            raise top.error(name, "expected a table")
    fields: dict[str, Any] = {
        "executions": _whole(data.get("executions", 100), "executions", top.error),
        "seeds": _seeds(data.get("seeds", 20), top.error),
        "seed": _whole(data.get("seed", 0), "seed", top.error, low=0),
        "block": _whole(data["block"], "block", top.error) if "block" in data else None,
        "grid": tuple(Axis(k, axis_values(v, k, grids.error), grids) for k, v in flatten(grid).items()),
        "sample": _sample(sample, samples) if sample is not None else None,
        "configurations": {n: _configuration(n, c, configs) for n, c in configurations.items()},
        "origin": configs,
    }
    fields.update({k: v for k, v in options.items() if v is not None})
    return Sweep(program, **fields)


def parse_set(text: str) -> Axis:
    """``--set KEY=VALUES``: a TOML value (``[0.01, 0.02]``, ``"0..19"``) or comma-separated values."""
    key, sep, given = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise UsageError(f"--set {text}: expected KEY=VALUES, e.g. --set sensors.Sensor1.noise=0.01,0.02")
    return Axis(key, parse_values(given, key, SET.error), SET)


def parse_values(given: str, key: str, fail: Fail) -> tuple[object, ...]:
    """The values of a command line's ``KEY=VALUES`` (``--set``, ``--seeds``): a TOML value or comma-separated."""
    try:
        value: object = tomllib.loads(f"v = {given}")["v"]
    except tomllib.TOMLDecodeError:
        items = [_scalar(item.strip()) for item in given.split(",")]
        value = items if len(items) > 1 else items[0]
    return axis_values(value, key, fail)


def _scalar(text: str) -> object:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word: a name such as linear


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, object]:
    """Dotted keys from nested tables: ``sensors.Sensor1.noise = [...]`` written either way is one key."""
    flat: dict[str, object] = {}
    for key, value in table.items():
        path = f"{prefix}.{key}" if prefix else key
        if isinstance(value, dict) and not _is_leaf(value):
            flat.update(flatten(value, path))
        else:
            flat[path] = value
    return flat


def _is_leaf(value: Mapping[str, Any]) -> bool:
    """A table that is a value: a distribution of [sample], a mapping's INITIAL, or a cell's choice."""
    names = (*DISTRIBUTIONS, "slope", "table", "uniform", "normal", "linear", "gp2d12")
    return len(value) == 1 and next(iter(value)) in names


def axis_values(value: object, where: str, fail: Fail) -> tuple[object, ...]:
    """A grid key's values: a list, "a..b" (whole numbers a to b), or one value.

    A value given twice is refused: its two points would be one (the same label, the same runs). So is a TOML
    date or time, which no key takes (and a point's label could not be written to the results).
    """
    if isinstance(value, str) and (match := _RANGE.match(value)):
        low, high = int(match.group(1)), int(match.group(2))
        if high < low:
            raise fail(where, f'expected "low..high" with low <= high, got "{value}"')
        return tuple(range(low, high + 1))
    if isinstance(value, list):
        if not value:
            raise fail(where, "expected at least one value")
        seen: dict[str, int] = {}
        for index, item in enumerate(value):
            _timeless(item, where, fail, index)
            shown = json.dumps(item, sort_keys=True)  # as the results label it
            if shown in seen:
                twice = f"{show_value(item)} is given twice (values {seen[shown] + 1} and {index + 1})"
                raise fail(where, twice, index=index)
            seen[shown] = index
        return tuple(value)
    _timeless(value, where, fail)
    return (value,)


def _timeless(value: object, where: str, fail: Fail, index: int | None = None) -> None:
    """Refuses a TOML date or time in ``value`` (or in its lists and tables), pointing at it: at the entry of the
    key's list (``index``, the grid's value that holds it, else the entry of the value's own list) and at the key
    of its inline table (``{uniform = [...]}``: ``where.uniform``)."""
    if isinstance(value, datetime.date | datetime.time):
        raise fail(where, "a date or time is not a value a key takes", index=index)
    if isinstance(value, dict):
        for name, item in value.items():
            _timeless(item, where if index is not None else f"{where}.{name}", fail, index)
    elif isinstance(value, list):
        for entry, item in enumerate(value):
            _timeless(item, where, fail, entry if index is None else index)


def _whole(value: object, key: str, fail: Fail, low: int = 1) -> int:
    if value is None:
        raise fail(key, f"missing (a whole number of at least {low})")
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise fail(key, f"expected a whole number of at least {low}, got {value!r}")
    return value


def _seeds(value: object, fail: Fail) -> int | tuple[int, ...]:
    if isinstance(value, str | list):  # a list is checked for a seed given twice, as a grid key's values
        value = list(axis_values(value, "seeds", fail))
    if isinstance(value, list):
        if not value or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in value):
            raise fail("seeds", "expected a number of seeds or a list of whole numbers of at least 0")
        return tuple(value)
    return _whole(value, "seeds", fail)


def _sample(node: Mapping[str, Any], origin: Origin) -> Sample:
    keys = flatten({k: v for k, v in node.items() if k != "points"})
    if not keys:  # its points would all be one
        raise origin.error("", 'no key to draw: add one, e.g. "sensors.Sensor1.noise" = { uniform = [0.005, 0.02] }')
    for key, how in keys.items():
        _timeless(how, key, origin.error)
        ok: Any = isinstance(how, list) and how
        if isinstance(how, dict):
            ((kind, bounds),) = how.items()
            ok = kind in DISTRIBUTIONS and isinstance(bounds, list) and len(bounds) == 2
            ok = ok and all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
            ok = ok and bounds[0] < bounds[1] and (kind != "log_uniform" or bounds[0] > 0)
            ok = ok and (kind != "integers" or all(isinstance(b, int) for b in bounds))
        if not ok:
            raise origin.error(key, "expected {uniform|log_uniform|integers = [low, high]} or a list of values")
    return Sample(_whole(node.get("points"), "points", origin.error), keys, origin)


def _configuration(name: str, node: object, origin: Origin) -> Mapping[str, object]:
    """A configuration's keys; a date or time among their values is refused here, as a grid key's is."""
    if not isinstance(node, dict):
        raise origin.error(name, "expected a table of keys")
    keys = flatten(node)
    for key, value in keys.items():
        _timeless(value, key, origin.within(name).error)
    return keys


def override(sweep: Sweep, axes: Sequence[Axis]) -> Sweep:
    """``--set`` axes replace the grid file's for the same key, and add the others."""
    given = {a.key for a in axes}
    return replace(sweep, grid=(*(a for a in sweep.grid if a.key not in given), *axes))
