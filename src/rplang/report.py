"""What a run did: every execution, and the summary rates — defined once, here.

The rates (also in docs/report.md, which every figure of the project uses):

* **hit** — per mapping and execution, as the engine judges it: in Case 1 no
  search was needed (update's position within TOLERANCE of the estimate);
  in Case 2 the first corrective motion reached the reference, or none was
  needed (the paper's Figure 9 counts that as a hit). Executions that did not
  use the mapping (or failed before it) have no hit and do not count.
* **hit rate** — hits over the executions that have a hit value.
* **last 20** — the hit rate over the last 20 such executions.
* **rolling-20 ≥ 95 %** — the first execution n at which at least 19 of the
  20 executions up to and including n hit (None if it never happens; 20 is
  the earliest possible).
* **one-motion rate where recognised** (Case 2) — hits over the executions
  whose signal was outside the SNR at first, i.e. that needed a motion.
* **searches** (Case 1) — executions whose update missed the estimate.
* **corrections per execution** (Case 2) — corrective motions, averaged over
  the executions that used the mapping.
* **cycle time** — simulated seconds from the execution's start to its end.

:data:`SCHEMA` names the JSON layout; bump it on any incompatible change.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from rplang.errors import RpError

SCHEMA = "rplang.report/1"
WINDOW = 20
TARGET = 0.95


@dataclass
class MappingRecord:
    """One mapping in one execution."""

    case: int  # 1 (MODIFIES FALSE) or 2 (MODIFIES TRUE)
    hit: bool | None = None
    corrections: int = 0
    searched: bool = False
    updates: int = 0
    x_est: float | None = None  # the first estimate of the object's offset (mm or deg)
    x_true: float | None = None  # the true offset, where the backend knows it
    signal: float | None = None  # the first signal, relative to s_ref
    tuples_added: int = 0


@dataclass
class ExecutionRecord:
    """What one execution of the entry program did."""

    number: int
    steps: int
    moves: int
    mappings: dict[str, MappingRecord]
    cycle_time: float = 0.0  # s of the backend's clock
    error: str | None = None  # "file:line:col: message" of a runtime error that ended it
    failure: RpError | None = field(default=None, repr=False, compare=False)  # that error, for display

    def to_json(self) -> dict[str, Any]:
        return {
            "number": self.number,
            "steps": self.steps,
            "moves": self.moves,
            "cycle_time": self.cycle_time,
            "error": self.error,
            "mappings": {name: asdict(m) for name, m in self.mappings.items()},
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


@dataclass
class Report:
    """The result of a run."""

    program: str
    entry: str
    backend: str
    seed: int | None = None
    cell: str | None = None
    executions: list[ExecutionRecord] = field(default_factory=list)
    halted: str | None = None  # "file:line" of a HALT, if one stopped the run
    tuples: dict[str, int] = field(default_factory=dict)
    # Per mapping, for plots: its spec (JSON), s_ref, S as [x, s, execution, source] and the true curve (if known).
    calibrations: dict[str, dict[str, Any]] = field(default_factory=dict)

    @property
    def failed(self) -> list[ExecutionRecord]:
        return [e for e in self.executions if e.error is not None]

    def hit_rate(self, mapping: str) -> float | None:
        return self.summary(mapping).hit_rate

    def summary(self, mapping: str) -> MappingSummary:
        records = [e.mappings[mapping] for e in self.executions if mapping in e.mappings]
        numbers = [e.number for e in self.executions if mapping in e.mappings]
        judged = [(n, r.hit) for n, r in zip(numbers, records, strict=True) if r.hit is not None]
        hits = [bool(h) for _, h in judged]
        case = records[0].case if records else 1
        recognised = [r.hit for r in records if r.hit is not None and r.corrections > 0]
        return MappingSummary(
            case=case,
            executions=len(hits),
            hit_rate=_mean(hits),
            last=_mean(hits[-WINDOW:]),
            reached_at=_reached(judged),
            recognised_rate=_mean([bool(h) for h in recognised]) if case == 2 else None,
            corrections=_mean([r.corrections for r in records]) if case == 2 else None,
            searches=sum(r.searched for r in records),
            tuples=self.tuples.get(mapping, 0),
        )

    def cycle_times(self, first: int = 10) -> tuple[float | None, float | None]:
        """Mean cycle time of the first and the last ``first`` executions (s)."""
        times = [e.cycle_time for e in self.executions if e.error is None]
        return _mean(times[:first]), _mean(times[-first:])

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
            "summary": {
                "executions": len(self.executions),
                "failed": len(self.failed),
                "cycle_time_first_10": first,
                "cycle_time_last_10": last,
                "mappings": {name: asdict(self.summary(name)) for name in self.tuples},
            },
            "executions": [e.to_json() for e in self.executions],
            "calibrations": self.calibrations,
        }

    def write_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=1, allow_nan=False) + "\n", encoding="utf-8")


def _mean(values: Sequence[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _reached(judged: Sequence[tuple[int, bool | None]]) -> int | None:
    need = math.ceil(TARGET * WINDOW)
    window = 0
    for i, (number, hit) in enumerate(judged):
        window += bool(hit)
        if i >= WINDOW:
            window -= bool(judged[i - WINDOW][1])
        if i >= WINDOW - 1 and window >= need:
            return number
    return None


def format_summary(report: Report, name: str) -> list[str]:
    """The run's summary as lines of a table."""
    done = len(report.executions)
    where = f" (cell {_shown_path(report.cell)}, seed {report.seed})" if report.cell else ""
    plural = "s" if done != 1 else ""
    lines = [f"{name}: {done} execution{plural} of {report.entry} on the {report.backend} backend{where}"]
    header = f"  {'mapping':<12} {'case':>4} {'hits':>6} {'last 20':>8} {'rolling-20 ≥ 95%':>17} {'motions/exec':>13}"
    if report.tuples:
        lines.append(f"{header} {'searches':>9} {'tuples in S':>12}")
    for mapping in report.tuples:
        s = report.summary(mapping)
        reached = f"at {s.reached_at}" if s.reached_at is not None else "not reached"
        motions = f"{s.corrections:.2f}" if s.corrections is not None else "-"
        searches = str(s.searches) if s.case == 1 else "-"
        lines.append(
            f"  {mapping:<12} {s.case:>4} {_pct(s.hit_rate):>6} {_pct(s.last):>8} {reached:>17} {motions:>13}"
            f" {searches:>9} {s.tuples:>12}"
        )
    first, last = report.cycle_times()
    if first is not None and last is not None:
        lines.append(f"  cycle time: {first:.2f} s mean over the first 10 executions, {last:.2f} s over the last 10")
    if report.failed:
        lines.append(f"  {len(report.failed)} execution{'s' if len(report.failed) != 1 else ''} failed; the first:")
        lines.append(f"    execution {report.failed[0].number}: {report.failed[0].error}")
    if report.halted:
        lines.append(f"  halted by HALT at {report.halted}")
    return lines


def _shown_path(path: str) -> str:
    """Relative to the working directory when inside it, else the file's name (e.g. the packaged cell)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return Path(path).name


def _pct(rate: float | None) -> str:
    return "-" if rate is None else f"{100 * rate:.0f}%"
