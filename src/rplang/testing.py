"""Testing robot programs with pytest: the ``rp`` fixture (a pytest plugin, entry point ``pytest11``).

Installed with rplang, so any test can take the fixture::

    def test_pickup_learns(rp):
        report = rp.run("programs/pickup_rod.rp", executions=100, seed=1)
        assert report.summary("Distance").last >= 0.95

:class:`RpTester` runs programs on the simulator (or any backend) with a
seed and returns the :class:`~rplang.report.Report`. A test may script a
sensor (a number, a sequence whose last value repeats, a function of the
backend, or ``None`` for a fault) or an action (a message makes it fail, a
function replaces it) — the mocks of robot test tools — to exercise a
program's error handling.

A program that does not check, or an execution that fails while
``errors="fail"`` (the default), fails the test with the program's own
message — file, line, column and caret — and no traceback of the plugin.
Pass ``errors="keep"`` to inspect ``report.failed`` instead.

Relative program paths are taken from the test file's folder; each run uses
no calibration store unless one is given (tests stay independent).

``pytest --rp-cov`` reports which statements and branches of the programs
the tests' runs executed (:mod:`rplang.coverage`), as a table after the
tests; ``--rp-cov-report FILE`` also writes it as JSON (``.json``) or LCOV
(``.lcov``/``.info``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import pytest

from rplang.backends.base import ActionValue, Backend, BackendError, DelegatingBackend

if TYPE_CHECKING:
    from rplang.api import Loaded
    from rplang.coverage import Coverage
    from rplang.errors import RpError
    from rplang.report import Report
    from rplang.store import Store

T = TypeVar("T")
SensorScript = float | Sequence[float | None] | Callable[[Any], float | None] | None
ActionScript = str | Callable[..., Any]


class ScriptedBackend(DelegatingBackend):
    """A backend with some sensors and actions replaced by a test's scripts; the rest is the real one's."""

    def __init__(
        self, inner: Backend, sensors: Mapping[str, SensorScript], actions: Mapping[str, ActionScript]
    ) -> None:
        known_sensors, known_actions = inner.sensors(), inner.actions()
        for name in sensors:
            if name not in known_sensors:
                raise ValueError(f"cannot script sensor '{name}': the backend has {', '.join(known_sensors)}")
        for name in actions:
            if name not in known_actions:
                raise ValueError(f"cannot script action '{name}': the backend has {', '.join(known_actions)}")
        super().__init__(inner)
        self._sensors = dict(sensors)
        self._actions = dict(actions)
        self._cursor: dict[str, int] = {}

    def read(self, sensor: str) -> float:
        if sensor not in self._sensors:
            return self.inner.read(sensor)
        script = self._sensors[sensor]
        value: float | None
        if callable(script):
            value = script(self.inner)
        elif isinstance(script, Sequence):
            i = self._cursor.get(sensor, 0)
            value = script[min(i, len(script) - 1)]
            self._cursor[sensor] = i + 1
        else:
            value = script
        if value is None or not math.isfinite(value):
            raise BackendError(f"{sensor}: a fault (scripted by the test)")
        return float(value)

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        script = self._actions.get(action)
        if script is None:
            return self.inner.act(action, args)
        if isinstance(script, str):
            raise BackendError(f"{action}: {script} (scripted by the test)")
        result: ActionValue = script(*args)
        return result


class RpTester:
    """What the ``rp`` fixture gives a test."""

    def __init__(self, folder: Path, coverage: Coverage | None = None) -> None:
        self.folder = folder
        self.coverage = coverage  # --rp-cov: every run's statements and branches are counted in it

    def path(self, program: str | Path) -> Path:
        """``program`` relative to the test file's folder; shown relative to the working directory, as rp does."""
        path = Path(program)
        found = path if path.is_absolute() else self.folder / path
        try:
            return found.relative_to(Path.cwd())
        except ValueError:
            return found

    def backend(
        self,
        program: str | Path,
        *,
        seed: int = 0,
        cell: str | Path | None = None,
        backend: str | None = None,
        sensors: Mapping[str, SensorScript] | None = None,
        actions: Mapping[str, ActionScript] | None = None,
    ) -> Backend:
        """The backend a run would use: the cell beside the program (or ``cell``), scripts applied."""
        from rplang import backends

        found = self.path(cell) if cell is not None else None
        made = _guard(lambda: backends.for_program(self.path(program), backend, cell=found, seed=seed))
        if sensors or actions:
            try:
                return ScriptedBackend(made, sensors or {}, actions or {})
            except ValueError as error:
                pytest.fail(str(error), pytrace=False)
        return made

    def load(self, program: str | Path, *, entry: str | None = None, **backend_options: Any) -> Loaded:
        """Parse and check ``program`` against its backend; a mistake fails the test with the compiler message."""
        from rplang.api import load

        target = self.backend(program, **backend_options)
        return _guard(lambda: load(self.path(program), backend=target, entry=entry))

    def run(
        self,
        program: str | Path | Loaded,
        executions: int = 1,
        *,
        seed: int = 0,
        cell: str | Path | None = None,
        backend: str | None = None,
        sensors: Mapping[str, SensorScript] | None = None,
        actions: Mapping[str, ActionScript] | None = None,
        store: Store | None = None,
        errors: str = "fail",
        output: list[str] | None = None,
    ) -> Report:
        """Run ``executions`` executions and return the report.

        ``errors="fail"`` fails the test at the first failed execution with the
        program's message; ``errors="keep"`` records failures in
        ``report.failed``. PRINT output goes to ``output`` if given.
        """
        if errors not in ("fail", "keep"):
            raise ValueError(f"errors must be 'fail' or 'keep', not {errors!r}")
        from rplang.api import Loaded, run

        if isinstance(program, Loaded):
            loaded = program
        else:
            loaded = self.load(program, seed=seed, cell=cell, backend=backend, sensors=sensors, actions=actions)
        sink = output.append if output is not None else (lambda _line: None)
        listeners = [self.coverage] if self.coverage is not None else []
        report = _guard(lambda: run(loaded, executions, out=sink, store=store, listeners=listeners), loaded)
        failure = report.failed[0].failure if report.failed else None
        if errors == "fail" and failure is not None:
            head = f"execution {report.failed[0].number} of {report.count} failed:"
            pytest.fail(f"{head}\n{_describe(failure, loaded)}", pytrace=False)
        return report


def _guard(action: Callable[[], T], loaded: Loaded | None = None) -> T:
    """Run ``action``; an rplang error fails the test with its own message, not a traceback."""
    from rplang.errors import RpError

    try:
        return action()
    except RpError as error:
        message = _describe(error, loaded)
    pytest.fail(message, pytrace=False)  # outside the handler: no "during handling" chain in the report


def _describe(error: RpError, loaded: Loaded | None) -> str:
    from rplang.errors import format_error

    return format_error(error, {loaded.program.file: loaded.source} if loaded is not None else None)


@pytest.fixture
def rp(request: pytest.FixtureRequest) -> RpTester:
    """Run and check rp programs on the simulator; paths relative to the test file's folder."""
    return RpTester(Path(str(request.path)).parent, request.config.stash.get(_COVERAGE, None))


_COVERAGE = pytest.StashKey["Coverage"]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("rplang", "rp robot programs")
    group.addoption(
        "--rp-cov", action="store_true", help="report the statements and branches of .rp programs the tests ran"
    )
    group.addoption(
        "--rp-cov-report", default=None, metavar="FILE", help="also write that coverage: .json, or .lcov/.info (LCOV)"
    )


def pytest_configure(config: pytest.Config) -> None:
    if config.getoption("rp_cov", False) or config.getoption("rp_cov_report", None):
        from rplang.coverage import Coverage

        config.stash[_COVERAGE] = Coverage()


def pytest_terminal_summary(terminalreporter: Any, exitstatus: int, config: pytest.Config) -> None:
    coverage = config.stash.get(_COVERAGE, None)
    if coverage is None:
        return
    from rplang.coverage import write
    from rplang.errors import RpError

    terminalreporter.section("rp coverage: statements and branches of the programs the tests ran")
    for line in coverage.table():
        terminalreporter.write_line(line)
    path = config.getoption("rp_cov_report", None)
    if path:
        try:
            write(coverage, path)
        except RpError as error:
            terminalreporter.write_line(f"rp: {error.message}")
        else:
            terminalreporter.write_line(f"coverage written to {path}")
