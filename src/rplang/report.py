"""What a run did: every execution, and the summary rates — defined once, here.

The rates (also in docs/report.md, which every figure of the project uses),
the paper's (Figures 8 and 9):

* **hit** — per mapping and execution, as the engine judges it: in Case 1
  the update happened at the estimate's pose (the robot did not move away
  from x_est to find the object; within the robot's repeatability, 0.1 mm);
  in Case 2 at most one corrective motion reached the reference (none
  needed counts, as in the paper's Figure 9). Executions that did not use
  the mapping (or failed before it) have no hit and do not count.
* **hit rate** — hits over the executions that have a hit value.
* **last 20** — the hit rate over the last 20 such executions.
* **rolling-20 ≥ 95 %** — the first execution n at which at least 19 of the
  20 executions up to and including n hit (None if it never happens; 20 is
  the earliest possible).
* **one-motion rate where recognised** (Case 2) — hits over the executions
  whose signal was outside the SNR at first, i.e. that needed a motion.
* **searches** (Case 1) — executions with an update that was not a hit: the
  program moved away from the estimate to find the object.
* **estimate error within tolerance** (Case 1) — NOT a hit: the share of
  executions whose update's offset lay within TOLERANCE (or the offsets the
  SNR hides) of x_est; the project's older, lenient rate, kept for comparison.
* **corrections per execution** (Case 2) — corrective motions, averaged over
  the executions that used the mapping.
* **readings per execution** — signal readings taken for the mapping (every
  one of SAMPLES; not s_ref's), averaged over the executions that used it:
  a method that reads more pays for it in cycle time.
* **cycle time** — simulated seconds from the execution's start to its end.

:data:`SCHEMA` names the JSON layout; bump it on any incompatible change.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rplang.engine.record import DataTuple, ExecutionStats
from rplang.errors import RpError

SCHEMA = "rplang.report/2"  # 2: hit is the paper's; within_tolerance_rate, readings
WINDOW = 20
TARGET = 0.95
CYCLE_TIMES = 10  # the first and last executions whose cycle times the summary averages
MAX_FAILED = 100
_REACHED = math.ceil(TARGET * WINDOW)  # hits of the last WINDOW that reach TARGET


#: One mapping in one execution: the engine's own record of it, kept as it is.
MappingRecord = ExecutionStats


def tuple_json(t: DataTuple) -> list[Any]:
    """A data tuple as the report's ``calibrations`` and the plots hold it: [x, s, execution, source]."""
    return [t.x, t.s, t.execution, t.source]


@dataclass(slots=True)
class ExecutionRecord:
    """What one execution of the entry program did."""

    number: int
    steps: int
    moves: int
    mappings: dict[str, MappingRecord]
    cycle_time: float = 0.0  # s of the backend's clock
    error: str | None = None  # "file:line:col: message" of a runtime error that ended it
    failure: RpError | None = field(default=None, repr=False, compare=False)  # that error, for display
    warnings: list[str] = field(default_factory=list)  # "file:line: …", e.g. a guarded motion's unmet UNTIL

    def to_json(self) -> dict[str, Any]:
        return {
            "number": self.number,
            "steps": self.steps,
            "moves": self.moves,
            "cycle_time": self.cycle_time,
            "error": self.error,
            "warnings": self.warnings,
            "mappings": {name: m.to_json() for name, m in self.mappings.items()},
        }


@dataclass
class MappingSummary:
    case: int
    executions: int  # with a hit value
    hit_rate: float | None
    last: float | None  # hit rate over the last WINDOW
    reached_at: int | None  # rolling-WINDOW first >= TARGET at this execution number
    recognised_rate: float | None  # Case 2: one-motion rate where a motion was needed
    corrections: float | None  # Case 2: mean motions per execution
    searches: int  # Case 1
    tuples: int
    within_tolerance_rate: float | None = None  # Case 1: update's offset within TOLERANCE of x_est (not a hit)
    readings: float | None = None  # mean sensor readings per execution that used the mapping


@dataclass(slots=True)
class _Tally:
    """One mapping's rates, kept as the executions come (so a report need not keep them all)."""

    case: int = 1
    judged: int = 0
    hits: int = 0
    recent: deque[bool] = field(default_factory=lambda: deque(maxlen=WINDOW))
    recent_hits: int = 0  # the hits among ``recent`` (kept, not summed per execution)
    reached_at: int | None = None
    recognised: int = 0
    recognised_hits: int = 0
    used: int = 0
    corrections: int = 0
    searches: int = 0
    readings: int = 0
    tolerance_judged: int = 0
    within_tolerance: int = 0

    def add(self, number: int, record: MappingRecord) -> None:
        hit, corrections, within = record.hit, record.corrections, record.within_tolerance
        self.case = record.case
        self.used += 1
        self.corrections += corrections
        self.searches += record.searches > 0  # (record.searched, without its property's call)
        self.readings += record.readings
        if within is not None:
            self.tolerance_judged += 1
            self.within_tolerance += within
        if hit is None:
            return
        self.judged += 1
        self.hits += hit
        recent = self.recent
        if len(recent) == WINDOW:
            self.recent_hits -= recent[0]  # it leaves the window
        recent.append(hit)
        self.recent_hits += hit
        if self.reached_at is None and len(recent) == WINDOW and self.recent_hits >= _REACHED:
            self.reached_at = number
        if corrections > 0:
            self.recognised += 1
            self.recognised_hits += hit


@dataclass(slots=True)
class Report:
    """The result of a run.

    ``executions`` holds every execution's record, or only the newest ``keep``
    of them (a long run's memory then stays flat); the rates are tallied as
    executions are added, so they cover the whole run either way. The first
    :data:`MAX_FAILED` failed executions are kept in ``failed``.
    """

    program: str
    entry: str
    backend: str
    seed: int | None = None
    cell: str | None = None
    executions: list[ExecutionRecord] = field(default_factory=list)
    halted: str | None = None  # "file:line" of a HALT, if one stopped the run
    interrupted: bool = False  # Ctrl-C ended the run: the report covers the executions that finished
    tuples: dict[str, int] = field(default_factory=dict)
    # Per mapping, for plots: its spec (JSON), s_ref, S as [x, s, execution, source] and the true curve (if known);
    # made on demand (it is S again, as Python objects), by `details` if given.
    details: Callable[[], dict[str, dict[str, Any]]] | None = field(default=None, repr=False)
    keep: int | None = None
    count: int = 0  # executions run
    failures: int = 0  # executions failed
    failed: list[ExecutionRecord] = field(default_factory=list)
    warnings: dict[str, int] = field(default_factory=dict)  # each warning's text -> executions that gave it
    _tallies: dict[str, _Tally] = field(default_factory=dict, repr=False)
    _first_times: list[float] = field(default_factory=list, repr=False)
    _last_times: deque[float] = field(default_factory=lambda: deque(maxlen=CYCLE_TIMES), repr=False)
    _time_total: float = field(default=0.0, repr=False)
    _moves_total: int = field(default=0, repr=False)
    _timed: int = field(default=0, repr=False)

    def add(self, record: ExecutionRecord) -> None:
        """Record one execution: tally its rates, keep it (or the newest ``keep``)."""
        self.count += 1
        self.executions.append(record)
        if self.keep is not None and len(self.executions) > 2 * self.keep:
            del self.executions[: len(self.executions) - self.keep]
        tallies = self._tallies
        for name, m in record.mappings.items():
            tally = tallies.get(name)
            if tally is None:  # (not setdefault: a _Tally made per record costs more than the tally)
                tally = tallies[name] = _Tally()
            tally.add(record.number, m)
        for warning in record.warnings:
            self.warnings[warning] = self.warnings.get(warning, 0) + 1
        if record.error is not None:
            self.failures += 1
            if len(self.failed) < MAX_FAILED:
                self.failed.append(record)
        else:
            if len(self._first_times) < CYCLE_TIMES:
                self._first_times.append(record.cycle_time)
            self._last_times.append(record.cycle_time)
            self._time_total += record.cycle_time
            self._moves_total += record.moves
            self._timed += 1

    def halt(self, where: str) -> None:
        """A HALT at ``where`` ("file:line") ended the run."""
        self.halted = where

    def finish(self, tuples: dict[str, int]) -> None:
        """The run is over: each mapping's |S| at its end."""
        self.tuples = tuples

    def calibrations(self) -> dict[str, dict[str, Any]]:
        """Each mapping's spec, s_ref, S and true curve (for plots), made now."""
        return self.details() if self.details is not None else {}

    def hit_rate(self, mapping: str) -> float | None:
        return self.summary(mapping).hit_rate

    def summary(self, mapping: str) -> MappingSummary:
        tally = self._tallies.get(mapping, _Tally())
        case = tally.case
        recognised = tally.recognised_hits / tally.recognised if tally.recognised else None
        corrections = tally.corrections / tally.used if tally.used else None
        return MappingSummary(
            case=case,
            executions=tally.judged,
            hit_rate=tally.hits / tally.judged if tally.judged else None,
            last=_mean(tally.recent),
            reached_at=tally.reached_at,
            recognised_rate=recognised if case == 2 else None,
            corrections=corrections if case == 2 else None,
            searches=tally.searches,
            tuples=self.tuples.get(mapping, 0),
            within_tolerance_rate=tally.within_tolerance / tally.tolerance_judged if tally.tolerance_judged else None,
            readings=tally.readings / tally.used if tally.used else None,
        )

    def cycle_times(self) -> tuple[float | None, float | None]:
        """Mean cycle time of the first and the last 10 executions that did not fail (s)."""
        return _mean(self._first_times), _mean(self._last_times)

    def cycle_time(self) -> float | None:
        """Mean cycle time over every execution that did not fail (s)."""
        return self._time_total / self._timed if self._timed else None

    def moves(self) -> float | None:
        """Mean robot motions per execution that did not fail."""
        return self._moves_total / self._timed if self._timed else None

    def to_json(self) -> dict[str, Any]:
        first, last = self.cycle_times()
        return {
            "schema": SCHEMA,
            "program": self.program,
            "entry": self.entry,
            "backend": self.backend,
            "seed": self.seed,
            "cell": self.cell,
            "halted": self.halted,
            "interrupted": self.interrupted,
            "summary": {
                "executions": self.count,
                "failed": self.failures,
                "cycle_time_first_10": first,
                "cycle_time_last_10": last,
                "cycle_time_mean": self.cycle_time(),
                "warnings": self.warnings,
                "mappings": {name: asdict(self.summary(name)) for name in self.tuples},
            },
            "executions": [e.to_json() for e in self.executions],
            "calibrations": self.calibrations(),
        }

    def write_json(self, path: str | Path) -> None:
        write_json(self.to_json(), path)


def write_json(data: dict[str, Any], path: str | Path) -> None:
    """A report's JSON form (``Report.to_json()``) to ``path``."""
    Path(path).write_text(dumps(data) + "\n", encoding="utf-8")


def dumps(data: dict[str, Any]) -> str:
    """A report's JSON form as text, always valid JSON: a number that is not finite is written ``null``.

    The language keeps its numbers finite, but a backend's clock or reading might not be; JSON has no
    Infinity, and a report that stops half-way is worse than one ``null``.
    """
    try:
        return json.dumps(data, indent=1, allow_nan=False)
    except ValueError:  # rare: the pass over the whole report only then
        return json.dumps(_finite(data), indent=1, allow_nan=False)


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value


def _mean(values: Iterable[float]) -> float | None:
    items = list(values)
    return sum(items) / len(items) if items else None
