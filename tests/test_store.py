"""The calibration store: learning across runs, spec changes, damaged files, concurrency, SIGKILL."""

from __future__ import annotations

import json
import os
import random
import signal
import sqlite3
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from rplang import backends, store_schema
from rplang import store as store_module
from rplang.api import load, run
from rplang.backends.sim import SimBackend
from rplang.engine import sliding
from rplang.engine.dataset import DataSet
from rplang.engine.record import DataTuple
from rplang.report import ExecutionRecord, Report
from rplang.store import Store, StoredTuples, StoreError

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "pickup_rod.rp"


def paper(store: Store | None, executions: int, seed: int = 4, program: Path = PROGRAM) -> Report:
    loaded = load(program, backend=SimBackend(seed=seed))
    return run(loaded, executions, out=lambda _: None, store=store)


def hits(report: Report, mapping: str) -> list[bool | None]:
    return [e.mappings[mapping].hit for e in report.executions]


def test_two_runs_continue_one_calibration_exactly(tmp_path: Path) -> None:
    whole = paper(None, 40)
    with Store(tmp_path / "s.sqlite") as store:
        first = paper(store, 20)
    with Store(tmp_path / "s.sqlite") as store:
        second = paper(store, 20)
        assert store.last_execution() == 40 and store.executions() == list(range(1, 41))
    assert [e.number for e in second.executions] == list(range(21, 41))
    for mapping in ("Distance", "Rotation"):
        assert hits(first, mapping) + hits(second, mapping) == hits(whole, mapping)
    assert second.tuples == whole.tuples


def test_a_sliding_fit_continues_from_the_store_exactly(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """ESTIMATOR isotonic: Distance's (Case 1) isotonic fit slides; a run continued from the store learns as the
    unsplit run, bit for bit, both mappings, the split between two anchors (every 16 tuples here, so the run
    crosses several)."""
    monkeypatch.setattr(sliding, "ANCHOR_EVERY", 16)
    program = tmp_path / "pickup_rod.rp"
    program.write_text(PROGRAM.read_text().replace("ESTIMATOR hybrid", "ESTIMATOR isotonic"))
    (tmp_path / "pickup_rod.cell.toml").write_text((ROOT / "programs" / "pickup_rod.cell.toml").read_text())
    with Store(tmp_path / "whole.sqlite") as store:
        whole = paper(store, 120, program=program)
    with Store(tmp_path / "s.sqlite") as store:
        first = paper(store, 75, program=program)
    with Store(tmp_path / "s.sqlite") as store:
        second = paper(store, 45, program=program)
    for mapping in ("Distance", "Rotation"):
        assert hits(first, mapping) + hits(second, mapping) == hits(whole, mapping)
    learnt = {}
    for path in ("whole.sqlite", "s.sqlite"):
        with Store(tmp_path / path, read_only=True) as store:
            learnt[path] = {stored.name: list(stored.tuples) for stored in store.active()}
    assert learnt["s.sqlite"] == learnt["whole.sqlite"]  # every offset recorded after a correction, bit for bit
    assert len(learnt["whole.sqlite"]["Distance"]) > 3 * 16  # the run crosses anchors


@pytest.fixture
def big_store(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every store counts as big (only its small tables and new rows checked at an open), and a close cuts a
    snapshot of S from 8 new tuples on: the path a store of 10^6 tuples takes, at the size of a test."""
    monkeypatch.setattr(store_schema, "FULL_CHECK_BYTES", 0)
    monkeypatch.setattr(store_module, "SNAPSHOT_ROWS", 8)


@pytest.mark.usefixtures("big_store")
def test_a_big_store_continues_from_its_snapshots_exactly(tmp_path: Path) -> None:
    whole = paper(None, 60)
    path = tmp_path / "s.sqlite"
    parts = []
    for _ in range(3):  # each close cuts a snapshot: the third run reads two of them and the rows after
        with Store(path) as store:
            parts.append(paper(store, 20))
    db = sqlite3.connect(path)
    assert db.execute("SELECT COUNT(*) FROM snapshots").fetchone()[0] >= 4  # both mappings, two closes each
    rows = db.execute(
        "SELECT m.name, t.x, t.s, t.time, t.source, t.execution FROM tuples t JOIN mappings m ON m.id = t.mapping "
        "ORDER BY t.rowid"
    ).fetchall()
    db.close()
    for mapping in ("Distance", "Rotation"):
        assert [h for part in parts for h in hits(part, mapping)] == hits(whole, mapping)
    assert parts[-1].tuples == whole.tuples
    with Store(path, read_only=True) as store:
        for stored in store.active():  # S from the snapshots is the rows' S, bit for bit
            assert list(stored.tuples) == [DataTuple(*r[1:]) for r in rows if r[0] == stored.name]
            assert isinstance(stored.tuples, StoredTuples) and stored.tuples.packed() is not None


@pytest.mark.usefixtures("big_store")
def test_a_damaged_snapshot_or_a_bad_new_row_is_refused_and_left_untouched(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        paper(store, 20)
    flipped, text = tmp_path / "flipped.sqlite", tmp_path / "text.sqlite"
    hit_text, orphan = tmp_path / "hit_text.sqlite", tmp_path / "orphan.sqlite"
    for copy in (flipped, text, hit_text, orphan):
        copy.write_bytes(path.read_bytes())
    db = sqlite3.connect(path)  # the close marked every growing table's rows as checked, up to its last row
    marks = dict(db.execute("SELECT key, CAST(value AS INTEGER) FROM meta WHERE key LIKE 'checked_%'").fetchall())
    for table in ("tuples", "executions", "hits", "nd_tuples"):
        assert marks[f"checked_{table}"] == db.execute(f"SELECT COALESCE(MAX(rowid), 0) FROM {table}").fetchone()[0]
    db.close()
    for copy, row in ((hit_text, "(1, 'x', 1)"), (orphan, "(99, 21, 1)")):  # new hits rows: checked at the open
        db = sqlite3.connect(copy)
        db.execute(f"INSERT INTO hits (mapping, execution, hit) VALUES {row}")
        db.commit()
        db.close()
    db = sqlite3.connect(flipped)
    (rowid, columns) = db.execute("SELECT rowid, columns FROM snapshots LIMIT 1").fetchone()
    damaged_columns = bytearray(columns)
    damaged_columns[len(columns) // 2] ^= 0x10
    db.execute("UPDATE snapshots SET columns = ? WHERE rowid = ?", (bytes(damaged_columns), rowid))
    db.commit()
    db.close()
    db = sqlite3.connect(text)  # a row added after the last snapshot (not checked yet) holding text for a number
    db.execute("INSERT INTO tuples (mapping, x, s, time, source, execution) VALUES (1, 'oops', 0, 0, 'update', 99)")
    db.commit()
    db.close()
    for damaged_store, why in (
        (flipped, f"snapshots row {rowid}: its checksum fails"),
        (text, "x holds text"),
        (hit_text, r"hits row \d+: execution holds text"),
        (orphan, r"hits row \d+ refers to a missing mappings row"),
    ):
        before = damaged_store.read_bytes()
        with pytest.raises(StoreError, match=why):
            Store(damaged_store)
        assert damaged_store.read_bytes() == before


def test_each_executions_hit_is_stored_as_the_report_judged_it(tmp_path: Path) -> None:
    from rplang.calib import last_hit_rate, list_lines
    from rplang.report import WINDOW

    with Store(tmp_path / "s.sqlite") as store:
        first = paper(store, 15)
    with Store(tmp_path / "s.sqlite", read_only=True) as store:
        distance = store.find("Distance")
        assert distance is not None
        assert "last hit rate: none recorded yet" not in last_hit_rate(store, distance)
    with Store(tmp_path / "s.sqlite") as store:  # a second run: the last 20 span both runs, as one run's would
        second = paper(store, 15)
        whole = paper(None, 30)
        for name in ("Distance", "Rotation"):
            stored = store.find(name)
            assert stored is not None
            judged = [h for h in hits(first, name) + hits(second, name) if h is not None]
            assert judged == [h for h in hits(whole, name) if h is not None]
            last = store.last_hits(stored.id, WINDOW)
            assert (last.hits, last.executions, last.newest) == (sum(judged[-WINDOW:]), WINDOW, 30)
            assert last.rate == whole.summary(name).last  # the report's "last 20"
            everything = store.last_hits(stored.id, 1000)
            assert (everything.hits, everything.executions) == (sum(judged), len(judged))
            shown = f"last hit rate: {100 * last.rate:.0f}% ({last.hits} of the last 20 executions that used it"
            assert shown in last_hit_rate(store, stored)
            row = next(line for line in list_lines(store) if line.split()[0] == name)
            assert row.endswith(f"{100 * last.rate:.0f}%")
        assert "last 20 hit" in list_lines(store)[1]


def test_a_changed_sensor_expression_archives_the_old_data(tmp_path: Path) -> None:
    store_path = tmp_path / "s.sqlite"
    with Store(store_path) as store:
        paper(store, 5)
    changed = tmp_path / "changed.rp"
    source = PROGRAM.read_text()
    changed.write_text(source.replace("SENSORS   Sensor1 - Sensor2;", "SENSORS   Sensor2 - Sensor1;"))
    warnings: list[str] = []
    with Store(store_path) as store:
        report = run(
            load(changed, backend=SimBackend(seed=4)), 1, out=lambda _: None, store=store, warn=warnings.append
        )
        assert store.archived_count() == 1
    assert len(warnings) == 1 and "mapping Rotation: SENSORS changed" in warnings[0] and "archived" in warnings[0]
    assert report.tuples["Rotation"] <= 2  # started afresh
    assert report.tuples["Distance"] >= 5  # untouched
    snr = tmp_path / "snr.rp"
    snr.write_text(changed.read_text().replace("SNR       5.0;", "SNR       6.0;"))
    with Store(store_path) as store:
        before = store.find("Distance")
        assert before is not None
        run(load(snr, backend=SimBackend(seed=4)), 1, out=lambda _: None, store=store, warn=warnings.append)
        after = store.find("Distance")
        assert after is not None and after.id == before.id and after.spec.snr == 6.0  # kept: SNR does not invalidate
    assert len(warnings) == 1


def damaged(tmp_path: Path) -> list[Path]:
    good = tmp_path / "good.sqlite"
    with Store(good) as store:
        paper(store, 3)
    size = good.stat().st_size
    truncated = tmp_path / "truncated.sqlite"
    truncated.write_bytes(good.read_bytes()[: size // 2])
    corrupt = tmp_path / "corrupt.sqlite"
    data = bytearray(good.read_bytes())
    for i in range(4096 + 100, min(size, 4096 * 3), 7):  # scribble over the pages after the first
        data[i] = 0xA5
    corrupt.write_bytes(bytes(data))
    text = tmp_path / "notes.sqlite"
    text.write_text("these are not the calibration data you are looking for\n")
    empty = tmp_path / "empty.sqlite"
    empty.write_bytes(b"")
    newer = tmp_path / "newer.sqlite"
    newer.write_bytes(good.read_bytes())
    db = sqlite3.connect(newer)
    db.execute("PRAGMA user_version = 99")
    db.close()
    foreign = tmp_path / "foreign.sqlite"  # somebody else's database
    db = sqlite3.connect(foreign)
    db.execute("CREATE TABLE orders (id INTEGER)")
    db.commit()
    db.close()
    return [truncated, corrupt, text, empty, newer, foreign]


def test_a_damaged_or_foreign_file_is_refused_and_left_untouched(tmp_path: Path) -> None:
    for path in damaged(tmp_path):
        before = path.read_bytes()
        with pytest.raises(StoreError) as info:
            Store(path)
        assert str(path) in str(info.value) and info.value.exit_code == 65
        assert path.read_bytes() == before, f"{path.name} was modified"
        assert not Path(str(path) + "-wal").exists()


def test_the_cli_refuses_a_corrupt_store_with_65(tmp_path: Path) -> None:
    corrupt = damaged(tmp_path)[1]
    before = corrupt.read_bytes()
    result = subprocess.run(
        [sys.executable, "-m", "rplang", "run", str(PROGRAM), "-n", "1", "--store", str(corrupt)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 65 and "damaged" in result.stderr and "Traceback" not in result.stderr
    assert corrupt.read_bytes() == before


CHILD = """
import sys
from rplang.api import load, run
from rplang.backends.sim import SimBackend
from rplang.store import Store
store = Store(sys.argv[1])
loaded = load(sys.argv[2], backend=SimBackend(seed=int(sys.argv[3])))
def committed(record):
    print(record.number, flush=True)
run(loaded, int(sys.argv[4]), out=lambda _: None, store=store, on_execution=committed)
"""


def test_two_runs_at_once_do_not_corrupt_the_store(tmp_path: Path) -> None:
    path = tmp_path / "shared.sqlite"
    children = [
        subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path), str(PROGRAM), str(seed), "25"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    ]
    outputs = [child.communicate(timeout=120) for child in children]
    codes = [child.returncode for child in children]
    for code, (_, err) in zip(codes, outputs, strict=True):
        assert code == 0 or "store in use" in err, err
    with Store(path) as store:
        done = store.executions()
    assert len(done) == sum(len(out.split()) for out, _ in outputs)


def _committed_numbers(path: Path) -> list[int]:
    """The execution numbers another process would find committed in the store now."""
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return [int(r[0]) for r in db.execute("SELECT number FROM executions ORDER BY rowid")]
    finally:
        db.close()


class _Watched(SimBackend):
    """The simulator, calling ``at_reset(number)`` as each execution begins."""

    def __init__(self, at_reset: Callable[[int], None], seed: int) -> None:
        super().__init__(seed=seed)
        self.at_reset = at_reset

    def reset(self, execution: int) -> None:
        self.at_reset(execution)
        super().reset(execution)


@pytest.mark.parametrize("window", [0.0, 3600.0])
def test_group_commit_tells_on_execution_only_what_is_committed(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, window: float
) -> None:
    monkeypatch.setattr(store_module, "GROUP_COMMIT_S", window)
    path = tmp_path / "s.sqlite"
    seen_at_start: dict[int, list[int]] = {}
    told: list[int] = []

    def tell(record: ExecutionRecord) -> None:
        assert record.number in _committed_numbers(path)  # never told before it is in the file
        told.append(record.number)

    with Store(path) as store:
        loaded = load(PROGRAM, backend=_Watched(lambda n: seen_at_start.update({n: _committed_numbers(path)}), 4))
        report = run(loaded, 12, out=lambda _: None, store=store, on_execution=tell)
        assert store.pending == 0  # the run's end committed the group
    assert told == list(range(1, 13)) == _committed_numbers(path)
    if window == 0.0:  # each execution committed as it ended
        assert all(seen_at_start[n] == list(range(1, n)) for n in range(1, 13))
    else:  # one group: nothing in the file until the run's end
        assert all(seen_at_start[n] == [] for n in range(1, 13))
    assert report.tuples == paper(None, 12).tuples  # grouping changes no decision


def _rows(path: Path) -> dict[str, list[tuple[object, ...]]]:
    """What a run left in the store's growing tables, in rowid order (the run's start time left out)."""
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    try:
        queries = {
            "hits": "SELECT mapping, execution, hit FROM hits ORDER BY rowid",
            "tuples": "SELECT mapping, x, s, time, source, execution FROM tuples ORDER BY rowid",
            "executions": "SELECT run, number, clock, error FROM executions ORDER BY rowid",
            "nd_tuples": "SELECT mapping, x, s, time, source, execution FROM nd_tuples ORDER BY rowid",
            "mappings": "SELECT id, name, track_drift, s_ref FROM mappings ORDER BY id",
        }
        return {table: db.execute(query).fetchall() for table, query in queries.items()}
    finally:
        db.close()


def test_one_group_of_many_executions_stores_the_rows_one_commit_each_would(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A group commit inserts its rows ROWS_A_STATEMENT to a statement, then the rest one by one: the same rows,
    in the same order, as an execution committed at a time."""
    stored = {}
    for window in (0.0, 3600.0):  # each execution committed as it ends; all of them in one group at the end
        monkeypatch.setattr(store_module, "GROUP_COMMIT_S", window)
        path = tmp_path / f"{window}.sqlite"
        with Store(path) as store:
            paper(store, 75)
        stored[window] = _rows(path)
    rows = stored[3600.0]
    assert rows == stored[0.0]
    assert len(rows["executions"]) == 75 and len(rows["hits"]) > 2 * store_module.ROWS_A_STATEMENT
    assert len(rows["tuples"]) % store_module.ROWS_A_STATEMENT != 0  # a rest inserted one by one, too
    assert [r[1] for r in rows["executions"]] == list(range(1, 76))


def test_one_group_of_n_d_executions_stores_the_rows_one_commit_each_would(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The same for an n-D mapping's tuples (programs/locate_part.rp: three dimensions, JSON columns)."""
    stored = {}
    for window in (0.0, 3600.0):
        monkeypatch.setattr(store_module, "GROUP_COMMIT_S", window)
        path = tmp_path / f"{window}.sqlite"
        program = ROOT / "programs" / "locate_part.rp"
        with Store(path) as store:
            run(load(program, backend=backends.for_program(program, seed=4)), 50, out=lambda _: None, store=store)
        stored[window] = _rows(path)
    rows = stored[3600.0]
    assert rows == stored[0.0]
    assert len(rows["nd_tuples"]) > store_module.ROWS_A_STATEMENT  # some inserted 32 to a statement
    assert len(rows["nd_tuples"]) % store_module.ROWS_A_STATEMENT != 0  # and a rest one by one


def test_a_group_reads_each_executions_span_of_s_and_refuses_a_cleared_s(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """An execution's tuples are queued as a span of S and read once a group at its flush: each execution's own
    tuples, whatever S gained after it; a span of an S cleared meanwhile is refused, never stored as others."""
    monkeypatch.setattr(store_module, "GROUP_COMMIT_S", 3600.0)
    data = DataSet()
    spans = []
    for number in (1, 2, 3):
        start = len(data)
        for k in range(number):
            data.append(float(number), 10.0 * number + k, float(number), "update", number)
        spans.append((7, data, start, len(data)))
    data.append(9.0, 9.0, 9.0, "secant", 4)  # the next execution's, not queued
    with Store(tmp_path / "s.sqlite") as store:
        for number, span in enumerate(spans, 1):
            store.commit_execution(1, number, float(number), (), spans=[span])
        assert store_module._tuple_rows(store._pending) == [(7, *t) for t in list(data)[:6]]
        data.clear()
        with pytest.raises(RuntimeError, match="cleared"):
            store.flush()
        assert store.pending == 0  # said once: the group is not queued again, so closing the store is quiet


def test_ctrl_c_mid_execution_commits_the_finished_group_and_a_next_run_continues(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from rplang.session import Interrupted

    monkeypatch.setattr(store_module, "GROUP_COMMIT_S", 3600.0)  # nothing committed before Ctrl-C
    path = tmp_path / "s.sqlite"

    def ctrl_c(number: int) -> None:
        if number == 7:
            raise KeyboardInterrupt

    with Store(path) as store, pytest.raises(Interrupted) as info:
        run(load(PROGRAM, backend=_Watched(ctrl_c, 4)), 20, out=lambda _: None, store=store)
    assert info.value.report.count == 6 and _committed_numbers(path) == list(range(1, 7))
    with Store(path) as store:
        second = paper(store, 6)
        assert store.executions() == list(range(1, 13))
    assert second.tuples == paper(None, 12).tuples  # 6 interrupted + 6 learn as 12 in one run


def test_sigkill_mid_run_loses_nothing_committed_and_a_next_run_continues(tmp_path: Path) -> None:
    path = tmp_path / "killed.sqlite"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(PROGRAM), "3", "100000"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert child.stdout is not None
    reported = [int(child.stdout.readline()) for _ in range(30)]  # told: committed (group commit included)
    os.kill(child.pid, signal.SIGKILL)
    out, _ = child.communicate(timeout=60)
    reported += [int(n) for n in out.split()]
    with Store(path) as store:  # opens: the check passes
        stored = store.executions()
        assert set(reported) <= set(stored) and stored == list(range(1, len(stored) + 1))
        paper(store, 5)
        assert store.executions() == list(range(1, len(stored) + 6))  # numbered on, each once


@pytest.mark.slow
def test_sigkill_at_any_moment_loses_at_most_the_execution_in_progress(tmp_path: Path) -> None:
    path = tmp_path / "killed.sqlite"
    rng = random.Random(7)
    reported: set[int] = set()
    for round_ in range(50):
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(path), str(PROGRAM), str(round_), "100000"],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        # Kill at a random moment after the child has begun committing (a loaded machine may take seconds to
        # start it; a kill before the first execution would test nothing).
        assert child.stdout is not None
        first = child.stdout.readline()
        time.sleep(rng.uniform(0.0, 1.4))
        os.kill(child.pid, signal.SIGKILL)
        out, _ = child.communicate(timeout=60)
        reported.update(int(n) for n in (first + out).split())
        with Store(path) as store:  # opens: the integrity check passed
            stored = set(store.executions())
            assert reported <= stored, f"round {round_}: lost {sorted(reported - stored)[:5]}"
            assert len(stored) == len(store.executions())
    assert len(reported) > 50  # the children did get work done


def test_export_then_import_reproduces_the_estimate(tmp_path: Path) -> None:
    from rplang.calib import export_text, import_file
    from rplang.engine.changefn import fit

    with Store(tmp_path / "a.sqlite") as store:
        paper(store, 15)
        (tmp_path / "e.json").write_text(export_text(store, "json"))
        original = {m.name: m for m in store.active()}
    with Store(tmp_path / "b.sqlite") as fresh:
        import_file(fresh, str(tmp_path / "e.json"), (tmp_path / "e.json").read_text(), None)
        copied = {m.name: m for m in fresh.active()}
    assert set(copied) == set(original)
    for name, m in original.items():
        c = copied[name]
        assert c.s_ref == m.s_ref and [t[:2] for t in c.tuples] == [t[:2] for t in m.tuples]
        assert {t[3] for t in c.tuples} == {"import"}
        a = fit(m.spec.estimator, [t[0] for t in m.tuples], [t[1] for t in m.tuples])
        b = fit(c.spec.estimator, [t[0] for t in c.tuples], [t[1] for t in c.tuples])
        assert all(a.inverse(s) == b.inverse(s) for s in range(-200, 201, 7))


def test_an_import_counts_in_words(tmp_path: Path) -> None:
    """One tuple is "1 tuple" in either format (the JSON path said "1 tuples")."""
    from rplang.calib import export_text, import_file

    with Store(tmp_path / "a.sqlite") as source:
        paper(source, 1)
        data = json.loads(export_text(source, "json"))
    data["mappings"] = [{**data["mappings"][0], "tuples": data["mappings"][0]["tuples"][:1]}]
    name = data["mappings"][0]["name"]
    with Store(tmp_path / "b.sqlite") as store:
        assert import_file(store, "e.json", json.dumps(data), None)[-1] == f"{name}: 1 tuple imported into {store.path}"
        csv = import_file(store, "s.csv", "x,s\n-100,60\n", name)
        assert csv == [f"{name}: 1 tuple imported into {store.path}"]


def test_csv_import_of_hand_measured_tuples(tmp_path: Path) -> None:
    from rplang.calib import import_file

    with Store(tmp_path / "a.sqlite") as store:
        paper(store, 1)
        n = len(store.find("Distance").tuples)  # type: ignore[union-attr]
        (tmp_path / "sheet.csv").write_text("x,s\n-100,60\n100,-35\n")
        lines = import_file(store, str(tmp_path / "sheet.csv"), (tmp_path / "sheet.csv").read_text(), "Distance")
        assert lines == [f"Distance: 2 tuples imported into {store.path}"]
        tuples = store.find("Distance").tuples  # type: ignore[union-attr]
        assert len(tuples) == n + 2 and tuples[-1][:2] == (100.0, -35.0) and tuples[-1][3] == "import"


def test_an_import_that_fails_midway_keeps_nothing(tmp_path: Path) -> None:
    """All or nothing: a JSON export whose second mapping is bad, a CSV whose second mapping the store lacks, left
    the first mapping's tuples (and its new s_ref, or a new mapping) in the store."""
    from rplang.calib import export_text, import_file
    from rplang.errors import ConfigError, UsageError

    with Store(tmp_path / "a.sqlite") as source:
        paper(source, 15)
        data = json.loads(export_text(source, "json"))
    assert [m["name"] for m in data["mappings"]] == ["Distance", "Rotation"]
    data["mappings"][0]["name"] = data["mappings"][0]["spec"]["name"] = "Distance2"  # new to the target store
    data["mappings"][1]["tuples"][-1]["x"] = "not a number"
    sheet = "mapping,x,s\nDistance,-100,60\nNoSuchMapping,100,-35\n"
    with Store(tmp_path / "b.sqlite") as store:
        paper(store, 3, seed=9)
        before = export_text(store, "json")
        with pytest.raises(ConfigError, match="not a valid rp calib export"):
            import_file(store, "e.json", json.dumps(data), None)
        assert export_text(store, "json") == before
        with pytest.raises(UsageError, match="no mapping 'NoSuchMapping'"):
            import_file(store, "sheet.csv", sheet, None)
        assert export_text(store, "json") == before
        assert import_file(store, "sheet.csv", sheet.replace("NoSuchMapping", "Rotation"), None) == [
            f"Distance: 1 tuple imported into {store.path}",
            f"Rotation: 1 tuple imported into {store.path}",
        ]  # the store is still open for writing after the rollbacks
    with Store(tmp_path / "b.sqlite", read_only=True) as reopened:
        assert export_text(reopened, "json") != before


def test_all_or_nothing_inside_another_joins_it_to_the_end(tmp_path: Path) -> None:
    """An inner block left the outer one's transaction marked closed: its next write began a second one (an
    error), and an error after it could not roll back what the inner block wrote."""
    from rplang.calib import export_text, import_file

    sheet = "mapping,x,s\nDistance,-100,60\n"
    with Store(tmp_path / "b.sqlite") as store:
        paper(store, 3, seed=9)
        before = export_text(store, "json")
        with pytest.raises(KeyboardInterrupt), store.all_or_nothing():
            import_file(store, "one.csv", sheet, None)  # an all_or_nothing of its own, inside
            import_file(store, "two.csv", sheet, None)  # after the inner one ended: still the outer transaction
            raise KeyboardInterrupt
        assert export_text(store, "json") == before


def test_rp_calib_commands(tmp_path: Path) -> None:
    program = tmp_path / "task.rp"
    program.write_text(PROGRAM.read_text())
    (tmp_path / "task.cell.toml").write_text((ROOT / "programs" / "pickup_rod.cell.toml").read_text())

    def rp(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, timeout=120)

    assert rp("run", str(program), "-n", "10", "--seed", "3").returncode == 0
    assert (tmp_path / "task.calib.sqlite").exists()
    listed = rp("calib", "list", str(program))
    assert listed.returncode == 0 and "Distance" in listed.stdout and "Rotation" in listed.stdout
    shown = rp("calib", "show", str(program), "Distance")
    assert shown.returncode == 0 and "f_est(x)" in shown.stdout
    assert "last hit rate: " in shown.stdout and "of the last 10 executions that used it" in shown.stdout
    exported = rp("calib", "export", str(program), "--format", "json")
    assert json.loads(exported.stdout)["schema"] == "rplang.calibration/1"
    reref = rp("calib", "reref", str(program), "Rotation", "--seed", "3")
    assert reref.returncode == 0 and "Rotation: s_ref" in reref.stdout
    again = rp("run", str(program), "-n", "5", "--seed", "3")
    assert "continued after execution 10" in again.stdout
    assert rp("calib", "reset", str(program), "Distance").returncode == 0
    assert "Distance" not in rp("calib", "list", str(program)).stdout.split("archived")[0].split("\n", 2)[-1]
    fresh = rp("run", str(program), "-n", "2", "--fresh")
    assert fresh.returncode == 0 and "new calibration" in fresh.stdout  # numbered from 1 again, the old data archived
    assert "archived" in fresh.stderr
    missing = rp("calib", "show", str(program), "Nope")
    assert missing.returncode == 64 and "no mapping 'Nope'" in missing.stderr


def test_a_second_run_starts_where_the_first_one_ended() -> None:
    """10 pairs of seeds on one cell: the second run's first 10 executions against the first run's last 10."""
    import statistics
    import tempfile

    first_last, second_first, fresh_first = [], [], []
    for pair in range(10):
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / "s.sqlite"
            with Store(path) as store:
                first = paper(store, 100, seed=2 * pair + 1)
            with Store(path) as store:
                second = paper(store, 10, seed=2 * pair + 2)
        fresh = paper(None, 10, seed=2 * pair + 2)
        first_last += [bool(h) for h in hits(first, "Distance")[-10:]]
        second_first += [bool(h) for h in hits(second, "Distance")]
        fresh_first += [bool(h) for h in hits(fresh, "Distance")]
    # Equal in expectation (800 executions each way: 98.0 % and 97.8 %); 100 executions carry about ±2 % of noise.
    assert statistics.fmean(second_first) >= statistics.fmean(first_last) - 0.04
    assert statistics.fmean(second_first) >= statistics.fmean(fresh_first) + 0.2


@pytest.mark.parametrize("read_only", [False, True])
def test_a_directory_as_the_store_is_refused_by_the_header_check(tmp_path: Path, read_only: bool) -> None:
    """Every open reads the header first: a directory is a wrong command line there (exit 64), with no stat
    of its own in Store; nothing is written into the directory."""
    from rplang.errors import NotAFile

    with pytest.raises(NotAFile) as info:
        store_schema.check_header(tmp_path)
    assert info.value.exit_code == 64 and "calibration store" in info.value.message
    with pytest.raises(NotAFile):
        Store(tmp_path, read_only=read_only)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("command", ["list", "export"])
def test_an_empty_store_name_is_no_such_file_not_the_folder(capsys: pytest.CaptureFixture[str], command: str) -> None:
    """``rp calib list ''`` named the folder '.' a directory; an empty name is no file at all."""
    from rplang.cli import main

    assert main(["calib", command, ""]) == 64
    assert capsys.readouterr().err == "rp: error: cannot read the calibration store '': no such file\n"
