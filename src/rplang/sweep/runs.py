"""One run of a sweep, where it executes (this process, a pool worker, a Dask worker).

A run is (seed, point): the program's N executions on the point's cell
variant and mapping rows, from a fresh calibration, through a
:class:`~rplang.session.Session`. Nothing else enters it, so the same
(seed, point) gives the same result bit for bit on any worker.

A :class:`Job` carries what every run of a sweep shares — the program's
text, the texts of the files it imports and the cell's tables, not their
paths, so a Dask worker on another machine needs rplang but not the files.
A worker checks the program once per cell variant it meets (the checked
program is cached per process, keyed on every one of those texts, so a
library changed between two sweeps is checked again).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import TYPE_CHECKING, Any

from rplang.backends.tomlfile import FileKeyError
from rplang.errors import ConfigError, RpError, Span, UsageError
from rplang.sweep.keys import Key, KeyPathError, calibration_mode, cell_variant, mapping_variant, with_seed

if TYPE_CHECKING:
    from rplang.api import Loaded
    from rplang.backends.base import Backend
    from rplang.engine.calibration import Calibration
    from rplang.engine.spec import MappingSpec
    from rplang.geometry import Pose
    from rplang.report import ExecutionRecord, Report


@dataclass(frozen=True)
class Job:
    """What every run of one sweep shares."""

    file: str  # the program's path, for messages and for a backend without cell keys
    source: str  # the program's text
    executions: int
    entry: str | None = None
    backend: str | None = None
    cell_file: str | None = None  # the cell file the tables came from (messages name it)
    cell: Mapping[str, Any] | None = None  # its tables (None: no cell file, no cell keys)
    max_steps: int | None = None
    block: int | None = None  # executions per block of the learning curve (None: no curve)
    imports: tuple[tuple[str, str], ...] = ()  # (path, text) of every file the program imports, as planned

    def fingerprint(self) -> str:
        """What makes the runs' results: the texts, the cell's tables, the settings and rplang's version, hashed.

        A results file's runs carry it, so ``--resume`` can refuse runs made from another version of the
        program, a file it imports or the cell (the runs' labels, seeds and counts alone would match).
        The paths are left out: the same files moved make the same runs.
        """
        import hashlib

        from rplang import __version__

        made = {
            "source": self.source, "imports": [text for _, text in self.imports], "cell": self.cell,
            "entry": self.entry, "backend": self.backend, "max_steps": self.max_steps, "block": self.block,
            "rplang": __version__,
        }  # fmt: skip
        text = json.dumps(made, sort_keys=True, default=str, ensure_ascii=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]

    def read(self, path: str) -> str:
        """An imported file's text, from the job: the worker's own files are not read."""
        for known, text in self.imports:
            if known == path:
                return text
        raise UsageError(f"cannot read '{path}': not among the files the sweep's plan imported")


@dataclass(frozen=True)
class RunSpec:
    """One run: which point and replicate (for the results), its seed and the point's settings."""

    point: int
    replicate: int
    seed: int
    settings: tuple[tuple[Key, object], ...] = field(default=())
    written: tuple[Span | None, ...] = ()  # where each setting is written in the grid file (None: --set, code)


def run_batch(job: Job, runs: Sequence[RunSpec]) -> list[tuple[int, int, dict[str, Any]]]:
    """Run ``runs`` one after another; each result as (point, replicate, outcome). Never raises for a run."""
    return [(run.point, run.replicate, outcome(job, run)) for run in runs]


def outcome(job: Job, run: RunSpec) -> dict[str, Any]:
    """The run's result, or its error: a bad point or a failing program is recorded, not raised.

    An error with a place (a point's wrong value, at its line of the grid file) records it as ``error_at``
    too — file, line, column, end line and end column — so that the message can be shown under that line.
    """
    try:
        return run_one(job, run)
    except RpError as error:
        at = error.span
        placed = {"error_at": [at.file, at.line, at.column, at.end_line, at.end_column]} if at is not None else {}
        return {"error": str(error), **placed}
    except RecursionError:
        return {"error": "the program is nested too deeply"}
    except (ValueError, ArithmeticError) as error:  # a bad value the validators let through, e.g. a KeyPathError
        return {"error": str(error)}
    except Exception as error:  # a bug in rp: this point is recorded as such, and the study goes on
        return {"error": f"internal error (a bug in rp, please report it): {type(error).__name__}: {error}"}


def run_one(job: Job, run: RunSpec) -> dict[str, Any]:
    """The program's executions at this (seed, point); the summary rates of its report."""
    from rplang import backends
    from rplang.interpreter import DEFAULT_MAX_STEPS
    from rplang.session import Session

    settings = with_seed(run.settings, run.seed)
    try:
        mode = calibration_mode(settings)
        cell = _cell(job, settings)
        backend = backends.for_program(job.file, job.backend, cell=cell, seed=run.seed)
        loaded = _checked(job, backend)
        program = replace(loaded.program, mappings=mapping_variant(loaded.program.mappings, settings))
    except (FileKeyError, KeyPathError) as error:
        raise _placed(error, run) from None
    curve = _Curve(job.block)
    session = Session(
        program, backend, loaded.builtins, out=_discard, keep=1, on_execution=curve.add,
        calibration=_calibration(mode, backend), max_steps=job.max_steps or DEFAULT_MAX_STEPS,
    )  # fmt: skip
    return _result(session.run(job.executions), curve)


def _placed(error: FileKeyError | KeyPathError, run: RunSpec) -> Exception:
    """``error`` about a value the point wrote, at the place of the grid file that wrote it (if it has one)."""
    key = error.key
    if not run.written:  # a RunSpec built without places (in code): nothing written in a file to point at
        return error
    if len(run.written) != len(run.settings):  # planning gives each setting its place: a bug, not a bad value
        raise RuntimeError(f"a run's {len(run.written)} places do not pair with its {len(run.settings)} settings")
    for (setting, _), span in zip(run.settings, run.written, strict=False):  # one place per setting (checked)
        paths = setting.paths
        if span is not None and key is not None and any(key == p or key.startswith((f"{p}.", f"{p}[")) for p in paths):
            detail = error.detail if isinstance(error, FileKeyError) else str(error).removeprefix(f"{key}: ")
            return ConfigError(f"{key}: {detail}", span)
    return error


def _discard(line: str) -> None:
    """PRINT in a sweep goes nowhere."""


def _cell(job: Job, settings: Sequence[tuple[Key, object]]) -> Any:
    if job.cell is None:
        return None
    from rplang.backends.sim.cell import cell_from_data

    written = [path for key, _ in settings if key.kind == "cell" for path in key.paths]
    return cell_from_data(cell_variant(job.cell, settings), job.cell_file or "<cell>", unplaced=written)


CHECKED_KEPT = 32
#: Per process: (program text, imported files' texts, what the check sees) -> the checked program.
_CHECKED: dict[tuple[str, tuple[tuple[str, str], ...], str], Loaded] = {}


def _checked(job: Job, backend: Backend) -> Loaded:
    """The program checked against this backend's sensors, actions and poses: once per process and variant."""
    from rplang.api import load_source

    seen = json.dumps([repr(sorted(backend.sensors().items())), repr(sorted(backend.actions().items())),
                       repr(sorted(backend.poses().items())), job.entry])  # fmt: skip
    key = (job.source, job.imports, seen)
    loaded = _CHECKED.get(key)
    if loaded is None:
        if len(_CHECKED) >= CHECKED_KEPT:  # a long-lived Dask worker serves sweep after sweep
            _CHECKED.clear()
        loaded = _CHECKED[key] = load_source(job.source, job.file, backend=backend, entry=job.entry, read=job.read)
    return loaded


def _calibration(mode: str, backend: Backend) -> Callable[[MappingSpec, Pose], Calibration] | None:
    """The Calibration factory of run.calibration: None (learn), frozen, or the oracle's frozen true curve."""
    if mode == "learn":
        return None
    from rplang.sweep.oracle import frozen, oracle

    return frozen if mode == "frozen" else oracle(backend)


class _Curve:
    """Per mapping, the hit rate, motions and searches per execution over each block of ``block`` executions."""

    def __init__(self, block: int | None) -> None:
        self.block = block
        # mapping -> per block [judged, hits, used, corrections, searched]
        self.tallies: dict[str, list[list[int]]] = {}

    def add(self, record: ExecutionRecord) -> None:
        if self.block is None:
            return
        index = (record.number - 1) // self.block
        for name, m in record.mappings.items():
            blocks = self.tallies.setdefault(name, [])
            while len(blocks) <= index:
                blocks.append([0, 0, 0, 0, 0])
            tally = blocks[index]
            tally[2] += 1
            tally[3] += m.corrections
            tally[4] += m.searched
            if m.hit is not None:
                tally[0] += 1
                tally[1] += m.hit

    def to_json(self) -> dict[str, dict[str, list[float | None]]]:
        return {
            name: {
                "hit_rate": [hits / judged if judged else None for judged, hits, _, _, _ in blocks],
                "corrections": [c / used if used else None for _, _, used, c, _ in blocks],
                "searches": [s / used if used else None for _, _, used, _, s in blocks],
            }
            for name, blocks in self.tallies.items()
        }


def _result(report: Report, curve: _Curve) -> dict[str, Any]:
    first, last = report.cycle_times()
    result: dict[str, Any] = {
        "error": None,
        "failed": report.failures,
        "first_failure": report.failed[0].error if report.failed else None,
        "halted": report.halted,
        "cycle_time": [first, last],
        "cycle_time_mean": report.cycle_time(),
        "moves": report.moves(),
        "mappings": {name: asdict(report.summary(name)) for name in report.tuples},
    }
    if curve.block is not None:
        result["blocks"] = curve.to_json()
    return result
