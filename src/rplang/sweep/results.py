"""A sweep's results: one JSON line per run, and the table over seeds.

Each line is one run (:data:`SCHEMA`)::

    {"schema": "rplang.sweep/1", "point": 2, "replicate": 0, "seed": 1234, "executions": 100,
     "label": {"configuration": "paper", "sensors.Sensor1.noise": 0.02}, "made": "5c0f3e9a2d41b7e8",
     "error": null, "failed": 0, "first_failure": null, "halted": null, "cycle_time": [5.1, 5.0],
     "mappings": {"Distance": {"case": 1, "hit_rate": 0.93, "last": 1.0, ...}, ...}}

``error`` is the message of a run that could not run (a bad point), and ``error_at`` its place
(``[file, line, column, end_line, end_column]``) if it has one; the
summary rates are those of :mod:`rplang.report`. Lines are appended as runs
finish (so an interrupted sweep keeps them), and the file is rewritten in
run order when the sweep ends: the same sweep gives the same file, however
it was distributed or resumed. A run is known by its label, seed and
executions; ``made`` fingerprints what made it (the program's and its
imports' texts, the cell, the settings, rplang's version), and ``--resume``
keeps the runs that finished without an error and were made the same way.
"""

from __future__ import annotations

import json
import math
import os
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from rplang.errors import ConfigError, RpError, Span
from rplang.sweep.grid import Point

SCHEMA = "rplang.sweep/1"
COLUMN = 14  # characters per rate in the table ("92.6% ± 12.7%")
RunKey = tuple[str, int, int]


def row(
    point: Point, replicate: int, seed: int, executions: int, outcome: Mapping[str, Any], made: str
) -> dict[str, Any]:
    """One results line; ``made`` is the job's :meth:`~rplang.sweep.runs.Job.fingerprint`."""
    head = {"schema": SCHEMA, "point": point.index, "replicate": replicate, "seed": seed, "executions": executions}
    return {**head, "label": point.label(), "made": made, **outcome}


def run_key(label: Mapping[str, Any], seed: int, executions: int) -> RunKey:
    return (json.dumps(label, sort_keys=True), seed, executions)


def read(path: Path) -> list[dict[str, Any]]:
    """The runs in a results file. A cut last line (the sweep was killed while writing it) is dropped."""
    try:
        lines = path.read_text(encoding="utf-8").split("\n")
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"{path}: cannot read the results: {error}") from None
    rows = []
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            data = json.loads(line)
        except json.JSONDecodeError:
            if number >= len(lines) - 1:  # the last line, without its newline: cut short
                break
            raise ConfigError(f"{path}:{number}: not a JSON line of sweep results") from None
        if not isinstance(data, dict) or data.get("schema") != SCHEMA:
            raise ConfigError(f"{path}:{number}: not a run of a sweep (schema {SCHEMA})")
        rows.append(data)
    return rows


class ResultsFile:
    """The results file of one sweep: appended run by run, rewritten in run order at the end."""

    def __init__(self, path: Path, order: Mapping[RunKey, int], kept: Sequence[dict[str, Any]] = ()) -> None:
        self.path, self.order = path, order
        self.rows: dict[RunKey, dict[str, Any]] = {_key(r): r for r in kept}
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            if kept:  # resumed: the kept runs replace the old file at once (its cut line and errors dropped)
                self._replace(kept)
            self._file: IO[str] = open(path, "a" if kept else "w", encoding="utf-8")  # noqa: SIM115  (see finish)
        except OSError as error:
            raise ConfigError(f"cannot write the results to '{path}': {error.strerror or error}") from None

    def add(self, data: dict[str, Any]) -> None:
        self.rows[_key(data)] = data
        self._write(data)

    def _write(self, data: dict[str, Any]) -> None:
        self._file.write(json.dumps(data, allow_nan=False) + "\n")
        self._file.flush()

    def finish(self, complete: bool) -> list[dict[str, Any]]:
        """Close; if ``complete``, rewrite the file in run order (atomically). The rows in run order."""
        self._file.close()
        rows = sorted(self.rows.values(), key=lambda r: self.order.get(_key(r), len(self.order)))
        if not rows and not complete:  # nothing ran (the cluster was not there): leave no empty file behind
            self.path.unlink(missing_ok=True)
        elif complete:
            self._replace(rows)
        return rows

    def _replace(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Write ``rows`` beside the file, then put them in its place: a kill never leaves half a file."""
        partial = self.path.with_name(self.path.name + ".partial")
        partial.write_text("".join(json.dumps(r, allow_nan=False) + "\n" for r in rows), encoding="utf-8")
        os.replace(partial, self.path)


def _key(data: Mapping[str, Any]) -> RunKey:
    return run_key(data["label"], data["seed"], data["executions"])


# ---- the table over seeds ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Stat:
    """Mean, standard deviation (None for one value) and count of a rate over a point's seeds."""

    mean: float | None
    sd: float | None
    n: int

    @classmethod
    def of(cls, values: Iterable[float | None]) -> Stat:
        have = [v for v in values if v is not None and math.isfinite(v)]
        if not have:
            return cls(None, None, 0)
        return cls(statistics.fmean(have), statistics.stdev(have) if len(have) > 1 else None, len(have))


#: Per mapping, the rates the table shows: (name, how to get it from a run's summary, case or 0 for both).
MEASURES: tuple[tuple[str, str, int], ...] = (
    ("hits", "hit_rate", 0),
    ("last 20", "last", 0),
    ("≥95% at", "reached_at", 0),  # the rolling-20 rate, median over seeds
    ("searches/100", "searches_per_100", 1),
    ("motions/exec", "corrections", 2),
    ("one-motion", "recognised_rate", 2),
)


@dataclass(frozen=True)
class PointSummary:
    """One point over its seeds."""

    point: Point
    runs: int
    errors: list[RpError]  # why its runs could not run, each once (at its place in the grid file, if it has one)
    failed: int  # executions failed, over all its runs
    stats: dict[str, dict[str, Stat]]  # mapping -> measure field -> over seeds
    reached_at: dict[str, float | None]  # mapping -> median execution of rolling-20 >= 95 % (None: beyond the last)
    cases: dict[str, int]


def summarise(points: Sequence[Point], rows: Sequence[Mapping[str, Any]]) -> list[PointSummary]:
    """Every point's rates over its seeds, in point order."""
    by_point: dict[int, list[Mapping[str, Any]]] = {}
    for r in rows:
        by_point.setdefault(r["point"], []).append(r)
    return [_summary(p, by_point.get(p.index, [])) for p in points]


def _summary(point: Point, rows: Sequence[Mapping[str, Any]]) -> PointSummary:
    good = [r for r in rows if r.get("error") is None]
    names = list(dict.fromkeys(n for r in good for n in r["mappings"]))
    stats, reached, cases = {}, {}, {}
    for name in names:
        runs = [r["mappings"][name] for r in good if name in r["mappings"]]
        cases[name] = runs[0]["case"]
        stats[name] = {field: Stat.of(_measure(m, field) for m in runs) for _, field, _ in MEASURES}
        # A run that never reaches it counts as one execution beyond its last (as benchmarks/learning.py did).
        executions = max(r["executions"] for r in good)
        at = [m["reached_at"] if m["reached_at"] is not None else executions + 1 for m in runs]
        middle = statistics.median(at)
        reached[name] = middle if middle <= executions else None
    errors = [_error(r) for r in {r["error"]: r for r in rows if r.get("error") is not None}.values()]
    failed = sum(r.get("failed", 0) for r in good)
    return PointSummary(point, len(rows), errors, failed, stats, reached, cases)


def _error(data: Mapping[str, Any]) -> RpError:
    """A recorded run's error as it was raised: its message, and its place (``error_at``) if it had one."""
    at = data.get("error_at")
    if not (isinstance(at, list) and len(at) == 5):
        return RpError(data["error"])
    span = Span(*at)
    return RpError(str(data["error"]).removeprefix(f"{span}: "), span)


def _measure(summary: Mapping[str, Any], field: str) -> float | None:
    if field == "searches_per_100":
        return 100.0 * summary["searches"] / max(1, summary["executions"]) if summary["case"] == 1 else None
    value = summary.get(field)
    return float(value) if value is not None else None


def table_lines(summaries: Sequence[PointSummary], axes: Sequence[str]) -> list[str]:
    """The table: a row per point, its axis values, then per mapping its rates as mean ± sd over seeds."""
    if not summaries:
        return []
    widths = [max(len(a), *(len(_show(p.point.label().get(a))) for p in summaries)) for a in axes]
    mappings = list(dict.fromkeys(n for s in summaries for n in s.cases))
    cases = {n: next(s.cases[n] for s in summaries if n in s.cases) for n in mappings}
    columns = [(n, title, field) for n in mappings for title, field, case in MEASURES if case in (0, cases[n])]
    head = "  ".join(f"{a:<{w}}" for a, w in zip(axes, widths, strict=True))
    groups = "  ".join(
        f"{n:-^{len(group) * (COLUMN + 2) - 2}}" for n in mappings if (group := [c for c in columns if c[0] == n])
    )
    cells = "  ".join(f"{title:>{COLUMN}}" for _, title, _ in columns)
    lines = [f"{'':<{len(head)}}  {'':>4}  {groups}", f"{head}  {'runs':>4}  {cells}  {'failed':>6}".rstrip()]
    for s in summaries:
        label = s.point.label()
        values = "  ".join(f"{_show(label.get(a)):<{w}}" for a, w in zip(axes, widths, strict=True))
        shown = "  ".join(f"{_cell(s, n, f):>{COLUMN}}" for n, _, f in columns)
        failed = "error" if s.errors else str(s.failed)
        lines.append(f"{values}  {s.runs:>4}  {shown}  {failed:>6}".rstrip())
    return lines


def _show(value: object) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    return "-" if value is None else str(value)


def _cell(summary: PointSummary, mapping: str, field: str) -> str:
    if field == "reached_at":
        if mapping not in summary.cases:
            return "-"
        at = summary.reached_at.get(mapping)
        return "never" if at is None else f"{at:g}"
    return _stat(summary.stats.get(mapping, {}).get(field), field)


def _stat(stat: Stat | None, field: str) -> str:
    if stat is None or stat.mean is None:
        return "-"
    rate = field in ("hit_rate", "last", "recognised_rate")

    def fmt(value: float) -> str:
        return f"{100 * value:.1f}%" if rate else f"{value:.2f}"

    return fmt(stat.mean) if stat.sd is None else f"{fmt(stat.mean)} ± {fmt(stat.sd)}"
