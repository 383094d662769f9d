"""Coverage of ``.rp`` programs: which statements and branches the runs executed, per program file.

Design: :class:`Coverage` is a :class:`~rplang.hooks.Listener` of the
session; the interpreter's one statement hook gives it each statement, and it
counts the statement object's identity (one dictionary update per
statement). When a run ends (or the next program begins), the counts are
folded into a :class:`FileCoverage` per file, keyed by source position, so
runs of the same file loaded many times — every test of the pytest plugin's
``--rp-cov`` loads the program anew — add up.

Branches are derived from the statement counts, so nothing else is hooked:

* ``IF``: THEN taken (the THEN block's first statement ran), ELSE taken (the
  ELSE block's first statement ran; with no ELSE, the IF ran more often than
  its THEN block started);
* ``DO``/``WHILE``/``FOR``: the body entered at least once;
* a ``PROCEDURE``/``FUNCTION``/``PROGRAM``: entered (its first statement ran) —
  a search procedure the tests never exercise shows up here;
* ``TRY … ON ERROR``: the handler entered.

A routine IMPORTed from another file counts in that file's row.

An empty block has nothing to count and is left out. The report is a terminal
table (:meth:`Coverage.table`), JSON (schema ``rplang.coverage/1``) or LCOV
(``.lcov``/``.info``: genhtml, Codecov and most CI tools read it); the file's
suffix chooses (:func:`write`).
"""

from __future__ import annotations

import json
import typing
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rplang import ast
from rplang.errors import UsageError
from rplang.hooks import Listener, Step
from rplang.walk import walk

if TYPE_CHECKING:
    from rplang.checker import Program

SCHEMA = "rplang.coverage/1"
_STATEMENTS = typing.get_args(ast.Stmt)

Position = tuple[int, int]  # (line, column)
BranchKey = tuple[int, int, str]  # (line, column, which branch), e.g. (47, 5, "IF ELSE")


def statements(program: Program) -> list[ast.Stmt]:
    """Every statement of the program's routines, nested ones included, in source order per routine."""
    found: list[ast.Stmt] = []
    for routine in program.routines.values():
        for stmt in routine.body:
            found.extend(node for node in walk(stmt) if isinstance(node, _STATEMENTS))
    return found


@dataclass
class FileCoverage:
    """One program file: how often each statement ran and each branch was taken."""

    file: str
    statements: dict[Position, int] = field(default_factory=dict)
    branches: dict[BranchKey, int] = field(default_factory=dict)

    def add(self, other: FileCoverage) -> None:
        for pos, count in other.statements.items():
            self.statements[pos] = self.statements.get(pos, 0) + count
        for key, count in other.branches.items():
            self.branches[key] = self.branches.get(key, 0) + count

    @property
    def missing_lines(self) -> list[int]:
        """Lines none of whose statements ran (``IF c THEN x = 1;`` half run shows as a branch not taken)."""
        ran = {line for (line, _), count in self.statements.items() if count}
        return sorted({line for line, _ in self.statements} - ran)

    @property
    def missing_branches(self) -> list[BranchKey]:
        return sorted(key for key, count in self.branches.items() if count == 0)

    def to_json(self) -> dict[str, Any]:
        run = sum(1 for c in self.statements.values() if c)
        taken = sum(1 for c in self.branches.values() if c)
        stmts, branches = sorted(self.statements.items()), sorted(self.branches.items())
        return {
            "file": self.file,
            "statements": {"total": len(self.statements), "run": run, "missing_lines": self.missing_lines},
            "branches": {
                "total": len(self.branches), "taken": taken,
                "missing": [{"line": ln, "column": col, "branch": b} for ln, col, b in self.missing_branches],
            },
            "statement_counts": [{"line": ln, "column": col, "count": c} for (ln, col), c in stmts],
            "branch_counts": [
                {"line": ln, "column": col, "branch": b, "count": c} for (ln, col, b), c in branches
            ],
        }  # fmt: skip


class Coverage(Listener):
    """Counts every statement the runs execute; see the module docstring."""

    def __init__(self) -> None:
        self.files: dict[str, FileCoverage] = {}
        self._program: Program | None = None
        self._counts: dict[int, int] = {}

    def begin(self, program: Program) -> None:
        self._fold()
        self._program = program

    def statement(self, step: Step) -> None:
        key = id(step.stmt)
        counts = self._counts
        counts[key] = counts.get(key, 0) + 1

    def results(self) -> list[FileCoverage]:
        """Every file seen so far, by name."""
        self._fold()
        return [self.files[name] for name in sorted(self.files)]

    def _fold(self) -> None:
        program, counts = self._program, self._counts
        if program is None:
            return
        self._program, self._counts = None, {}
        for covered in fold(program, counts):
            self.files.setdefault(covered.file, FileCoverage(covered.file)).add(covered)

    def table(self) -> list[str]:
        return table(self.results())

    def to_json(self) -> dict[str, Any]:
        return {"schema": SCHEMA, "files": [f.to_json() for f in self.results()]}


def fold(program: Program, counts: dict[int, int]) -> list[FileCoverage]:
    """One run's counts (by statement identity) as coverage by position, per file (IMPORTed ones too)."""
    files: dict[str, FileCoverage] = {}

    def ran(stmt: ast.Stmt) -> int:
        return counts.get(id(stmt), 0)

    def of(node: Any) -> FileCoverage:
        file = node.span.file
        return files.setdefault(file, FileCoverage(file))

    def branch(node: Any, label: str, count: int) -> None:
        of(node).branches[(node.span.line, node.span.column, label)] = count

    for routine in program.routines.values():
        if routine.body:
            branch(routine, f"{routine.kind} {routine.name} entered", ran(routine.body[0]))
    for stmt in statements(program):
        of(stmt).statements[(stmt.span.line, stmt.span.column)] = ran(stmt)
        if isinstance(stmt, ast.If):
            then = ran(stmt.then[0]) if stmt.then else None
            otherwise = ran(stmt.otherwise[0]) if stmt.otherwise else None
            if then is None and otherwise is not None:
                then = ran(stmt) - otherwise
            elif otherwise is None and then is not None and not stmt.otherwise:
                otherwise = ran(stmt) - then
            if then is not None:
                branch(stmt, "IF THEN", then)
            if otherwise is not None:
                branch(stmt, "IF ELSE" if stmt.otherwise else "IF not taken", otherwise)
        elif isinstance(stmt, ast.LOOPS) and stmt.body:
            name = {ast.DoWhile: "DO", ast.While: "WHILE", ast.For: "FOR", ast.ForIn: "FOR IN"}[type(stmt)]
            branch(stmt, f"{name} body entered", ran(stmt.body[0]))
        elif isinstance(stmt, ast.Try) and stmt.handler:
            branch(stmt, "ON ERROR handler entered", ran(stmt.handler[0]))
    return list(files.values())


def table(files: Sequence[FileCoverage]) -> list[str]:
    """The terminal table: per file, statements and branches run, the cover, what was missed."""
    rows = [("File", "Stmts", "Miss", "Branch", "BrMiss", "Cover", "Missing")]
    for f in files:
        stmts, branches = len(f.statements), len(f.branches)
        miss, br_miss = len([c for c in f.statements.values() if not c]), len(f.missing_branches)
        total = stmts + branches
        cover = f"{100 * (total - miss - br_miss) / total:.0f}%" if total else "-"
        statement_lines = sorted({line for line, _ in f.statements})
        missing = [*_ranges(f.missing_lines, statement_lines), *(f"{ln}:{w}" for ln, _, w in f.missing_branches)]
        rows.append((f.file, str(stmts), str(miss), str(branches), str(br_miss), cover, ", ".join(missing)))
    widths = [max(len(row[i]) for row in rows) for i in range(6)]
    lines = []
    for row in rows:
        cells = [row[0].ljust(widths[0]), *(row[i].rjust(widths[i]) for i in range(1, 6)), row[6]]
        lines.append("  ".join(cells).rstrip())
    return lines


def _ranges(missing: Iterable[int], lines: Sequence[int]) -> list[str]:
    """Missing lines as ranges of the statement lines ``lines``: 1, 2, 3, 7 of 1, 2, 3, 5, 7 -> "1-3", "7".

    A range runs on over lines without statements (a closing brace): 60 … 68, 70 of a loop is "60-70".
    """
    index = {line: i for i, line in enumerate(lines)}
    out: list[list[int]] = []
    for line in missing:
        if out and index[line] == index[out[-1][1]] + 1:
            out[-1][1] = line
        else:
            out.append([line, line])
    return [f"{a}-{b}" if a != b else str(a) for a, b in out]


def lcov(files: Sequence[FileCoverage]) -> str:
    """The LCOV tracefile: DA per line (its statements' largest count), BRDA per branch."""
    parts = []
    for f in files:
        lines: dict[int, int] = {}
        for (line, _), count in f.statements.items():
            lines[line] = max(lines.get(line, 0), count)
        out = ["TN:", f"SF:{f.file}"]
        points: dict[Position, int] = {}
        arms: dict[Position, int] = {}
        for line, column, what in sorted(f.branches):
            block = points.setdefault((line, column), len(points))
            arm = arms[(line, column)] = arms.get((line, column), -1) + 1
            out.append(f"BRDA:{line},{block},{arm},{f.branches[(line, column, what)]}")
        out.append(f"BRF:{len(f.branches)}")
        out.append(f"BRH:{sum(1 for c in f.branches.values() if c)}")
        out.extend(f"DA:{line},{count}" for line, count in sorted(lines.items()))
        out.append(f"LF:{len(lines)}")
        out.append(f"LH:{sum(1 for c in lines.values() if c)}")
        out.append("end_of_record")
        parts.append("\n".join(out) + "\n")
    return "".join(parts)


def format_of(path: str) -> str:
    """ "json" or "lcov", by ``path``'s suffix; another is a UsageError (the CLI asks before anything runs)."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".json", ".lcov", ".info"):
        raise UsageError(f"coverage report '{path}': name it .json for rp's JSON, or .lcov or .info for LCOV")
    return "json" if suffix == ".json" else "lcov"


def write(coverage: Coverage, path: str) -> None:
    """The report into ``path``: JSON for ``.json``, LCOV for ``.lcov`` or ``.info``."""
    if format_of(path) == "json":
        text = json.dumps(coverage.to_json(), indent=2) + "\n"
    else:
        text = lcov(coverage.results())
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as error:
        raise UsageError(f"cannot write the coverage report to '{path}': {error.strerror or error}") from None
