"""Shared fixtures: a fake backend and a helper that loads and runs program text; the suite's order and signals.

Under pytest-xdist (``-n auto``, the README's test command) each worker puts the tests marked ``slow`` first:
the scheduler hands tests out in collection order, and the longest (the SIGKILL loop, 1-2 min) would otherwise
start two thirds in and end the run alone. Without xdist the order stays the files' own.
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import settings

from rplang.api import Loaded, load_source, run
from rplang.backends.fake import FakeBackend
from rplang.report import Report

pytest_plugins = ["pytester"]  # tests/test_programs.py runs the rp fixture in a separate pytest

# Shared machines are noisy: no per-example deadline (timings belong in benchmarks/).
settings.register_profile("rplang", deadline=None)
settings.load_profile("rplang")

# A shell that starts the suite in the background (a CI script run with '&', nohup) leaves SIGINT ignored, and
# every rp a test starts would inherit that: the Ctrl-C tests then wait out their timeouts and leave the run
# going. A handler here is reset to the default in each child process.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN and threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("PYTEST_XDIST_WORKER"):  # every worker collects alike, so the order is the same in each
        items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable: slow ones first


class Ran:
    """The outcome of running program text on a fake backend."""

    def __init__(self, loaded: Loaded, report: Report, output: list[str]) -> None:
        self.loaded, self.report, self.output = loaded, report, output

    @property
    def backend(self) -> FakeBackend:
        backend = self.loaded.backend
        assert isinstance(backend, FakeBackend)
        return backend


@pytest.fixture
def run_text() -> Callable[..., Ran]:
    def _run(source: str, executions: int = 1, backend: FakeBackend | None = None, **kwargs: Any) -> Ran:
        output: list[str] = []
        loaded = load_source(source, "test.rp", backend=backend or FakeBackend())
        report = run(loaded, executions, out=output.append, **kwargs)
        return Ran(loaded, report, output)

    return _run
