"""Before anything runs: the program loaded, every key resolved, the runs listed.

:func:`plan` reads and checks the program once (with the files it imports,
whose texts the job carries to the workers; through the one chooser of
backend and cell, :func:`rplang.backends.for_program`), reads the cell file's
tables if the backend is the simulator, resolves every key path against
them and the program's mappings — a key that names nothing is an error here,
naming the key (exit 64 for ``--set``, 65 for a grid file), as is a wrong
cell value of ``--set`` (each value is validated with the cell file) — and
lists the runs: every point with every seed.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from rplang.errors import ConfigError, RpError, UsageError
from rplang.sweep.grid import Point, Sweep, check_distinct
from rplang.sweep.keys import Key, KeyPathError, resolve
from rplang.sweep.runs import Job, RunSpec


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

    check_distinct(sweep)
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
                _known(resolved[key], probes, cell, cell_file, values=origin == "--set")
        except KeyPathError as error:
            raise (UsageError if origin == "--set" else ConfigError)(f"{origin}: {key}: {error}") from None
    job = Job(sweep.program, source, sweep.executions, sweep.entry, sweep.backend, cell_file, cell,
              sweep.max_steps, sweep.block, tuple(imported.items()))  # fmt: skip
    points = tuple(sweep.points())
    seeds = sweep.run_seeds()
    runs = tuple(
        RunSpec(p.index, r, seed, tuple((resolved[k], v) for k, v in p.settings))
        for p in points
        for r, seed in enumerate(seeds)
    )
    return Plan(sweep, job, points, seeds, runs)


def _keys(sweep: Sweep) -> Iterator[tuple[str, str, tuple[object, ...]]]:
    """Every key of the sweep, where it was written, and the values to try it with (all of --set's)."""
    for axis in sweep.grid:
        yield axis.key, axis.origin, axis.values if axis.origin == "--set" else axis.values[:1]
    if sweep.sample is not None:
        for key, how in sweep.sample.keys.items():
            probe = how[0] if isinstance(how, list) else next(iter(how.values()))[0]  # type: ignore[attr-defined]
            yield key, sweep.sample.origin, (probe,)
    for name, settings in sweep.configurations.items():
        for key, value in settings.items():
            yield key, f"{sweep.origin}.{name}", (value,)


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
