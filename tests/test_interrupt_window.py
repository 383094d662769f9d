"""Ctrl-C in the window between an execution's commit and its report: the summary covers what the store holds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from rplang.api import load, run
from rplang.backends.sim import SimBackend
from rplang.session import Interrupted
from rplang.store import Store

PICKUP = Path(__file__).resolve().parents[1] / "programs" / "pickup_rod.rp"


@pytest.mark.parametrize("on_execution", [False, True])
def test_an_interrupt_just_after_the_commit_is_queued_is_reported(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, on_execution: bool
) -> None:
    queue = Store.commit_execution
    calls = {"n": 0}

    def queued_then_interrupted(self: Store, *args: Any, **kwargs: Any) -> None:
        queue(self, *args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 3:  # execution 3 is in the group commit, not yet in the report: the signal lands here
            raise KeyboardInterrupt

    monkeypatch.setattr(Store, "commit_execution", queued_then_interrupted)
    told: list[int] = []
    path = tmp_path / "s.sqlite"
    loaded = load(PICKUP, backend=SimBackend(seed=1))
    tell = (lambda record: told.append(record.number)) if on_execution else None
    with Store(path) as store, pytest.raises(Interrupted) as stop:
        run(loaded, executions=10, store=store, on_execution=tell)
    with Store(path, read_only=True) as kept:
        assert kept.last_execution() == 3
    assert stop.value.report.count == 3 and [r.number for r in stop.value.report.executions] == [1, 2, 3]
    assert told == ([1, 2, 3] if on_execution else [])


def test_an_interrupt_before_the_commit_is_not_reported(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    queue = Store.commit_execution
    calls = {"n": 0}

    def interrupted_before(self: Store, *args: Any, **kwargs: Any) -> None:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        queue(self, *args, **kwargs)

    monkeypatch.setattr(Store, "commit_execution", interrupted_before)
    path = tmp_path / "s.sqlite"
    with Store(path) as store, pytest.raises(Interrupted) as stop:
        run(load(PICKUP, backend=SimBackend(seed=1)), executions=10, store=store)
    with Store(path, read_only=True) as kept:
        assert kept.last_execution() == 2
    assert stop.value.report.count == 2
