"""Before anything runs: the program loaded, every key resolved, the runs listed.

:func:`plan` reads and checks the program once (with the files it imports,
whose texts the job carries to the workers; through the one chooser of
backend and cell, :func:`rplang.backends.for_program`), reads the cell file's
tables if the backend is the simulator, resolves every key path against
them and the program's mappings — a key that names nothing is an error here,
naming the key (exit 64 for ``--set``, 65 for a grid file, at its line
and column), as is a wrong cell value of ``--set`` (each value is validated
with the cell file) and a key that sets what another key of the same point
sets (``mapping.*.FORGET`` and ``mapping.Distance.FORGET``) — and lists the runs: every point with every seed, and
where each of its settings is written in the grid file, so that a bad
point's message can point there (a worker on another machine has no grid
file to look in).
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

from rplang.errors import RpError, Span
from rplang.sweep.grid import Origin, Point, Source, Sweep
from rplang.sweep.keys import Key, KeyPathError, resolve
from rplang.sweep.runs import Job, RunSpec

if TYPE_CHECKING:
    from rplang.backends.tomlplaces import Places
    from rplang.engine.spec import MappingSpec


@dataclass(frozen=True)
class Plan:
    """A sweep made ready: the shared job, its points and every run."""

    sweep: Sweep
    job: Job
    points: tuple[Point, ...]
    seeds: tuple[int, ...]
    runs: tuple[RunSpec, ...]


def plan(sweep: Sweep) -> Plan:
    """Load, resolve and list; raises :class:`~rplang.errors.RpError` with the key at fault."""
    from rplang import backends
    from rplang.api import load_source, read_source
    from rplang.backends.sim import SimBackend
    from rplang.backends.sim.cell import read_cell_data

    source = read_source(sweep.program)
    backend = backends.for_program(sweep.program, sweep.backend, cell=sweep.cell)
    imported: dict[str, str] = {}  # every file the program imports, as read now: the job carries them

    def read(path: str) -> str:
        imported[path] = read_source(path)
        return imported[path]

    loaded = load_source(source, sweep.program, backend=backend, entry=sweep.entry, read=read)
    cell_file = backend.cell.file if isinstance(backend, SimBackend) else None
    cell = read_cell_data(cell_file) if cell_file is not None else None
    resolved: dict[str, Key] = {}
    for key, origin, probes in _keys(sweep):
        try:
            resolved[key] = resolve(key, cell, loaded.program.mappings)
            if cell is not None and cell_file is not None and resolved[key].kind == "cell":
                _known(resolved[key], probes, cell, cell_file, values=origin.file is None)
            elif origin.file is None:  # --set's mapping rows and run.calibration: each value alone, now
                _rows_known(resolved[key], probes, loaded.program.mappings)
        except KeyPathError as error:
            raise origin.error(key, str(error).removeprefix(f"{key}: "), at="key") from None
    _apart(sweep, resolved)
    job = Job(sweep.program, source, sweep.executions, sweep.entry, sweep.backend, cell_file, cell,
              sweep.max_steps, sweep.block, tuple(imported.items()))  # fmt: skip
    points = tuple(sweep.points())
    _distinct(points, sweep)
    seeds = sweep.run_seeds()
    written = _Written()
    runs = tuple(
        RunSpec(p.index, r, seed, tuple((resolved[k], v) for k, v in p.settings), spans)
        for p in points
        for spans in [written.spans(p)]
        for r, seed in enumerate(seeds)
    )
    return Plan(sweep, job, points, seeds, runs)


def _apart(sweep: Sweep, resolved: Mapping[str, Key]) -> None:
    """Two keys of one point that set one thing (``motion.speed`` twice; ``mapping.*.FORGET`` and
    ``mapping.Distance.FORGET``) are refused (:func:`_twice`): the point would run on one value and be labelled
    with both. Keys are told apart by their place among the grid's, the sample's and a configuration's keys, so
    one key written twice is caught as two that overlap are. Two configurations may (they are never one point)."""
    shared = [(a.key, a.origin) for a in sweep.grid]
    shared += [(key, sweep.sample.origin) for key in sweep.sample.keys] if sweep.sample is not None else []
    configured = [[(key, sweep.configuration(name)) for key in keys] for name, keys in sweep.configurations.items()]
    for keys in [shared + own for own in configured] or [shared]:
        setter: dict[tuple[str, tuple[str, ...]], int] = {}
        for at, (key, _) in enumerate(keys):
            for target in resolved[key].targets:
                first = setter.setdefault((resolved[key].kind, target), at)
                if first != at:
                    raise _twice(keys[first], keys[at], resolved)


def _twice(earlier: tuple[str, Origin], later: tuple[str, Origin], resolved: Mapping[str, Key]) -> RpError:
    """The error about two keys that set one thing: at the later, or at the ``--set`` one if the other is the grid
    file's (``--set`` keys come after the file's grid keys, but a mistake of the command line is its own, exit
    64); it names the other key, where it is written, what both set and what to write instead."""
    (refused, at), (other, where) = (earlier, later) if earlier[1].file is None and later[1].file else (later, earlier)
    mine, theirs = (dict.fromkeys(resolved[k].paths) for k in (refused, other))  # ordered sets
    both = [t for t in theirs if t in mine]
    others = [t for t in {**theirs, **mine} if t not in both]
    span = where.span(other, at="key")
    place = f"line {span.line}" if span else where.table
    if at.file is None:  # the refused key is --set's: the other's line is in the grid file
        place = f"{where.file}, {place}"
    named = f"--set {other}" if where.file is None else f"{other} ({place})"
    what = "it" if len(theirs) == 1 else ", ".join(both)
    advice = f"set the others by name ({', '.join(others)})" if others else "keep one of them"
    return at.error(refused, f"set twice: {named} sets {what} too; {advice}", at="key")


def _distinct(points: tuple[Point, ...], sweep: Sweep) -> None:
    """Two points with one label would be one in the results (a run is known by its label and seed): a sample
    that draws the same values twice is refused (a grid's list, a value given twice, was refused when read)."""
    seen: dict[str, int] = {}
    for point in points:
        label = json.dumps(point.label(), sort_keys=True)
        if label in seen:
            origin = sweep.sample.origin if sweep.sample is not None else Origin()
            raise origin.error("points", f"points {seen[label]} and {point.index} drew the same values, and would "
                               "be one point: draw fewer points, or from more values")  # fmt: skip
        seen[label] = point.index


class _Written:
    """Where each setting of a point is written in its grid file: one scan of each file, one look per value."""

    def __init__(self) -> None:
        self.seen: dict[Source, Span | None] = {}
        self.scanned: dict[str, Places | None] = {}

    def spans(self, point: Point) -> tuple[Span | None, ...]:
        return tuple(self.span(source) for source in point.sources)

    def span(self, source: Source) -> Span | None:
        origin, key, index = source
        if origin.file is None:
            return None
        if source not in self.seen:
            from rplang.backends.tomlplaces import places

            if origin.file not in self.scanned:
                self.scanned[origin.file] = places(origin.file)
            scanned = self.scanned[origin.file]
            self.seen[source] = origin.span(key, index, scanned=scanned) if scanned is not None else None
        return self.seen[source]


def _keys(sweep: Sweep) -> Iterator[tuple[str, Origin, tuple[object, ...]]]:
    """Every key of the sweep, where it was written, and the values to try it with (all of --set's)."""
    for axis in sweep.grid:
        yield axis.key, axis.origin, axis.values if axis.origin.file is None else axis.values[:1]
    if sweep.sample is not None:
        for key, how in sweep.sample.keys.items():
            probe = how[0] if isinstance(how, list) else next(iter(how.values()))[0]  # type: ignore[attr-defined]
            yield key, sweep.sample.origin, (probe,)
    for name, settings in sweep.configurations.items():
        for key, value in settings.items():
            yield key, sweep.configuration(name), (value,)


def _rows_known(key: Key, probes: tuple[object, ...], mappings: Mapping[str, MappingSpec]) -> None:
    """A value of --set that a mapping row (or run.calibration) cannot take is refused before anything runs, as
    a wrong cell value is; a rule between rows (FORGET with linear) is judged per point, with the other axes."""
    from rplang.sweep.keys import calibration_mode, mapping_variant

    for probe in probes:
        try:
            if key.kind == "run":
                calibration_mode([(key, probe)])
            else:
                mapping_variant(mappings, [(key, probe)])
        except KeyPathError as error:
            if error.key is not None:  # the value itself, not its company
                raise


def _known(key: Key, probes: tuple[object, ...], cell: dict[str, object], file: str, *, values: bool) -> None:
    """A cell key the cell file's schema does not know is refused now; so is a wrong value if ``values`` (the
    command line's: one mistake there would spoil every run), else only when its point runs (a grid file's)."""
    from rplang.backends.sim.cell import cell_from_data
    from rplang.backends.tomlfile import FileKeyError, UnknownKeyError
    from rplang.sweep.keys import SEED, cell_variant

    written = [".".join(target) for target in key.targets]
    for probe in probes:
        try:
            cell_from_data(cell_variant(cell, [(key, 0 if probe == SEED else probe)]), file, unplaced=written)
        except FileKeyError as error:
            if values or isinstance(error, UnknownKeyError):  # the key path is said once, by the caller
                raise KeyPathError(error.detail if error.key == key.text else f"{error.key}: {error.detail}") from None
        except RpError as error:
            if values:
                raise KeyPathError(error.message) from None
