"""The summary ``rp run`` prints: the report's rates as a table in plain words, with a legend.

The rates themselves are defined once, in :mod:`rplang.report` (and
docs/report.md, which gives each column's term in the paper). A new user
reads this table without the paper: "right first time" is the hit rate,
"reliable from" the rolling-20 ≥ 95 % execution, "data points learned" the
tuples in S.
"""

from __future__ import annotations

from pathlib import Path

from rplang.messages import counted
from rplang.report import CYCLE_TIMES, WINDOW, MappingSummary, Report

#: The summary's columns in plain words; docs/report.md gives each one's paper term and definition.
SUMMARY_COLUMNS = (
    ("mapping", 10), ("used to", 8), ("right first time", 16), ("last 20", 7), ("reliable from", 13),
    ("corrective motions", 18), ("had to search", 13), ("data points learned", 19),
)  # fmt: skip
#: Case 1 locates the object (a miss needs a search); Case 2 corrects the robot's pose (corrective motions).
USED_TO = {1: "locate", 2: "correct"}
LEGEND = (
    "  right first time: found without searching (locate), or at the reference after at most one corrective"
    " motion (correct)",
    "  reliable from: the first execution with 19 of the last 20 right; data points learned: the tuples in S"
    " (docs/report.md)",
)


def format_summary(report: Report, name: str, quit_debugger: bool = False) -> list[str]:
    """The run's summary as lines: a table in plain words, its legend, the cycle time, what went wrong.

    ``quit_debugger``: the run was interrupted by quitting the debugger, not by Ctrl-C (its last line says so).
    """
    done = report.count
    where = f" (cell {_shown_path(report.cell)}, seed {report.seed})" if report.cell else ""
    lines = [f"{name}: {counted(done, 'execution')} of {report.entry} on the {report.backend} backend{where}"]
    if report.tuples:
        lines.append(_row([title for title, _ in SUMMARY_COLUMNS], left=2))
        for mapping in report.tuples:
            lines.append(_row(_summary_cells(mapping, report.summary(mapping)), left=2))
        lines.extend(LEGEND)
    lines.extend(_cycle_time_lines(report))
    if report.failed:
        lines.append(f"  {counted(report.failures, 'execution')} failed; the first:")
        lines.append(f"    execution {report.failed[0].number}: {report.failed[0].error}")
    for warning, times in report.warnings.items():
        lines.append(f"  warning: {warning} ({counted(times, 'time')})")
    if report.halted:
        lines.append(f"  halted by HALT at {report.halted}")
    if report.interrupted:
        why = "quit the debugger" if quit_debugger else "interrupted (Ctrl-C)"
        lines.append(f"  {why}: the summary covers the {counted(done, 'execution')} that finished")
    return lines


def _summary_cells(mapping: str, s: MappingSummary) -> list[str]:
    reached = f"execution {s.reached_at}" if s.reached_at is not None else "not yet"
    motions = f"{s.corrections:.2f} / exec" if s.corrections is not None else "-"
    searches = str(s.searches) if s.case == 1 else "-"
    last = _pct(s.last) if s.executions >= WINDOW else "-"  # over fewer it would only repeat the overall rate
    return [mapping, USED_TO.get(s.case, str(s.case)), _pct(s.hit_rate), last, reached, motions, searches,
            str(s.tuples)]  # fmt: skip


def _row(cells: list[str], left: int) -> str:
    """The first two columns flush left, the figures flush right, under their titles."""
    parts = [cell.ljust(width) if i < 2 else cell.rjust(width) for i, (cell, (_, width)) in
             enumerate(zip(cells, SUMMARY_COLUMNS, strict=True))]  # fmt: skip
    return " " * left + "  ".join(parts).rstrip()


def _cycle_time_lines(report: Report) -> list[str]:
    """The first and last 10 executions' mean cycle times; with fewer than 20, one mean over them all."""
    first, last = report.cycle_times()
    mean = report.cycle_time()
    if first is None or last is None or mean is None:
        return []
    timed = report.count - report.failures  # the executions whose cycle times count
    if timed < 2 * CYCLE_TIMES:
        return [f"  cycle time: {mean:.2f} s mean over {counted(timed, 'execution')}"]
    n = CYCLE_TIMES
    return [f"  cycle time: {first:.2f} s mean over the first {n} executions, {last:.2f} s over the last {n}"]


def _shown_path(path: str) -> str:
    """Relative to the working directory when inside it, else the file's name (e.g. the packaged cell)."""
    try:
        return str(Path(path).resolve().relative_to(Path.cwd()))
    except ValueError:
        return Path(path).name


def _pct(rate: float | None) -> str:
    return "-" if rate is None else f"{100 * rate:.0f}%"
