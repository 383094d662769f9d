"""The calibration store: S and s_ref outlive the process, in one SQLite file.

Learning spans many runs of a program, so every mapping's reference signal
and data set S are kept in a store — by default ``<program>.calib.sqlite``
beside the program. A second ``rp run`` continues where the first stopped:
the same execution numbering, the same S.

Durability: WAL mode, and a *group commit* — an execution's tuples, hits and
row commit together, as it ends if :data:`GROUP_COMMIT_S` (50 ms) have passed
since the last commit, else with a later execution's; :meth:`Store.flush`
(the session's at the run's end, on Ctrl-C and on an error; :meth:`close`)
commits the rest, and every other method flushes first, so the store's
commits keep the order of events. A group's rows go in as multi-row INSERTs
(:data:`ROWS_A_STATEMENT`), inside its one transaction. A process killed at any moment loses the
execution in progress and those finished since the last commit (at most
50 ms of work), never a committed one; the session tells ``on_execution``
of an execution only once it is committed. ``synchronous=NORMAL``: a commit
outlives the process; a power loss may roll back the commits since the last
checkpoint (docs/store.md). A file that is not SQLite, is
truncated or corrupt, comes from a newer schema, lacks a column or holds a
value of the wrong type is refused with a clear :class:`StoreError` and never
written to: every check (:func:`validate`) runs on a read-only connection
before the file is opened for writing, and before its journal mode is set.
Every SQLite failure afterwards (a full disk, a read-only file) is a
:class:`StoreError` naming the file, never a traceback.

One writer at a time: a store opened for writing holds an exclusive lock
(``flock`` on the file, beside SQLite's own locks) until it is closed, so
the executions of two runs never interleave. A second run waits for it
(:data:`BUSY_TIMEOUT_S`), then fails with "store in use". A store opened
``read_only`` (``rp calib list/show/export``) takes no lock and creates
no ``-wal`` or ``-shm`` file.

A big store: :meth:`Store.close` packs each mapping's tuples, once
:data:`SNAPSHOT_ROWS` were added since its last *snapshot*, into a new one
(x, s, time, execution, source as one BLOB with a CRC-32; schema 5). S is
loaded from the snapshots and the rows after them; the rows stay, so a
snapshot is only ever a copy of committed data (a crash before the cut
leaves it to the next close). Beyond :data:`~rplang.store_schema.FULL_CHECK_BYTES`
(1 MiB) :func:`validate` checks the small tables whole, the snapshots' CRCs, and
the rows of the growing tables (tuples, executions, hits, nd_tuples) written
since the last close of a writing run, which marks them checked.

What is kept, per mapping: its name, the *fingerprint* of what its data
depends on (sensor expression, reference pose, dimension), its whole
specification (JSON, for ``rp calib``), s_ref with its time, REFERENCE
TRACK's smoothed residual (so split runs learn as one run does), and every
tuple (x, s, time, source, execution), and each execution's hit (as the run's report judged it: the last
hit rate of ``rp calib`` and the editor's hover). Initial tuples (``INITIAL TABLE``) belong
to the program, not to the store. A mapping whose fingerprint changed is
*archived* (kept, marked, no longer used) and starts afresh; changes that
do not invalidate data (SNR, RANGE, estimator, …) keep it.

Schema versions: ``PRAGMA user_version``; :data:`MIGRATIONS` upgrades older
stores in place, a newer one is refused.
"""

from __future__ import annotations

import contextlib
import dataclasses
import fcntl
import functools
import hashlib
import json
import os
import sqlite3
import time
from array import array
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from itertools import chain
from pathlib import Path
from typing import TYPE_CHECKING, Any, ParamSpec, TypeVar, overload

from rplang.engine.record import DataTuple, NdTuple
from rplang.engine.spec import DEFAULT_FRAME, MappingSpec, spec_to_json
from rplang.errors import RpError
from rplang.geometry import Pose
from rplang.records import record
from rplang.store_schema import (
    BUSY_TIMEOUT_S,
    MIGRATIONS,
    SCHEMA_VERSION,
    StoreError,
    StoreWriteError,
    Unpacked,
    check_header,
    check_writable,
    mark_checked,
    open_read_only,
    pack_snapshot,
    read_mapping,
    read_sensors,
    read_vector,
    snapshot_columns,
    statements,
    unpack_snapshot,
    validate,
)

if TYPE_CHECKING:
    from rplang.binding import GrowingTuples, TupleSpan

__all__ = ["BUSY_TIMEOUT_S", "SCHEMA_VERSION", "HitRate", "Store", "StoreError", "StoreWriteError", "StoredMapping"]

_LOCK_POLL_S = 0.05
#: A store's close packs a mapping's tuples into a snapshot once this many were added since its last one.
SNAPSHOT_ROWS = 4096
#: Group commit: an execution is committed as it ends if this many seconds (wall clock) have passed since the last
#: commit, else with a later one (so at most this much finished work is ever uncommitted; a real cell's executions
#: take seconds, so each is committed as it ends).
GROUP_COMMIT_S = 0.05

P = ParamSpec("P")
R = TypeVar("R")

#: A mapping's snapshotted S as columns: x, s, time, execution, and the source codes (indices of SOURCES).
Packed = Unpacked

#: Each sensor a mapping reads, by name: its kind, characteristic, unit, mount and serial (SensorInfo.description).
SensorDescriptions = Mapping[str, Mapping[str, str]]


@dataclass
class StoredMapping:
    """One active mapping as the store holds it."""

    id: int
    name: str
    spec: MappingSpec
    frame: Pose
    s_ref: float | None
    s_ref_time: float | None
    tuples: Sequence[DataTuple]  # a StoredTuples as loaded; a list for a new mapping
    created: float = 0.0  # Unix time the mapping was first stored
    track_drift: float = 0.0  # REFERENCE TRACK: the smoothed residual at the last committed execution
    sensors: SensorDescriptions | None = None  # each sensor it reads, as the backend described it
    nd_tuples: list[NdTuple] = dataclasses.field(
        default_factory=list
    )  # an n-D mapping's tuples (its ``tuples`` are none)
    s_refs: tuple[float, ...] | None = None  # an n-D mapping's s_ref, one per sensor expression


class StoredTuples(Sequence[DataTuple]):
    """A mapping's S as loaded: its snapshots' columns, then the rows after them (:class:`DataTuple` on demand).

    :meth:`packed` hands the columns over whole, so that restoring S (``DataSet.extend``) copies arrays instead
    of making a tuple per row.
    """

    def __init__(self, packed: Packed | None, rows: list[DataTuple]) -> None:
        self._packed = packed
        self._count = len(packed[0]) if packed is not None else 0
        self.rows = rows

    def packed(self) -> Packed | None:
        """(x, s, time, execution, source codes) of the snapshots; None if there is none."""
        return self._packed

    def __len__(self) -> int:
        return self._count + len(self.rows)

    @overload
    def __getitem__(self, i: int) -> DataTuple: ...
    @overload
    def __getitem__(self, i: slice) -> list[DataTuple]: ...
    def __getitem__(self, i: int | slice) -> DataTuple | list[DataTuple]:
        if isinstance(i, slice):
            return [self[k] for k in range(*i.indices(len(self)))]
        if not -len(self) <= i < len(self):
            raise IndexError(i)
        i %= len(self)
        if i >= self._count:
            return self.rows[i - self._count]
        assert self._packed is not None
        from rplang.engine.dataset import SOURCES

        x, s, time_, execution, source = self._packed
        return DataTuple(x[i], s[i], time_[i], SOURCES[source[i]], execution[i])

    def __iter__(self) -> Iterator[DataTuple]:
        if self._packed is not None:
            from rplang.engine.dataset import SOURCES

            x, s, time_, execution, source = self._packed
            for row in zip(x, s, time_, [SOURCES[c] for c in source], execution, strict=True):
                yield DataTuple._make(row)
        yield from self.rows

    def __eq__(self, other: object) -> bool:
        """Equal to any sequence of the same tuples, as the list it replaces was."""
        if not isinstance(other, Sequence) or len(other) != len(self):
            return False
        return all(a == b for a, b in zip(self, other, strict=True))

    __hash__ = None  # type: ignore[assignment]  # mutable in spirit, as a list: not hashable


@record(slots=True)
class _Pending:
    """One execution as :meth:`Store.commit_execution` was given it, queued until the group's commit (a slotted
    record: made once an execution, its fields set through the slots, ~0.4 µs, not the frozen dataclass's ~1.2)."""

    hits: list[tuple[int, bool]]  # (mapping id, hit)
    tuples: list[tuple[int, DataTuple]]  # (mapping id, tuple)
    spans: list[tuple[int, GrowingTuples, int, int, int]]  # (mapping id, S, start, stop, S's generation then)
    nd_tuples: list[tuple[int, NdTuple]]  # (mapping id, tuple)
    track_drift: list[tuple[int, float]]  # (mapping id, residual)
    execution: tuple[int, int, float, str | None]  # its row: run, number, clock, error


def _tuple_rows(batch: list[_Pending]) -> list[tuple[object, ...]]:
    """The group's rows of the tuples table, in the order of its executions: each one's ``tuples``, then its spans.

    A span's tuples are read now, each S once from the first tuple the group's spans name (``since``: its
    columns read at once), not once an execution. That they are the tuples the execution added rests on S
    only growing meanwhile (:class:`~rplang.engine.dataset.DataSet` is append-only; only ``clear``, which no
    run calls, makes a new generation): checked, so a cleared S fails loudly, never stores other tuples.
    """
    first: dict[int, tuple[GrowingTuples, int]] = {}
    for p in batch:
        for _, data, start, _, _ in p.spans:  # one S's spans come in order, back to back: its first is the start
            first.setdefault(id(data), (data, start))
    read = {key: (start, data.since(start)) for key, (data, start) in first.items()}
    rows: list[tuple[object, ...]] = []
    for p in batch:
        rows.extend([(m, *t) for m, t in p.tuples])
        for m, data, start, stop, _ in p.spans:
            base, tuples = read[id(data)]
            rows.extend([(m, *t) for t in tuples[start - base : stop - base]])
    return rows


def _refuse_cleared(batch: Sequence[_Pending]) -> None:
    """A RuntimeError if an S a span of ``batch`` reads was cleared since it was queued (its tuples are gone: no
    run clears one, so this is a bug, said once — the group is not queued again)."""
    for p in batch:
        for _, data, start, stop, generation in p.spans:
            if data.generation != generation:
                raise RuntimeError(f"a data set was cleared with {stop - start} of its tuples queued for the store")


#: The columns a group commit inserts into, by table, in the order of its rows.
_COLUMNS = {
    "hits": ("mapping", "execution", "hit"),
    "tuples": ("mapping", "x", "s", "time", "source", "execution"),
    "nd_tuples": ("mapping", "x", "s", "time", "source", "execution"),
    "executions": ("run", "number", "clock", "error"),
}
#: Rows one INSERT of a group commit carries (a multi-row VALUES), the rest of a group's rows one a statement: a
#: statement a row costs SQLite's step, reset and halt and the GIL released and taken around it, for each row —
#: a third of SQLite's part of the flush (callgrind, `ESTIMATOR linear`'s run: the flush 64 k -> 49 k instructions an
#: execution, with the rows now made in it; one transaction all the same).
ROWS_A_STATEMENT = 32


@functools.cache
def _insert_sql(table: str, rows: int) -> str:
    columns = _COLUMNS[table]
    values = "(" + ", ".join("?" * len(columns)) + ")"
    return f"INSERT INTO {table} ({', '.join(columns)}) VALUES " + ", ".join([values] * rows)


def _insert(db: sqlite3.Connection, table: str, rows: Sequence[Sequence[object]]) -> None:
    """Insert ``rows`` in order: :data:`ROWS_A_STATEMENT` at a time, then the rest one by one (two statements a
    table, each prepared once: the connection's cache keeps them)."""
    whole = len(rows) - len(rows) % ROWS_A_STATEMENT
    if whole:
        chunks = range(0, whole, ROWS_A_STATEMENT)
        flat = [list(chain.from_iterable(rows[i : i + ROWS_A_STATEMENT])) for i in chunks]
        db.executemany(_insert_sql(table, ROWS_A_STATEMENT), flat)
    if whole < len(rows):
        db.executemany(_insert_sql(table, 1), rows[whole:])


@dataclass(frozen=True)
class HitRate:
    """A mapping's recorded hits: ``hits`` of its last ``executions`` judged ones, the newest numbered ``newest``."""

    hits: int
    executions: int
    newest: int | None

    @property
    def rate(self) -> float | None:
        return self.hits / self.executions if self.executions else None


def fingerprint(spec: MappingSpec, frame: Pose) -> str:
    """What a mapping's data depends on: sensor expression, reference pose, dimension."""
    key: dict[str, Any] = {
        "sensors": [[n, k] for n, k in spec.sensors.terms],
        "position": [spec.position, [round(v, 6) for v in frame.values()]],
        "dimension": [spec.kind, spec.axis],
    }
    if spec.is_nd:  # added only for an n-D mapping, so 1-D mappings keep their key
        key["signals"] = [[[n, k] for n, k in signal.terms] for signal in spec.signals]
        key["dimensions"] = [list(d) for d in spec.dimensions]
    if spec.frame != DEFAULT_FRAME:  # added only when set, so the stores of tool-frame mappings keep their key
        key["frame"] = spec.frame
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]


def _why_changed(old: dict[str, Any], spec: MappingSpec, old_frame: Pose, frame: Pose) -> str:
    changes = []
    if old.get("sensors") != [[n, k] for n, k in spec.sensors.terms]:
        changes.append("SENSORS")
    if old.get("position") != spec.position or not old_frame.close_to(frame):
        changes.append("POSITION")
    if (old.get("kind"), old.get("axis"), old.get("frame", DEFAULT_FRAME)) != (spec.kind, spec.axis, spec.frame):
        changes.append("DIMENSION")
    return ", ".join(changes) or "its reference"


def _sensor_change(old: SensorDescriptions | None, new: SensorDescriptions | None) -> str | None:
    """Which sensor changed how, in words ("the sensor Sensor1's characteristic (gp2d12 … -> linear …)"), or None.

    Only what both sides describe is compared: a store written before sensors were described (None), or a
    backend that leaves a field empty (it cannot tell), contradicts nothing.
    """
    if old is None or new is None:
        return None
    for name in sorted(set(old) & set(new)):
        before, after = old[name], new[name]
        for field in ("kind", "characteristic", "unit", "mount", "serial"):
            was, now = before.get(field, ""), after.get(field, "")
            if was and now and was != now:
                return f"the sensor {name}'s {field} ({was} -> {now})"
    return None


def _described(old: SensorDescriptions | None, new: SensorDescriptions | None) -> SensorDescriptions | None:
    """The descriptions to keep: what ``new`` says, and what only ``old`` said where ``new`` says nothing."""
    if old is None or new is None:
        return new if new is not None else old
    kept = {name: dict(d) for name, d in old.items()}
    for name, d in new.items():
        kept.setdefault(name, {}).update({field: value for field, value in d.items() if value})
    return kept


def _sensors_json(sensors: SensorDescriptions | None) -> str | None:
    if sensors is None:
        return None
    return json.dumps({name: dict(d) for name, d in sensors.items()}, sort_keys=True)


def _guarded(method: Callable[P, R]) -> Callable[P, R]:
    """Any SQLite failure inside a store method becomes one error naming the file (see :func:`_failure`); the
    method sees the store with every queued execution committed (:meth:`Store.flush` first)."""

    @functools.wraps(method)
    def guarded(*args: P.args, **kwargs: P.kwargs) -> R:
        store = args[0]
        assert isinstance(store, Store)
        store.flush()
        try:
            return method(*args, **kwargs)
        except (sqlite3.Error, UnicodeDecodeError) as error:
            raise _failure(store.path, error) from None

    return guarded


class Store:
    """An open calibration store. Use as a context manager, or call :meth:`close`.

    For writing (the default) a missing store is created, and the store is
    locked for this process until :meth:`close`; ``read_only`` opens an
    existing store without a lock and without writing a byte beside it.
    """

    def __init__(self, path: str | Path, *, read_only: bool = False) -> None:
        self.path = Path(path)
        self.read_only = read_only
        self._lock: int | None = None
        self._checked: dict[int, Unpacked] = {}  # the snapshots validate checked, unpacked, until S is loaded
        self._pending: list[_Pending] = []  # executions queued for the group's commit (commit_execution)
        self._joined = False  # inside all_or_nothing: every write joins its one transaction
        self._committed_at = time.monotonic()
        if read_only:
            check_header(self.path)
            self._db = open_read_only(self.path)
            try:
                self._checked = validate(self._db, self.path)
            except BaseException:
                self._db.close()
                raise
            return
        if not self.path.exists():
            _create(self.path)
        check_header(self.path)
        check_writable(self.path)
        self._lock = _lock(self.path)
        try:
            check = open_read_only(self.path)
            try:
                self._checked = validate(check, self.path)  # under the lock: no other writer until close
            finally:
                check.close()
            self._open_for_writing()
        except BaseException:
            os.close(self._lock)
            raise

    def _open_for_writing(self) -> sqlite3.Connection:
        """The writing connection, on a file that has passed :func:`validate` (only then is WAL switched on)."""
        try:
            self._db = sqlite3.connect(self.path, timeout=BUSY_TIMEOUT_S, isolation_level=None)
        except sqlite3.Error as error:
            raise _failure(self.path, error) from None
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # a commit survives a crash of the process (docs/store.md)
            self._db.execute("PRAGMA foreign_keys=ON")
            self._migrate()
        except sqlite3.Error as error:
            self._db.close()
            raise _failure(self.path, error) from None
        except BaseException:
            self._db.close()
            raise
        return self._db

    # ---- opening
    def _migrate(self) -> None:
        """Bring the schema up to :data:`SCHEMA_VERSION`, one migration per transaction.

        The version is read under the write lock, so two runs opening a new store at once do not both create it.
        """
        while True:
            with self._transaction():
                version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
                if version > SCHEMA_VERSION:
                    raise StoreError(
                        f"{self.path}: the store is from a newer rplang (schema {version}, "
                        f"this one reads {SCHEMA_VERSION})"
                    )
                if version == SCHEMA_VERSION:
                    return
                for statement in statements(MIGRATIONS[version]):
                    self._db.execute(statement)
                self._db.execute(f"PRAGMA user_version = {version + 1}")

    def close(self) -> None:
        """Commit the queued executions and cut the snapshots that are due (a store opened for writing), close the
        connection, then release the run lock (in this order: closing any descriptor of the file drops SQLite's
        POSIX locks, so the lock's descriptor outlives the connection). A failing commit is raised after that."""
        try:
            if not self.read_only:
                self.flush()
                self._cut_snapshots()
        finally:
            self._db.close()
            if self._lock is not None:
                os.close(self._lock)
                self._lock = None

    def __enter__(self) -> Store:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        if kind is None:
            self.close()
            return
        with contextlib.suppress(RpError):  # the error on its way out says more than a failing commit would
            self.close()

    def _transaction(self) -> contextlib.AbstractContextManager[None]:
        """A write transaction, after the queued executions' (the store's commits keep the order of events); inside
        :meth:`all_or_nothing`, that one (which flushed as it began)."""
        if self._joined:
            return contextlib.nullcontext()
        self.flush()
        return _Transaction(self._db, self.path)

    @contextlib.contextmanager
    def all_or_nothing(self) -> Iterator[None]:
        """One transaction for every write made inside (``rp calib import``): they commit together at the end, and
        an error anywhere (or Ctrl-C) rolls back all of them. Not for a run's executions, which commit as they go."""
        with self._transaction():
            joined, self._joined = self._joined, True  # (one inside another joins it, and leaves it open)
            try:
                yield
            finally:
                self._joined = joined

    # ---- runs and executions
    @_guarded
    def begin_run(self, program: str, cell: str | None, seed: int | None, backend: str) -> int:
        with self._transaction():
            cursor = self._db.execute(
                "INSERT INTO runs (program, cell, seed, backend, started) VALUES (?, ?, ?, ?, ?)",
                (program, cell, seed, backend, time.time()),
            )
        assert cursor.lastrowid is not None
        return cursor.lastrowid

    def _since(self) -> int:
        """The row after which the current calibration's executions start (0, or where the last --fresh was)."""
        row = self._db.execute("SELECT value FROM meta WHERE key = 'fresh_after'").fetchone()
        return int(row[0]) if row else 0

    @_guarded
    def last_execution(self) -> int:
        """The number of the current calibration's last committed execution (0 for a new one)."""
        query = "SELECT COALESCE(MAX(number), 0) FROM executions WHERE rowid > ?"
        return int(self._db.execute(query, (self._since(),)).fetchone()[0])

    @_guarded
    def last_clock(self) -> float:
        """The calibration clock at the end of the last committed execution, or at the newest tuple or s_ref.

        A run's tuples commit with their execution's row, whose clock is at least their time: of the tuples only
        the imported ones are looked at (an index of their own, schema 7).
        """
        row = self._db.execute(
            "SELECT MAX(t) FROM (SELECT MAX(clock) AS t FROM executions UNION ALL SELECT MAX(time) FROM tuples "
            "WHERE source = 'import' UNION ALL SELECT MAX(time) FROM nd_tuples UNION ALL SELECT MAX(s_ref_time) "
            "FROM mappings)"
        ).fetchone()
        return float(row[0]) if row[0] is not None else 0.0

    def commit_execution(
        self,
        run: int,
        number: int,
        clock: float,
        tuples: Iterable[tuple[int, DataTuple]],
        error: str | None = None,
        track_drift: Iterable[tuple[int, float]] = (),
        hits: Iterable[tuple[int, bool]] = (),
        nd_tuples: Iterable[tuple[int, NdTuple]] = (),
        spans: Iterable[TupleSpan] = (),
    ) -> None:
        """One execution: its new tuples (each with its mapping's id), n-D tuples alike, the mappings' REFERENCE
        TRACK residuals (mapping id, residual), its hits (mapping id, hit) and its row — committed together, in
        the transaction of a group commit (the module docstring): now if :data:`GROUP_COMMIT_S` have passed
        since the last commit, else with the next execution's or at :meth:`flush`. :attr:`pending` says which.
        ``spans``: more new tuples, as spans of their S (:data:`~rplang.binding.TupleSpan`), after ``tuples``
        and read at the flush, each S once for the whole group (:func:`_tuple_rows`).
        """
        # Queued as given (copied: the caller's lists may change); the rows are made at the flush, one pass a
        # table over the whole group, not five small ones an execution.
        kept = [(m, data, start, stop, data.generation) for m, data, start, stop in spans]
        pending = _Pending(
            list(hits), list(tuples), kept, list(nd_tuples), list(track_drift), (run, number, clock, error)
        )
        self._pending.append(pending)  # one append: an execution is queued whole or not at all (Ctrl-C)
        if time.monotonic() - self._committed_at >= GROUP_COMMIT_S:
            self.flush()

    @property
    def pending(self) -> int:
        """How many executions :meth:`commit_execution` has queued that are not committed yet."""
        return len(self._pending)

    def flush(self) -> None:
        """Commit the queued executions, in one transaction. A failure is a :class:`StoreError` (what was committed
        before stays; the group is not committed); Ctrl-C keeps the group queued for the commit that follows."""
        if not self._pending:
            return
        batch, self._pending = self._pending, []
        _refuse_cleared(batch)
        try:
            with _Transaction(self._db, self.path):
                db = self._db
                _insert(db, "hits", [(m, p.execution[1], int(hit)) for p in batch for m, hit in p.hits])
                _insert(db, "tuples", _tuple_rows(batch))
                _insert(
                    db,
                    "nd_tuples",
                    [(m, _json(t.x), _json(t.s), t.time, t.source, t.execution) for p in batch for m, t in p.nd_tuples],
                )
                drift = {id_: value for p in batch for id_, value in p.track_drift}  # the newest residual wins
                db.executemany(
                    "UPDATE mappings SET track_drift = ? WHERE id = ?", [(v, id_) for id_, v in drift.items()]
                )
                _insert(db, "executions", [p.execution for p in batch])
        except RpError:  # the store failed: this group is not committed, and the run ends (exit 70)
            raise
        except BaseException:  # Ctrl-C: kept for the commit that follows, unless it landed after the COMMIT
            if not self._holds(batch[-1].execution):
                self._pending[:0] = batch
            raise
        self._committed_at = time.monotonic()

    def _holds(self, execution: tuple[int, int, float, str | None]) -> bool:
        """Whether the store holds this execution row already; False when it cannot tell."""
        with contextlib.suppress(sqlite3.Error):
            query = "SELECT 1 FROM executions WHERE rowid > ? AND run = ? AND number = ?"
            return self._db.execute(query, (self._since(), *execution[:2])).fetchone() is not None
        return False

    @_guarded
    def executions(self) -> list[int]:
        """The numbers of the current calibration's committed executions, in order."""
        query = "SELECT number FROM executions WHERE rowid > ? ORDER BY number"
        return [int(r[0]) for r in self._db.execute(query, (self._since(),))]

    @_guarded
    def last_hits(self, mapping_id: int, window: int) -> HitRate:
        """The mapping's hits over its newest ``window`` executions that had a hit value (the report's last 20)."""
        if not self._records_hits:  # a store of schema 3 or older opened read-only: not migrated, no hits
            return HitRate(0, 0, None)
        rows = self._db.execute(
            "SELECT hit, execution FROM hits WHERE mapping = ? ORDER BY rowid DESC LIMIT ?", (mapping_id, window)
        ).fetchall()
        return HitRate(sum(int(r[0]) for r in rows), len(rows), int(rows[0][1]) if rows else None)

    @functools.cached_property
    def _records_hits(self) -> bool:
        return (
            self._db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'hits'").fetchone()
            is not None
        )

    # ---- mappings
    @_guarded
    def active(self) -> list[StoredMapping]:
        rows = self._db.execute("SELECT id FROM mappings WHERE archived = 0 ORDER BY id").fetchall()
        return [self._load(int(r[0])) for r in rows]

    @_guarded
    def find(self, name: str) -> StoredMapping | None:
        row = self._db.execute("SELECT id FROM mappings WHERE name = ? AND archived = 0", (name,)).fetchone()
        return self._load(int(row[0])) if row else None

    def _load(self, mapping_id: int) -> StoredMapping:
        name, spec, frame, s_ref, s_ref_time, created, drift, sensors = self._db.execute(
            "SELECT name, spec, frame, s_ref, s_ref_time, created, track_drift, sensors FROM mappings WHERE id = ?",
            (mapping_id,),
        ).fetchone()
        packed, after = self._snapshots(mapping_id)
        # SQLite converts (validate checked the types): a Python conversion per value was half of opening a big store.
        rows = self._db.execute(
            "SELECT CAST(x AS REAL), CAST(s AS REAL), CAST(time AS REAL), source, execution FROM tuples "
            "WHERE mapping = ? AND rowid > ? ORDER BY rowid",
            (mapping_id, after),
        )
        tuples = StoredTuples(packed, list(map(DataTuple._make, rows)))
        spec_, pose = read_mapping(spec, frame)
        described = read_sensors(sensors)
        stored = StoredMapping(
            mapping_id, name, spec_, pose, s_ref, s_ref_time, tuples, created, float(drift), described
        )
        if spec_.is_nd:
            self._load_nd(stored)
        return stored

    def _load_nd(self, stored: StoredMapping) -> None:
        """An n-D mapping's tuples and s_ref, each vector checked for its length (a damaged one is refused)."""
        n, m = len(stored.spec.dimensions), len(stored.spec.signals)
        where = f"mapping {stored.id}"
        try:
            (s_refs,) = self._db.execute("SELECT s_refs FROM mappings WHERE id = ?", (stored.id,)).fetchone()
            stored.s_refs = None if s_refs is None else read_vector(s_refs, m)
            query = "SELECT rowid, x, s, CAST(time AS REAL), source, execution FROM nd_tuples WHERE mapping = ?"
            for rowid, x, s, when, source, execution in self._db.execute(query + " ORDER BY rowid", (stored.id,)):
                where = f"nd_tuples row {rowid}"
                stored.nd_tuples.append(NdTuple(read_vector(x, n), read_vector(s, m), when, source, execution))
        except (ValueError, TypeError) as error:
            raise StoreError(
                f"{self.path}: the calibration store is damaged ({where}: {error}); it was left untouched"
            ) from None

    def _snapshots(self, mapping_id: int) -> tuple[Packed | None, int]:
        """The mapping's snapshots joined (checked against their checksums), and the rowid they end at."""
        if not self._db.execute("SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'snapshots'").fetchone():
            return None, 0  # a store of schema 4 or older, opened read-only (not migrated)
        query = "SELECT rowid, last_row FROM snapshots WHERE mapping = ? ORDER BY last_row"
        found = self._db.execute(query, (mapping_id,)).fetchall()
        if not found:
            return None, 0
        parts = []
        for rowid, _ in found:
            unpacked = self._checked.pop(rowid, None) or self._unpack(rowid)
            if unpacked is None:
                raise StoreError(f"{self.path}: the calibration store is damaged (a snapshot of mapping "
                                 f"{mapping_id} fails its checksum); it was left untouched")  # fmt: skip
            parts.append(unpacked)
        if len(parts) == 1:
            return parts[0], int(found[-1][1])
        x, s, time_, execution, source = (memoryview(b"".join(column)) for column in zip(*parts, strict=True))
        return (x.cast("d"), s.cast("d"), time_.cast("d"), execution.cast("q"), source), int(found[-1][1])

    def _unpack(self, rowid: int) -> Unpacked | None:
        """A snapshot validate did not see (cut since: a read-only store), checked against its checksum."""
        count, checksum = self._db.execute("SELECT count, checksum FROM snapshots WHERE rowid = ?", (rowid,)).fetchone()
        return unpack_snapshot(snapshot_columns(self._db, rowid), count, checksum)

    def _cut_snapshots(self) -> None:
        """Pack each active mapping's tuples since its last snapshot into a new one, once there are
        :data:`SNAPSHOT_ROWS`; and mark every row as checked (this process checked or wrote them all), so that the
        next open of a big store checks only the rows written after this close.

        An optimisation only: the rows stay, so a cut that fails (a full disk) loses nothing, and is tried again
        at the next close.
        """
        with contextlib.suppress(sqlite3.Error, RpError), self._transaction():
            for (mapping_id,) in self._db.execute("SELECT id FROM mappings WHERE archived = 0").fetchall():
                (after,) = self._db.execute(
                    "SELECT COALESCE(MAX(last_row), 0) FROM snapshots WHERE mapping = ?", (mapping_id,)
                ).fetchone()
                (due,) = self._db.execute(
                    "SELECT COUNT(*) FROM tuples WHERE mapping = ? AND rowid > ?", (mapping_id, after)
                ).fetchone()
                if due >= SNAPSHOT_ROWS:
                    self._cut(mapping_id, int(after))
            mark_checked(self._db)

    def _cut(self, mapping_id: int, after: int) -> None:
        from rplang.engine.dataset import SOURCES

        codes = {name: i for i, name in enumerate(SOURCES)}
        rows = self._db.execute(
            "SELECT rowid, CAST(x AS REAL), CAST(s AS REAL), CAST(time AS REAL), execution, source FROM tuples "
            "WHERE mapping = ? AND rowid > ? ORDER BY rowid",
            (mapping_id, after),
        ).fetchall()
        rowid, x, s, time_, execution, source = zip(*rows, strict=True)
        columns, checksum = pack_snapshot(
            array("d", x), array("d", s), array("d", time_), array("q", execution), bytes(codes[c] for c in source)
        )
        self._db.execute(
            "INSERT INTO snapshots (mapping, last_row, count, columns, checksum) VALUES (?, ?, ?, ?, ?)",
            (mapping_id, rowid[-1], len(rows), columns, checksum),
        )

    @_guarded
    def open_mapping(
        self, spec: MappingSpec, frame: Pose, sensors: SensorDescriptions | None = None
    ) -> tuple[StoredMapping, str | None]:
        """The active mapping for ``spec`` (created if new); a warning if its old data had to be archived.

        ``sensors`` describes the sensors it reads (kind, characteristic, unit, mount, serial); when a stored
        description differs, the data was learnt with another sensor and is archived, as for a new POSITION.
        """
        warning = None
        current = self.find(spec.name)
        if current is not None:
            sensor_change = _sensor_change(current.sensors, sensors)
            if fingerprint(current.spec, current.frame) == fingerprint(spec, frame) and sensor_change is None:
                current.spec, current.sensors = spec, _described(current.sensors, sensors)
                self._update_spec(current.id, spec, current.sensors)
                return current, None
            old = spec_to_json(current.spec)
            what = sensor_change or _why_changed(old, spec, current.frame, frame)
            count = len(current.tuples)
            warning = (
                f"mapping {spec.name}: {what} changed since the stored calibration; its {count} "
                f"tuple{'s' if count != 1 else ''} and s_ref are archived in {self.path} and calibration starts afresh"
            )
            self.archive(spec.name)
        with self._transaction():
            cursor = self._db.execute(
                "INSERT INTO mappings (name, fingerprint, spec, frame, created, sensors) VALUES (?, ?, ?, ?, ?, ?)",
                (
                    spec.name,
                    fingerprint(spec, frame),
                    json.dumps(spec_to_json(spec)),
                    json.dumps(frame.values()),
                    time.time(),
                    _sensors_json(sensors),
                ),
            )
        assert cursor.lastrowid is not None
        created = StoredMapping(cursor.lastrowid, spec.name, spec, frame, None, None, [], time.time(), sensors=sensors)
        return created, warning

    def _update_spec(self, mapping_id: int, spec: MappingSpec, sensors: SensorDescriptions | None) -> None:
        with self._transaction():
            self._db.execute(
                "UPDATE mappings SET spec = ?, sensors = ? WHERE id = ?",
                (json.dumps(spec_to_json(spec)), _sensors_json(sensors), mapping_id),
            )

    @_guarded
    def save_reference(self, mapping_id: int, s_ref: float, when: float) -> None:
        with self._transaction():
            self._db.execute("UPDATE mappings SET s_ref = ?, s_ref_time = ? WHERE id = ?", (s_ref, when, mapping_id))

    @_guarded
    def save_references(self, mapping_id: int, s_ref: Sequence[float], when: float) -> None:
        """An n-D mapping's s_ref, one value per sensor expression (the first also in ``s_ref``)."""
        with self._transaction():
            self._db.execute(
                "UPDATE mappings SET s_ref = ?, s_refs = ?, s_ref_time = ? WHERE id = ?",
                (s_ref[0], _json(list(s_ref)), when, mapping_id),
            )

    @_guarded
    def add_tuples(self, mapping_id: int, tuples: Sequence[DataTuple]) -> None:
        with self._transaction():
            _insert(self._db, "tuples", [(mapping_id, *t) for t in tuples])

    @_guarded
    def archive(self, name: str | None = None) -> int:
        """Archive one mapping, or all of them (a fresh calibration, numbered from 1 again). Returns how many.

        Archived data stays in the file, marked, and is no longer used.
        """
        with self._transaction():
            if name is None:
                self._db.execute(
                    "INSERT OR REPLACE INTO meta (key, value) VALUES ('fresh_after', "
                    "(SELECT COALESCE(MAX(rowid), 0) FROM executions))"
                )
                cursor = self._db.execute("UPDATE mappings SET archived = 1 WHERE archived = 0")
            else:
                cursor = self._db.execute("UPDATE mappings SET archived = 1 WHERE archived = 0 AND name = ?", (name,))
        return cursor.rowcount

    @_guarded
    def archived_count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM mappings WHERE archived = 1").fetchone()[0])


class _Transaction:
    """BEGIN IMMEDIATE … COMMIT, rolled back on any error; every SQLite failure a :class:`StoreError`."""

    def __init__(self, db: sqlite3.Connection, path: Path) -> None:
        self.db, self.path = db, path

    def __enter__(self) -> None:
        try:
            self.db.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as error:
            raise _failure(self.path, error) from None

    def __exit__(self, kind: object, error: object, tb: object) -> None:
        if kind is None:
            try:
                self.db.execute("COMMIT")
                return
            except sqlite3.Error as failure:
                self._rollback()
                raise _failure(self.path, failure) from None
        self._rollback()
        if isinstance(error, sqlite3.Error):  # a statement of the transaction failed
            raise _failure(self.path, error) from None

    def _rollback(self) -> None:
        if self.db.in_transaction:  # SQLite may have rolled back by itself (a full disk)
            with contextlib.suppress(sqlite3.Error):
                self.db.execute("ROLLBACK")


def _failure(path: Path, error: sqlite3.Error | UnicodeDecodeError) -> RpError:
    """One clear message per kind of SQLite failure, naming the store."""
    text = str(error)
    if "locked" in text or "busy" in text:
        return _in_use(path)
    if "full" in text:
        return StoreWriteError(
            f"{path}: cannot write the calibration store: the disk is full ({text}); "
            "the executions committed before are kept"
        )
    if "readonly" in text or "read-only" in text:
        return StoreError(f"{path}: the calibration store is read-only ({text}); a run needs to write it")
    if isinstance(error, sqlite3.OperationalError):
        return StoreWriteError(f"{path}: cannot use the calibration store ({text})")
    return StoreError(f"{path}: the calibration store is damaged ({text})")


def _in_use(path: Path) -> StoreError:
    return StoreError(f"{path}: store in use by another run (waited {BUSY_TIMEOUT_S:g} s); try again when it ends")


def _lock(path: Path) -> int:
    """The run lock: an exclusive ``flock`` on the store file, waited for up to :data:`BUSY_TIMEOUT_S`.

    SQLite's locks last one transaction; this one lasts the whole run, so a second run never numbers its
    executions between the first one's. ``flock`` and SQLite's POSIX locks do not interact on Linux.
    """
    try:
        handle = os.open(path, os.O_RDONLY)
    except OSError as error:
        raise StoreError(f"{path}: cannot open the calibration store ({error.strerror or error})") from None
    deadline = time.monotonic() + BUSY_TIMEOUT_S
    while True:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return handle
        except BlockingIOError:
            if time.monotonic() >= deadline:
                os.close(handle)
                raise _in_use(path) from None
            time.sleep(_LOCK_POLL_S)
        except OSError as error:
            os.close(handle)
            raise StoreError(f"{path}: cannot lock the calibration store ({error.strerror or error})") from None


def _json(value: object) -> str:
    return json.dumps(value, allow_nan=False)


def _create(path: Path) -> None:
    """A new, initialised store, put in place atomically: a store file is never seen half made (an empty file
    is somebody else's, or a damaged store, never a store being created)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.new")
    try:
        db = sqlite3.connect(temporary, isolation_level=None)
        try:
            db.execute("PRAGMA journal_mode=WAL")
            db.execute("BEGIN IMMEDIATE")
            for version in range(SCHEMA_VERSION):
                for statement in statements(MIGRATIONS[version]):
                    db.execute(statement)
            db.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")
            db.execute("COMMIT")
        finally:
            db.close()
        with contextlib.suppress(FileExistsError):  # another run created it first: theirs is used
            os.link(temporary, path)
    except OSError as error:
        raise StoreError(f"{path}: cannot create the calibration store ({error.strerror or error})") from None
    except sqlite3.Error as error:
        raise StoreError(f"{path}: cannot create the calibration store ({error})") from None
    finally:
        for leftover in (temporary, Path(f"{temporary}-wal"), Path(f"{temporary}-shm")):
            leftover.unlink(missing_ok=True)
