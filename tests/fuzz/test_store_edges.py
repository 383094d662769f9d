"""The store under attack (issue 21): concurrent writers, modified and bit-flipped files, a full disk, a
read-only store, and split runs that must equal one run bit for bit."""

from __future__ import annotations

import os
import random
import sqlite3
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from rplang import calib
from rplang.api import load, run
from rplang.backends.sim import SimBackend
from rplang.store import SCHEMA_VERSION, Store, StoreError, StoreWriteError

ROOT = Path(__file__).resolve().parents[2]
PROGRAM = ROOT / "programs" / "pickup_rod.rp"


def paper(store: Store | None, executions: int, seed: int = 4) -> None:
    run(load(PROGRAM, backend=SimBackend(seed=seed)), executions, out=lambda _: None, store=store)


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The bytes of a store after a few executions, closed cleanly (no -wal left)."""
    path = tmp_path_factory.mktemp("good") / "good.sqlite"
    with Store(path) as store:
        paper(store, 4)
    return path.read_bytes()


def rows(path: Path) -> dict[str, list[tuple[Any, ...]]]:
    db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
    try:
        return {
            "tuples": db.execute(
                "SELECT m.name, t.x, t.s, t.time, t.source, t.execution FROM tuples t "
                "JOIN mappings m ON m.id = t.mapping ORDER BY t.rowid"
            ).fetchall(),
            "mappings": db.execute("SELECT name, s_ref, s_ref_time, track_drift FROM mappings ORDER BY id").fetchall(),
            "executions": db.execute("SELECT number, clock, error FROM executions ORDER BY rowid").fetchall(),
            "hits": db.execute("SELECT mapping, execution, hit FROM hits ORDER BY rowid").fetchall(),
        }
    finally:
        db.close()


# ---- item 5: concurrent writers ---------------------------------------------------------------------------


def test_four_concurrent_runs_never_duplicate_or_interleave_executions(tmp_path: Path) -> None:
    path = tmp_path / "shared.sqlite"
    command = [sys.executable, "-m", "rplang", "run", str(PROGRAM), "-q", "-n", "25", "--store", str(path)]
    children = [
        subprocess.Popen([*command, "--seed", str(seed)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for seed in range(4)
    ]
    results = [(child.communicate(timeout=300), child.returncode) for child in children]
    for (_, err), code in results:
        assert code == 0 or (code == 65 and "store in use" in err), err
        assert "Traceback" not in err
    finished = sum(code == 0 for _, code in results)
    db = sqlite3.connect(path)
    numbers = [n for (n,) in db.execute("SELECT number FROM executions ORDER BY rowid")]
    per_run: dict[int, list[int]] = {}
    for run_id, number in db.execute("SELECT run, number FROM executions ORDER BY rowid"):
        per_run.setdefault(run_id, []).append(number)
    db.close()
    assert numbers == list(range(1, 25 * finished + 1))  # unique, and in the order they were committed
    for block in per_run.values():  # each run's executions one unbroken block: no interleaving
        assert block == list(range(block[0], block[0] + len(block)))


def test_a_store_held_by_a_run_is_in_use_for_a_second_writer(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rplang.store as store_module

    monkeypatch.setattr(store_module, "BUSY_TIMEOUT_S", 0.2)
    path = tmp_path / "s.sqlite"
    with Store(path):
        with pytest.raises(StoreError, match="store in use") as info:
            Store(path)
        assert str(path) in str(info.value)
        with Store(path, read_only=True) as looking:  # reading needs no lock
            assert looking.last_execution() == 0
    with Store(path):  # released on close
        pass


# ---- item 6: stores modified after they were written ---------------------------------------------------------


def _sql(*statements: str) -> Callable[[Path], None]:
    def damage(path: Path) -> None:
        db = sqlite3.connect(path)
        for statement in statements:
            db.execute(statement)
        db.commit()
        db.close()

    return damage


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[:-1])


MODIFIED: dict[str, Callable[[Path], None]] = {
    "user_version -1": _sql("PRAGMA user_version = -1"),
    "dropped column": _sql("DROP INDEX tuples_imported_by_time", "ALTER TABLE tuples DROP COLUMN source"),
    "text in s": _sql("UPDATE tuples SET s = 'abc' WHERE rowid = 1"),
    "spec not JSON": _sql("UPDATE mappings SET spec = '{not json'"),
    "spec without keys": _sql("UPDATE mappings SET spec = '{}'"),
    "frame of 2 values": _sql("UPDATE mappings SET frame = '[1, 2]'"),
    "dropped table": _sql("DROP TABLE executions"),
    "unknown tuple source": _sql("UPDATE tuples SET source = 'upfate' WHERE rowid = 1"),
    "orphan tuple": _sql("UPDATE tuples SET mapping = 99 WHERE rowid = 1"),
    "orphan hit": _sql("UPDATE hits SET mapping = 99 WHERE rowid = 1"),
    "text in execution of a hit": _sql("UPDATE hits SET execution = 'one' WHERE rowid = 1"),
    "unknown estimator": _sql("UPDATE mappings SET spec = json_set(spec, '$.estimator', 'iSotonic')"),
    "empty RANGE": _sql("UPDATE mappings SET spec = json_set(spec, '$.range', json('[5, -5]'))"),
    "text not UTF-8": _sql("UPDATE tuples SET source = CAST(X'A0' AS TEXT) WHERE rowid = 1"),
    "frame angle beyond the bound": _sql("UPDATE mappings SET frame = '[600, 0, 150, 0, 1e300, 0]'"),
    "one byte truncated": _truncate,
}


@pytest.mark.parametrize("name", sorted(MODIFIED))
def test_a_modified_store_is_refused_untouched(name: str, good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    MODIFIED[name](path)
    before = path.read_bytes()
    for read_only in (False, True):
        with pytest.raises(StoreError) as info:
            Store(path, read_only=read_only)
        assert str(path) in str(info.value) and info.value.exit_code == 65
        assert path.read_bytes() == before, "the file was modified"
        assert not Path(f"{path}-wal").exists() and not Path(f"{path}-shm").exists()


def test_the_cli_names_a_modified_store_and_exits_65(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    MODIFIED["user_version -1"](path)
    for args in (["run", str(PROGRAM), "-n", "1", "--store", str(path)], ["calib", "list", str(path)]):
        result = subprocess.run([sys.executable, "-m", "rplang", *args], capture_output=True, text=True, timeout=120)
        assert result.returncode == 65 and str(path) in result.stderr and "Traceback" not in result.stderr


def test_bit_flipped_stores_open_or_are_refused_never_a_foreign_exception(good: bytes, tmp_path: Path) -> None:
    rng = random.Random(21)  # 4,000 copies (seeds 7, 99) met 0 foreign exceptions
    outcomes = {"refused": 0, "read": 0}
    for i in range(100):
        data = bytearray(good)
        at = rng.randrange(len(data))
        data[at] ^= 1 << rng.randrange(8)
        path = tmp_path / f"flip{i}.sqlite"
        path.write_bytes(bytes(data))
        try:
            with Store(path, read_only=True) as store:
                calib.list_lines(store)
                calib.export_text(store, "json")
                for mapping in store.active():
                    calib.show_lines(store, mapping.name)
            with Store(path) as store:
                paper(store, 1)
        except StoreError as error:
            assert str(path) in str(error), f"byte {at}: {error}"
            outcomes["refused"] += 1
        else:
            outcomes["read"] += 1
    assert outcomes["refused"] > 0 and outcomes["read"] > 0, outcomes  # both kinds of copy were met


def test_a_full_disk_mid_run_is_a_clean_error_and_keeps_what_was_committed(tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    with Store(path) as store:
        paper(store, 3)
        pages = store._db.execute("PRAGMA page_count").fetchone()[0]
        store._db.execute(f"PRAGMA max_page_count = {pages}")  # the file may not grow: the disk is "full"
        with pytest.raises(StoreWriteError) as info:
            paper(store, 500)
        assert str(path) in str(info.value) and "disk is full" in str(info.value) and info.value.exit_code == 70
    with Store(path) as store:
        done = store.executions()
    assert done[:3] == [1, 2, 3] and done == list(range(1, len(done) + 1))


def test_a_new_store_on_a_full_disk_is_a_clean_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import rplang.store as store_module

    real = sqlite3.connect

    def full(*args: Any, **kwargs: Any) -> sqlite3.Connection:
        db = real(*args, **kwargs)
        db.execute("PRAGMA max_page_count = 1")
        return db

    monkeypatch.setattr(store_module.sqlite3, "connect", full)
    path = tmp_path / "new.sqlite"
    with pytest.raises(StoreError) as info:
        Store(path)
    assert str(path) in str(info.value) and "cannot create" in str(info.value)
    assert list(tmp_path.iterdir()) == []  # no half-made store, no temporary left


def test_a_read_only_store_is_refused_for_writing_and_read_for_looking(
    good: bytes, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Tests run as root, where chmod does not stop a write: the store sees the file as read-only through
    # os.access, as it would as another user; reading goes through SQLite's mode=ro, which cannot write.
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    real = os.access
    monkeypatch.setattr(os, "access", lambda where, mode: mode != os.W_OK and real(where, mode))
    with pytest.raises(StoreError, match="read-only") as info:
        Store(path)
    assert str(path) in str(info.value)
    with Store(path, read_only=True) as store:
        assert "Distance" in "\n".join(calib.list_lines(store))
        assert "Distance" in calib.export_text(store, "csv")
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.sqlite"]  # no -wal, no -shm


def test_rp_calib_list_and_export_write_nothing_beside_the_store(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    for args in (["list", str(path)], ["export", str(path), "--format", "json"]):
        result = subprocess.run(
            [sys.executable, "-m", "rplang", "calib", *args], capture_output=True, text=True, timeout=120
        )
        assert result.returncode == 0 and "Distance" in result.stdout, result.stderr
    assert path.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.sqlite"]


#: What schema 5 added (the snapshots and three indexes), undone to make an older store of a current one.
UNDO_SCHEMA_5 = (
    "DROP TABLE snapshots",
    "DROP INDEX executions_by_number",
    "DROP INDEX executions_by_clock",
    "DROP INDEX tuples_by_time",
)


#: What schema 7 changed (the tuples' time index for the imported ones'), undone: a store of version 6.
UNDO_SCHEMA_7 = ("DROP INDEX tuples_imported_by_time", "CREATE INDEX tuples_by_time ON tuples(time)")

#: What schema 6 (issue 17's n-D mappings) added, taken away again: a store of version 5.
UNDO_SCHEMA_6 = (
    *UNDO_SCHEMA_7,
    "DROP INDEX nd_tuples_by_mapping",
    "DROP TABLE nd_tuples",
    "ALTER TABLE mappings DROP COLUMN s_refs",
)


def test_a_version_6_store_is_migrated_and_goes_on_at_the_same_clock(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    with Store(path, read_only=True) as store:
        clock = store.last_clock()
    _sql(*UNDO_SCHEMA_7, "PRAGMA user_version = 6")(path)
    with Store(path) as store:
        assert store.last_clock() == clock and store.last_execution() == 4
        paper(store, 1)
        assert store.last_execution() == 5 and store.archived_count() == 0
    db = sqlite3.connect(path)
    indexes = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'index'")}
    assert "tuples_imported_by_time" in indexes and "tuples_by_time" not in indexes
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    db.close()


def test_a_version_5_store_is_migrated_and_keeps_its_tuples(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    _sql(*UNDO_SCHEMA_6, "PRAGMA user_version = 5")(path)
    with Store(path) as store:
        before = {m.name: m.tuples for m in store.active()}
        assert store.last_execution() == 4
        paper(store, 1)
        assert store.last_execution() == 5 and store.archived_count() == 0
        assert all(m.tuples[: len(before[m.name])] == before[m.name] for m in store.active())


def test_a_version_1_store_is_migrated(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    _sql(
        *UNDO_SCHEMA_6,
        "ALTER TABLE mappings DROP COLUMN track_drift",
        "ALTER TABLE mappings DROP COLUMN sensors",
        *UNDO_SCHEMA_5,
        "DROP TABLE hits",
        "PRAGMA user_version = 1",
    )(path)
    with Store(path) as store:
        assert store.last_execution() == 4
        paper(store, 1)
        assert store.last_execution() == 5


def test_a_version_3_store_is_migrated_and_records_hits_from_then_on(good: bytes, tmp_path: Path) -> None:
    from rplang.calib import last_hit_rate

    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    _sql(*UNDO_SCHEMA_6, *UNDO_SCHEMA_5, "DROP TABLE hits", "PRAGMA user_version = 3")(path)
    with Store(path, read_only=True) as store:  # read as it is: nothing recorded, nothing written
        distance = store.find("Distance")
        assert distance is not None and last_hit_rate(store, distance) == "last hit rate: none recorded yet"
    with Store(path) as store:
        before = {m.name: len(m.tuples) for m in store.active()}
        paper(store, 2)
        assert store.archived_count() == 0 and all(len(m.tuples) >= before[m.name] for m in store.active())
        rotation = store.find("Rotation")
        assert rotation is not None
        last = store.last_hits(rotation.id, 20)
        assert (last.executions, last.newest) == (2, 6)  # executions 5 and 6: the ones after the migration
    db = sqlite3.connect(path)
    assert db.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION  # migrated to the newest
    db.close()


def test_a_version_2_store_adopts_the_sensors_description_without_archiving(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    _sql(
        *UNDO_SCHEMA_6,
        "ALTER TABLE mappings DROP COLUMN sensors",
        *UNDO_SCHEMA_5,
        "DROP TABLE hits",
        "PRAGMA user_version = 2",
    )(path)
    with Store(path) as store:
        before = {m.name: len(m.tuples) for m in store.active()}
        paper(store, 1)
        after = {m.name: m for m in store.active()}
        assert store.archived_count() == 0
        assert all(len(after[name].tuples) >= count for name, count in before.items())
        assert after["Distance"].sensors is not None and after["Distance"].sensors["Sensor1"]["kind"] == "distance"


# ---- item 9: split runs equal one run ----------------------------------------------------------------------


def _split_equals_whole(tmp_path: Path, runs: int, executions: int) -> None:
    whole, split = tmp_path / "whole.sqlite", tmp_path / "split.sqlite"
    with Store(whole) as store:
        paper(store, runs * executions)
    for _ in range(runs):
        with Store(split) as store:
            paper(store, executions)
    a, b = rows(whole), rows(split)
    assert len(a["executions"]) == runs * executions
    for what in ("executions", "mappings", "tuples", "hits"):
        first = next((i for i, (p, q) in enumerate(zip(a[what], b[what], strict=True)) if p != q), None)
        assert first is None, f"{what} differ from row {first}: {a[what][first]} != {b[what][first]}"


def test_three_runs_equal_one_run_bit_for_bit(tmp_path: Path) -> None:
    _split_equals_whole(tmp_path, 3, 150)


@pytest.mark.slow
def test_three_thousand_executions_in_three_runs_equal_one_run(tmp_path: Path) -> None:
    _split_equals_whole(tmp_path, 3, 1000)


FULL_DISK_CHILD = """
import sqlite3, sys
from rplang import cli
real = sqlite3.connect
def connect(*args, **kwargs):  # every connection may grow the file by 2 pages: the disk fills mid-run
    db = real(*args, **kwargs)
    if str(args[0]) == sys.argv[-1]:  # the store opened for writing (not the read-only check's URI)
        pages = db.execute("PRAGMA page_count").fetchone()[0]
        db.execute(f"PRAGMA max_page_count = {pages + 2}")
    return db
sqlite3.connect = connect
sys.exit(cli.main(sys.argv[1:]))
"""


def test_the_cli_ends_a_run_on_a_full_disk_with_70(good: bytes, tmp_path: Path) -> None:
    path = tmp_path / "s.sqlite"
    path.write_bytes(good)
    args = ["run", str(PROGRAM), "-q", "-n", "400", "--store", str(path)]
    result = subprocess.run([sys.executable, "-c", FULL_DISK_CHILD, *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 70, result.stderr
    assert "disk is full" in result.stderr and str(path) in result.stderr and "Traceback" not in result.stderr
    with Store(path) as store:
        done = store.executions()
    assert len(done) > 4 and done == list(range(1, len(done) + 1))  # what was committed is kept, in order
