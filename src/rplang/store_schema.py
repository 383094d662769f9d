"""The calibration store's schema, its migrations, and the read-only check of a file against them.

:func:`validate` is what makes a store safe to open for writing: it reads
only, and refuses (with a :class:`StoreError` naming the file) anything that
is damaged, foreign, from a newer rplang, or altered by hand — a dropped
column, a number stored as text, a specification that does not read.
"""

from __future__ import annotations

import functools
import json
import math
import os
import sqlite3
import sys
import zlib
from array import array
from pathlib import Path

from rplang.engine.spec import AXES, ESTIMATORS, FRAMES, KINDS, REFERENCE_MODES, MappingSpec, spec_from_json
from rplang.errors import ConfigError, NotAFile, RpError
from rplang.geometry import Pose

SCHEMA_VERSION = 7
BUSY_TIMEOUT_S = 10.0
_SQLITE_HEADER = b"SQLite format 3\x00"

_SCHEMA_1 = """
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    program TEXT NOT NULL,
    cell TEXT,
    seed INTEGER,
    backend TEXT NOT NULL,
    started REAL NOT NULL              -- Unix time
);
CREATE TABLE mappings (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL,
    fingerprint TEXT NOT NULL,
    spec TEXT NOT NULL,                -- JSON of the MappingSpec
    frame TEXT NOT NULL,               -- JSON of the reference pose [x, y, z, a, b, c]
    s_ref REAL,
    s_ref_time REAL,
    archived INTEGER NOT NULL DEFAULT 0,
    created REAL NOT NULL
);
CREATE UNIQUE INDEX one_active_mapping ON mappings(name) WHERE archived = 0;
CREATE TABLE tuples (
    mapping INTEGER NOT NULL REFERENCES mappings(id),
    x REAL NOT NULL,
    s REAL NOT NULL,
    time REAL NOT NULL,
    source TEXT NOT NULL,
    execution INTEGER NOT NULL
);
CREATE INDEX tuples_by_mapping ON tuples(mapping);
CREATE TABLE meta (
    key TEXT PRIMARY KEY,
    value TEXT NOT NULL
);
CREATE TABLE executions (
    run INTEGER NOT NULL REFERENCES runs(id),
    number INTEGER NOT NULL,
    clock REAL NOT NULL,               -- the calibration clock at its end (s)
    error TEXT
);
"""
# Version 2: REFERENCE TRACK's smoothed residual, so a run continuing the store tracks as one long run would.
_SCHEMA_2 = """
ALTER TABLE mappings ADD COLUMN track_drift REAL NOT NULL DEFAULT 0;
"""

# Version 3: the description of each sensor a mapping reads (kind, characteristic, unit, mount) as the backend
# gave it, JSON; NULL for a mapping stored before (it adopts the next run's description without a word).
_SCHEMA_3 = """
ALTER TABLE mappings ADD COLUMN sensors TEXT;
"""

# Version 4: each execution's hit per mapping, as the run judged it (the engine's ExecutionStats.hit, which the
# report tallies), so rp calib and the editor can show the last hit rate. A store migrated from version 3 holds
# none for the executions before: its rate begins with the next run.
_SCHEMA_4 = """
CREATE TABLE hits (
    mapping INTEGER NOT NULL REFERENCES mappings(id),
    execution INTEGER NOT NULL,
    hit INTEGER NOT NULL CHECK (hit IN (0, 1))
);
CREATE INDEX hits_by_mapping ON hits(mapping);
"""

# Version 5: packed snapshots of S (rplang.store.Store.close cuts them), so that a big store opens without reading
# a row per tuple. Each packs one mapping's tuples after the previous snapshot's last_row up to its own, in rowid
# order; the rows stay where they are (rp calib reads them, and the snapshot is checked against its checksum).
_SCHEMA_5 = """
CREATE TABLE snapshots (
    mapping INTEGER NOT NULL REFERENCES mappings(id),
    last_row INTEGER NOT NULL,          -- the rowid of the newest tuple it packs
    count INTEGER NOT NULL,             -- the tuples it packs
    columns BLOB NOT NULL,              -- x, s, time (float64), execution (int64), source (uint8), little-endian
    checksum INTEGER NOT NULL,          -- zlib.crc32 of columns
    PRIMARY KEY (mapping, last_row)
);
CREATE INDEX executions_by_number ON executions(number);  -- a run's first question: the last execution's number,
CREATE INDEX executions_by_clock ON executions(clock);    -- and where the calibration clock goes on
CREATE INDEX tuples_by_time ON tuples(time);
"""

# Version 6: the n-D mappings of issue 17. Their tuples are vectors (x: one offset per dimension, s: one signal
# per sensor expression), kept as JSON lists in a table of their own; their s_ref is one value per sensor
# expression (JSON), NULL for every 1-D mapping. A store of version 5 gains both and reads as before.
_SCHEMA_6 = """
CREATE TABLE nd_tuples (
    mapping INTEGER NOT NULL REFERENCES mappings(id),
    x TEXT NOT NULL,                   -- JSON list: mm or deg, one per dimension
    s TEXT NOT NULL,                   -- JSON list: signal units relative to s_ref, one per sensor expression
    time REAL NOT NULL,
    source TEXT NOT NULL,
    execution INTEGER NOT NULL
);
CREATE INDEX nd_tuples_by_mapping ON nd_tuples(mapping);
ALTER TABLE mappings ADD COLUMN s_refs TEXT;
"""

# Version 7: the index of every tuple's time gives way to one of the imported tuples' (20-25 bytes a tuple of
# 147). It served only the newest time (Store.last_clock); a run's tuples commit with their execution's row, whose
# clock (indexed) is at least their time, so only imported tuples need their own. A store migrated keeps its
# size (the index's pages are reused as it grows).
_SCHEMA_7 = """
DROP INDEX tuples_by_time;
CREATE INDEX tuples_imported_by_time ON tuples(time) WHERE source = 'import';
"""

#: MIGRATIONS[v] upgrades a store of version v to v + 1.
MIGRATIONS: dict[int, str] = {
    0: _SCHEMA_1, 1: _SCHEMA_2, 2: _SCHEMA_3, 3: _SCHEMA_4, 4: _SCHEMA_5, 5: _SCHEMA_6, 6: _SCHEMA_7,
}  # fmt: skip
#: A store up to this size is checked whole at every open (``PRAGMA integrity_check``, every row: ~30 ms); beyond
#: it only its small tables are, and the rows of the growing tables (:data:`_GROWING`) after the row each was
#: checked up to (the last writing run's close marks every row, which it checked at its open or wrote itself):
#: the snapshots' checksums vouch for S (docs/store.md). So opening costs the same from 10^4 tuples to 10^6.
FULL_CHECK_BYTES = 2**20
#: How much of a store a reading connection maps into memory (SQLite's mmap_size).
READ_MMAP_BYTES = 2**30
#: Bytes a packed tuple takes in a snapshot.
PACKED_TUPLE_BYTES = 33

#: Columns whose every value must have one of these SQLite types (typeof): what the code reads back as numbers.
_TYPES = {
    ("mappings", "name"): ("text",),
    ("mappings", "spec"): ("text",),
    ("mappings", "frame"): ("text",),
    ("mappings", "s_ref"): ("real", "integer", "null"),
    ("mappings", "s_ref_time"): ("real", "integer", "null"),
    ("mappings", "archived"): ("integer",),
    ("mappings", "created"): ("real", "integer"),
    ("mappings", "track_drift"): ("real", "integer"),
    ("mappings", "sensors"): ("text", "null"),
    ("tuples", "mapping"): ("integer",),
    ("tuples", "x"): ("real", "integer"),
    ("tuples", "s"): ("real", "integer"),
    ("tuples", "time"): ("real", "integer"),
    ("tuples", "source"): ("text",),
    ("tuples", "execution"): ("integer",),
    ("executions", "run"): ("integer",),
    ("executions", "number"): ("integer",),
    ("executions", "clock"): ("real", "integer"),
    ("hits", "mapping"): ("integer",),
    ("hits", "execution"): ("integer",),
    ("hits", "hit"): ("integer",),
    ("meta", "value"): ("text", "integer"),
    ("snapshots", "mapping"): ("integer",),
    ("snapshots", "last_row"): ("integer",),
    ("snapshots", "count"): ("integer",),
    ("snapshots", "columns"): ("blob",),
    ("snapshots", "checksum"): ("integer",),
    ("mappings", "s_refs"): ("text", "null"),
    ("nd_tuples", "mapping"): ("integer",),
    ("nd_tuples", "x"): ("text",),
    ("nd_tuples", "s"): ("text",),
    ("nd_tuples", "time"): ("real", "integer"),
    ("nd_tuples", "source"): ("text",),
    ("nd_tuples", "execution"): ("integer",),
}
#: The tables whose rows grow with the executions, each with the meta key of the rowid it was checked up to and the
#: table its rows refer to: beyond FULL_CHECK_BYTES, only their rows after it are scanned at an open.
_GROWING = {
    "tuples": ("checked_tuples", "mapping", "mappings"),
    "executions": ("checked_executions", "run", "runs"),
    "hits": ("checked_hits", "mapping", "mappings"),
    "nd_tuples": ("checked_nd_tuples", "mapping", "mappings"),
}


class StoreError(ConfigError):
    """The store cannot be used (exit 65): not SQLite, corrupt, newer, in use, read-only."""


class StoreWriteError(RpError):
    """Writing the store failed during a run (exit 70): the disk is full, or SQLite failed.

    What was committed before stays: at most the execution in progress is lost.
    """


def statements(script: str) -> list[str]:
    body = "\n".join(line.split("--")[0] for line in script.splitlines())
    return [s.strip() for s in body.split(";") if s.strip()]


def check_header(path: Path) -> None:
    """Refuse a file that is not SQLite, or is cut short of a whole page, without writing a byte to it; a
    directory is :class:`NotAFile` (every open of a store comes here first)."""
    try:
        with path.open("rb") as handle:
            header = handle.read(100)
            size = os.fstat(handle.fileno()).st_size
    except IsADirectoryError:  # a wrong command line (--store, rp calib's TARGET), as a directory as --cell is
        raise NotAFile(path, "calibration store") from None
    except OSError as error:
        raise StoreError(f"{path}: cannot read the calibration store ({error.strerror or error})") from None
    if not header.startswith(_SQLITE_HEADER):
        what = "is empty" if not header else "is not an SQLite file"
        raise StoreError(f"{path}: {what}, so not a calibration store; it was left untouched (use another --store)")
    page = int.from_bytes(header[16:18], "big")
    page = 65536 if page == 1 else page
    if len(header) < 100 or page < 512 or size % page:  # SQLite writes whole pages: anything else was cut
        raise StoreError(
            f"{path}: the calibration store is damaged (truncated: {size} bytes is not a whole number of "
            f"{page}-byte pages); it was left untouched"
        )


def open_read_only(path: Path) -> sqlite3.Connection:
    """A connection that cannot write, and creates no -wal or -shm file for a store without a log.

    Without a write-ahead log beside it the file is read as immutable: no -wal or -shm is created for a file
    that may not even be ours (or is read-only). With one (a run was killed), it is read as SQLite replays it.
    """
    wal = Path(str(path) + "-wal").exists()
    uri = f"{path.resolve().as_uri()}?mode=ro" + ("" if wal else "&immutable=1")
    try:
        db = sqlite3.connect(uri, uri=True, timeout=BUSY_TIMEOUT_S)
        db.execute(f"PRAGMA mmap_size = {READ_MMAP_BYTES}")  # a big store's snapshots read 5x faster mapped
        return db
    except sqlite3.Error as error:
        raise StoreError(f"{path}: cannot read the calibration store ({error}); it was left untouched") from None


def check_writable(path: Path) -> None:
    """A run writes the store and, in WAL mode, two files beside it: refuse before SQLite leaves them behind."""
    directory = path.resolve().parent
    for what, where in (("the file", path), ("its directory", directory)):
        if not os.access(where, os.W_OK):
            raise StoreError(
                f"{path}: the calibration store is read-only ({what} cannot be written); rp calib list, show "
                "and export can read it, a run needs to write it"
            )


#: A snapshot's columns unpacked: x, s, time, execution, source codes.
Unpacked = tuple["memoryview[float]", "memoryview[float]", "memoryview[float]", "memoryview[int]", "memoryview[int]"]


def validate(db: sqlite3.Connection, path: Path) -> dict[int, Unpacked]:
    """Refuse a store that is damaged, foreign or from a newer rplang: integrity, schema version, every table's
    columns, the type of every stored number, every snapshot's checksum and every specification. Reads only.

    Returns the snapshots it checked, unpacked, by rowid: the store loads S from them without reading them again.
    """
    try:
        return _validate(db, path)
    except (sqlite3.Error, UnicodeDecodeError) as error:  # text that is not UTF-8 fails as SQLite hands it over
        raise StoreError(f"{path}: the calibration store is damaged ({error}); it was left untouched") from None


def _validate(db: sqlite3.Connection, path: Path) -> dict[int, Unpacked]:
    def refuse(why: str) -> StoreError:
        return StoreError(f"{path}: {why}; it was left untouched")

    pages, page_size = (int(db.execute(f"PRAGMA {p}").fetchone()[0]) for p in ("page_count", "page_size"))
    whole = pages * page_size <= FULL_CHECK_BYTES
    if whole:
        check = db.execute("PRAGMA integrity_check(1)").fetchone()[0]  # quick_check misses an index out of step
        if check != "ok":
            raise refuse(f"the calibration store is damaged (integrity check: {check})")
    version = int(db.execute("PRAGMA user_version").fetchone()[0])
    if version > SCHEMA_VERSION:
        raise refuse(f"the store is from a newer rplang (schema {version}, this one reads {SCHEMA_VERSION})")
    if version < 0:
        raise refuse(f"an SQLite file but not a calibration store (schema version {version})")
    tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    if version == 0:
        if tables:
            raise refuse("an SQLite file but not a calibration store (no schema)")
        return {}
    expected = _columns(version)
    missing = sorted(set(expected) - tables)
    if missing:
        s = "s" if len(missing) != 1 else ""
        raise refuse(f"an SQLite file but not a calibration store (it lacks the table{s} {', '.join(missing)})")
    for table, columns in expected.items():
        found = [row[1] for row in db.execute(f"PRAGMA table_info({table})")]
        lacking = [c for c in columns if c not in found]
        if lacking:
            raise refuse(f"the calibration store is damaged (table {table} lacks the column {lacking[0]})")
    if not whole:
        for table in sorted(set(expected) - set(_GROWING) - {"snapshots"}):  # the snapshots: their CRCs, below
            check = db.execute(f"PRAGMA integrity_check({table})").fetchone()[0]
            if check != "ok":
                raise refuse(f"the calibration store is damaged (integrity check: {check})")
    after: dict[str, int] = {}
    for table, (key, _, _) in _GROWING.items():
        bound = 0 if whole or table not in expected else _checked_up_to(db, key)
        if bound is None:
            raise refuse(f"the calibration store is damaged (meta: {key} is not a row number)")
        after[table] = bound
    for (table, column), types in _TYPES.items():
        if column not in expected.get(table, ()):
            continue
        allowed = ", ".join(f"'{t}'" for t in types)
        row = db.execute(
            f"SELECT rowid, typeof({column}) FROM {table} WHERE rowid > ? AND typeof({column}) NOT IN ({allowed}) "
            "LIMIT 1",
            (after.get(table, 0),),
        ).fetchone()
        if row is not None:
            raise refuse(f"the calibration store is damaged ({table} row {row[0]}: {column} holds {row[1]})")
    orphan = _orphan(db, after, set(expected)) if not whole else db.execute("PRAGMA foreign_key_check").fetchone()
    if orphan is not None:  # the whole check also fails on a schema whose references broke
        table, rowid, parent = orphan[0], orphan[1], orphan[2]
        raise refuse(f"the calibration store is damaged ({table} row {rowid} refers to a missing {parent} row)")
    from rplang.engine.dataset import SOURCES  # numpy with it: only when a store is opened, not to import this

    known = ", ".join(f"'{source}'" for source in SOURCES)
    query = f"SELECT rowid, source FROM tuples WHERE rowid > ? AND source NOT IN ({known}) LIMIT 1"
    row = db.execute(query, (after["tuples"],)).fetchone()
    if row is not None:
        raise refuse(f"the calibration store is damaged (tuples row {row[0]}: an unknown source {row[1]!r})")
    snapshots: dict[int, Unpacked] = {}
    if "snapshots" in expected:
        from rplang.engine.dataset import SOURCES as codes

        for rowid, count, checksum in db.execute("SELECT rowid, count, checksum FROM snapshots").fetchall():
            unpacked = unpack_snapshot(snapshot_columns(db, rowid), count, checksum)
            if unpacked is None or bytes(unpacked[4]).translate(None, bytes(range(len(codes)))):  # unknown source
                raise refuse(f"the calibration store is damaged (snapshots row {rowid}: its checksum fails)")
            snapshots[int(rowid)] = unpacked
    described = "sensors" in expected["mappings"]
    query = f"SELECT id, spec, frame, {'sensors' if described else 'NULL'} FROM mappings"
    for mapping_id, spec, frame, sensors in db.execute(query):
        try:
            read_mapping(spec, frame)
            read_sensors(sensors)
        except (ValueError, TypeError, KeyError, AttributeError) as error:
            raise refuse(
                f"the calibration store is damaged (mapping {mapping_id}: its specification does not read: "
                f"{type(error).__name__}: {error})"
            ) from None
    return snapshots


def snapshot_columns(db: sqlite3.Connection, rowid: int) -> bytes:
    """A snapshot's packed columns, read as one BLOB (SQLite's incremental I/O: a tenth of the CPU a SELECT of
    it takes for 33 MB, which SQLite first gathers from its overflow pages into a buffer of its own)."""
    with db.blobopen("snapshots", "columns", rowid, readonly=True) as blob:
        return blob.read()


def unpack_snapshot(columns: bytes, count: int, checksum: int) -> Unpacked | None:
    """A snapshot's columns (x, s, time, execution, source codes) as views of its bytes (no copy); None if they
    fail their length or checksum."""
    if count < 0 or len(columns) != count * PACKED_TUPLE_BYTES or zlib.crc32(columns) != checksum:
        return None
    whole = memoryview(columns)
    parts = [whole[8 * count * k : 8 * count * (k + 1)] for k in range(4)]
    if sys.byteorder != "little":  # stored little-endian: swapped into copies
        for k, code in enumerate("dddq"):
            swapped = array(code)
            swapped.frombytes(parts[k])
            swapped.byteswap()
            parts[k] = memoryview(swapped).cast("B")
    return parts[0].cast("d"), parts[1].cast("d"), parts[2].cast("d"), parts[3].cast("q"), whole[32 * count :]


def pack_snapshot(
    x: array[float], s: array[float], time: array[float], execution: array[int], source: bytes
) -> tuple[bytes, int]:
    """Columns packed as :func:`unpack_snapshot` reads them, and their checksum."""
    parts = []
    for column in (x, s, time, execution):
        if sys.byteorder != "little":
            column = array(column.typecode, column)
            column.byteswap()
        parts.append(column.tobytes())
    columns = b"".join((*parts, source))
    return columns, zlib.crc32(columns)


def mark_checked(db: sqlite3.Connection) -> None:
    """Record every growing table's rows as checked (in the caller's transaction): a writing run's close, whose
    process checked them at its open or wrote them itself."""
    tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
    for table, (key, _, _) in _GROWING.items():
        if table in tables:
            db.execute(
                f"INSERT OR REPLACE INTO meta (key, value) VALUES (?, (SELECT COALESCE(MAX(rowid), 0) FROM {table}))",
                (key,),
            )


def _checked_up_to(db: sqlite3.Connection, key: str) -> int | None:
    """The rowid a growing table's rows were checked (or written by this rplang) up to; None if unreadable."""
    row = db.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
    if row is None:
        return 0
    try:
        return int(row[0])
    except ValueError:
        return None


def _orphan(db: sqlite3.Connection, after: dict[str, int], tables: set[str]) -> tuple[str, int, str] | None:
    """The first row referring to a missing row, of the small tables and of the growing ones' unchecked rows."""
    for table in sorted(tables - set(_GROWING)):
        found = db.execute(f"PRAGMA foreign_key_check({table})").fetchone()
        if found is not None:
            return found[0], found[1], found[2]
    for table, (_, column, parent) in _GROWING.items():
        if table not in tables:
            continue
        row = db.execute(
            f"SELECT rowid FROM {table} WHERE rowid > ? AND {column} NOT IN (SELECT id FROM {parent}) LIMIT 1",
            (after[table],),
        ).fetchone()
        if row is not None:
            return table, int(row[0]), parent
    return None


def read_vector(text: str, length: int) -> tuple[float, ...]:
    """A stored JSON list of ``length`` finite numbers (an n-D tuple's x or s, an n-D s_ref)."""
    values = json.loads(text)
    if not isinstance(values, list) or len(values) != length:
        raise ValueError(f"expected a list of {length} numbers")
    if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values):
        raise ValueError("expected finite numbers")
    return tuple(float(v) for v in values)


def read_mapping(spec: str, frame: str) -> tuple[MappingSpec, Pose]:
    """A stored mapping's specification and reference pose, from their JSON columns."""
    values = [float(v) for v in json.loads(frame)]
    if len(values) != 6:
        raise ValueError(f"the reference pose has {len(values)} values, not 6")
    return _checked(spec_from_json(json.loads(spec))), Pose(*values)


def read_sensors(text: str | None) -> dict[str, dict[str, str]] | None:
    """A stored mapping's sensor descriptions, from their JSON column (None if it has none)."""
    if text is None:
        return None
    data = json.loads(text)
    if not isinstance(data, dict) or not all(
        isinstance(d, dict) and all(isinstance(k, str) and isinstance(v, str) for k, v in d.items())
        for d in data.values()
    ):
        raise ValueError("the sensors' descriptions are not a table of tables of text")
    return {str(name): dict(d) for name, d in data.items()}


def _checked(spec: MappingSpec) -> MappingSpec:
    """A stored spec whose names the engine looks up and whose numbers it computes with are sound.

    The program's rows were validated when it was checked; a spec read back from a file may have been altered.
    """
    choices = ((spec.estimator, ESTIMATORS), (spec.kind, KINDS), (spec.axis, AXES), (spec.frame, FRAMES))
    for value, allowed in (*choices, (spec.reference, (None, *REFERENCE_MODES))):
        if value not in allowed:
            raise ValueError(f"{value!r} is not one of {', '.join(map(str, allowed))}")
    numbers = [spec.snr, *spec.range, spec.initial_slope, *(k for _, k in spec.sensors.terms)]
    numbers += [v for v in (spec.tolerance, spec.age, spec.forget, spec.reference_signal) if v is not None]
    numbers += [v for point in spec.initial_table for v in point]
    if len(spec.range) != 2 or not all(isinstance(v, int | float) and math.isfinite(v) for v in numbers):
        raise ValueError("a number of the specification is not finite, or its RANGE is not [low, high]")
    if not spec.range[0] < spec.range[1]:
        raise ValueError("a number of the specification is not finite, or its RANGE is empty")
    if spec.is_nd:
        for kind, axis in spec.dimensions:
            if kind not in KINDS or axis not in AXES:
                raise ValueError(f"the dimension {kind!r} {axis!r} is not one of the TRANSLATION/ROTATION X/Y/Z")
        numbers = [*spec.snrs, *(v for r in spec.ranges for v in r), *spec.initial_slopes]
        numbers += [k for signal in spec.signals for _, k in signal.terms]
        if not all(isinstance(v, int | float) and math.isfinite(v) for v in numbers) or not all(
            len(r) == 2 and r[0] < r[1] for r in spec.ranges
        ):
            raise ValueError("a number of the n-D specification is not finite, or a RANGE is empty")
        if (len(spec.snrs), len(spec.ranges)) != (len(spec.signals), len(spec.dimensions)):
            raise ValueError("the n-D specification's SNRs or RANGEs do not match its sensors and dimensions")
    counts = [spec.samples, spec.max_corrections] + ([spec.window] if spec.window is not None else [])
    if not all(isinstance(n, int) and n >= 1 for n in counts):
        raise ValueError("SAMPLES, MAX CORRECTIONS and WINDOW must be whole numbers of at least 1")
    return spec


@functools.cache
def _columns(version: int) -> dict[str, tuple[str, ...]]:
    """Every table's columns at schema ``version``, as the migrations make them."""
    db = sqlite3.connect(":memory:")
    try:
        for v in range(version):
            for statement in statements(MIGRATIONS[v]):
                db.execute(statement)
        tables = [row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        return {t: tuple(row[1] for row in db.execute(f"PRAGMA table_info({t})")) for t in tables}
    finally:
        db.close()
