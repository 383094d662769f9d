"""The session: N executions of one program, the only layer that talks to store, report and trace."""

from __future__ import annotations

import io
import json
from pathlib import Path

from rplang.api import load
from rplang.backends.sim import SimBackend
from rplang.session import Session
from rplang.store import Store
from rplang.trace import Tracer

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "pickup_rod.rp"


def test_the_report_names_the_seed_and_cell_the_backend_describes() -> None:
    loaded = load(PROGRAM, backend=SimBackend(seed=4))
    report = Session(loaded.program, loaded.backend, loaded.builtins, out=lambda _: None).run(2)
    assert report.seed == 4 and report.cell == loaded.backend.describe().cell is not None
    assert report.count == 2 and set(report.tuples) == {"Distance", "Rotation"}


def test_api_run_takes_the_sessions_keywords_and_refuses_others() -> None:
    import pytest

    from rplang.api import run
    from rplang.session import SessionOptions

    loaded = load(PROGRAM, backend=SimBackend(seed=4))
    printed: list[str] = []
    seen: list[int] = []
    report = run(loaded, 3, out=printed.append, on_execution=lambda r: seen.append(r.number), keep=1, max_steps=10**6)
    assert seen == [1, 2, 3] and len(report.executions) == 1 and report.count == 3
    assert {"out", "store", "tracer", "calibration", "keep"} <= SessionOptions.__optional_keys__
    with pytest.raises(TypeError, match="unexpected keyword argument 'stor'"):
        run(loaded, 1, stor=None)  # type: ignore[call-arg]


def test_the_engine_record_is_the_report_record_and_s_is_committed_as_data_tuples(tmp_path: Path) -> None:
    loaded = load(PROGRAM, backend=SimBackend(seed=1))
    with Store(tmp_path / "s.sqlite") as store:
        session = Session(loaded.program, loaded.backend, loaded.builtins, out=lambda _: None, store=store)
        report = session.run(3)
        last = report.executions[-1]
        for name, cal in session.calibrations.calibrations.items():
            assert last.mappings[name] is cal.stats  # one record, not a copy
        stored = store.find("Distance")
        assert stored is not None
        assert stored.tuples == list(session.calibrations.calibrations["Distance"].data)
        assert all(t.execution >= 1 for t in stored.tuples if t.source == "update")


def test_a_tracer_given_at_construction_sees_statements_readings_and_engine_decisions() -> None:
    loaded = load(PROGRAM, backend=SimBackend(seed=1))
    lines = io.StringIO()
    tracer = Tracer(None, lines)
    Session(loaded.program, loaded.backend, loaded.builtins, out=lambda _: None, tracer=tracer).run(1)
    events = {json.loads(line)["event"] for line in lines.getvalue().splitlines()}
    assert {"execution", "statement", "reading", "motion", "engine"} <= events


def test_the_trace_shows_the_line_lark_counts() -> None:
    """A form feed (whitespace in a program) ends no line: the trace shows line 2 as the errors do."""
    tracer = Tracer(None, None, {"f.rp": "PROGRAM p() {\f x = 1;\n  MOVE HERE;\n}\n"})
    assert tracer.source_line("f.rp", 2) == "MOVE HERE;"
    assert tracer.source_line("f.rp", 9) == ""


def test_the_report_counts_searches_the_papers_way_and_keeps_the_tolerance_rate_apart() -> None:
    # The summary is what the records say: a search is an update away from the estimate's pose, the
    # within-tolerance rate is its own figure, readings and cycle times are averaged per execution.
    from rplang.report import ExecutionRecord, MappingRecord, Report

    report = Report(program="p.rp", entry="main", backend="fake")
    records = [  # (hit, within tolerance, readings, cycle time)
        (True, True, 8, 2.0),
        (False, True, 8, 4.0),  # a search whose first probe found the object: within tolerance, not a hit
        (False, False, 16, 6.0),
    ]
    for number, (hit, within, readings, cycle) in enumerate(records, start=1):
        m = MappingRecord(case=1, hit=hit, searches=int(not hit), updates=1, within_tolerance=within, readings=readings)
        report.add(ExecutionRecord(number, steps=1, moves=1, mappings={"D": m}, cycle_time=cycle))
    report.finish({"D": 3})
    s = report.summary("D")
    assert (s.hit_rate, s.searches, s.within_tolerance_rate, s.readings) == (1 / 3, 2, 2 / 3, 32 / 3)
    assert report.cycle_time() == 4.0
    data = report.to_json()["summary"]
    assert data["mappings"]["D"]["within_tolerance_rate"] == 2 / 3 and data["cycle_time_mean"] == 4.0
