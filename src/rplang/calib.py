"""``rp calib``: look at, move and repair a calibration store.

Every command takes a TARGET: a program (its store is ``<program>.calib.sqlite``
beside it) or a store file. Commands return lines to print and raise
:class:`~rplang.errors.RpError` on a mistake; the CLI prints.

* ``list`` — the active mappings: tuples, s_ref, the last execution, since when, the last 20's hit rate.
* ``show MAPPING`` — its last hit rate, its tuples, and its current estimate as a table.
* ``export [-o FILE] [--format csv|json]`` — every active mapping's S (JSON also
  carries the specification and s_ref, so it can be imported into an empty store).
* ``import FILE [--mapping NAME]`` — tuples from a JSON export or a CSV file
  (columns ``x, s`` and optionally ``mapping, time``), recorded with source
  ``import``. In a CSV, s is the signal's change from the reference signal. All or nothing: an import
  that fails midway leaves the store as it was.
* ``reset MAPPING`` — archive its data: the next run starts it afresh.
* ``reref MAPPING`` — measure s_ref again now, on the backend.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from rplang.engine.changefn import fit
from rplang.engine.record import DataTuple, NdTuple
from rplang.engine.spec import MappingSpec, spec_from_json, spec_to_json
from rplang.errors import ConfigError, UsageError, named_file
from rplang.geometry import Pose
from rplang.messages import counted
from rplang.paths import store_path_for
from rplang.report import WINDOW, tuple_json
from rplang.store import Store, StoredMapping

EXPORT_SCHEMA = "rplang.calibration/1"


def store_path(target: str) -> Path:
    """A program's default store, or the store file given (an empty name is no file, not the folder '.')."""
    path = named_file(target, "calibration store")
    if path.suffix == ".rp":
        return store_path_for(path)
    return path


def open_store(target: str, *, must_exist: bool = True, read_only: bool = False) -> Store:
    """The store of ``target``; ``read_only`` for the commands that only look (no lock, nothing written)."""
    path = store_path(target)
    if (must_exist or read_only) and not path.exists():
        raise UsageError(f"no calibration store at {path} (run the program first, or give the store's path)")
    return Store(path, read_only=read_only)


def _mapping(store: Store, name: str) -> StoredMapping:
    found = store.find(name)
    if found is None:
        names = ", ".join(m.name for m in store.active()) or "none"
        raise UsageError(f"no mapping '{name}' in {store.path} (stored: {names})")
    return found


def list_lines(store: Store) -> list[str]:
    mappings = store.active()
    if not mappings:
        return [f"{store.path}: no calibration stored yet"]
    lines = [f"{store.path}: {counted(len(mappings), 'mapping')}, "
             f"last execution {store.last_execution()}"]  # fmt: skip
    head = f"  {'mapping':<12} {'case':>4} {'tuples':>7} {'s_ref':>9}"
    lines.append(f"{head} {'newest from execution':>22} {'calibration begun':>18} {f'last {WINDOW} hit':>12}")
    now = time.time()
    for m in mappings:
        case = 2 if m.spec.modifies else 1
        s_ref = f"{m.s_ref:.1f}" if m.s_ref is not None else "-"
        tuples: Sequence[DataTuple | NdTuple] = m.nd_tuples if m.spec.is_nd else m.tuples
        last = str(max(t.execution for t in tuples)) if tuples else "-"
        begun = f"{age(now - m.created)} ago"  # when this mapping's calibration started (a reset starts anew)
        hits = store.last_hits(m.id, WINDOW)
        rate = f"{100 * hits.rate:.0f}%" if hits.rate is not None else "-"
        lines.append(f"  {m.name:<12} {case:>4} {len(tuples):>7} {s_ref:>9} {last:>22} {begun:>18} {rate:>12}")
    archived = store.archived_count()
    if archived:
        lines.append(f"  ({counted(archived, 'archived mapping')} kept in the file)")
    return lines


def last_hit_rate(store: Store, mapping: StoredMapping) -> str:
    """The hit rate over the mapping's last 20 judged executions, as its runs recorded it (rp calib, the editor)."""
    hits = store.last_hits(mapping.id, WINDOW)
    if hits.rate is None:
        return "last hit rate: none recorded yet"
    return (
        f"last hit rate: {100 * hits.rate:.0f}% ({hits.hits} of the last {counted(hits.executions, 'execution')} "
        f"that used it, the newest execution {hits.newest})"
    )


def age(seconds: float) -> str:
    """How long ago, in the largest unit that fits: 40 s, 12 min, 5 h, 3 days."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= size:
            return f"{seconds / size:.0f} {unit}"
    return f"{max(0.0, seconds):.0f} s"


def _show_nd(m: StoredMapping) -> list[str]:
    """An n-D mapping: its dimensions, sensor expressions, s_ref and tuples (vectors); no curve to tabulate."""
    spec = m.spec
    dims = ", ".join(f"{k} {a}" for k, a in spec.dimensions)
    lines = [f"{m.name}: {dims} of {spec.position}" + (" (FRAME WORLD)" if spec.frame == "world" else "")]
    lines.append(f"  SENSORS {', '.join(map(str, spec.signals))}; SNR {', '.join(f'{v:g}' for v in spec.snrs)}")
    s_ref = ", ".join(f"{v:g}" for v in m.s_refs) if m.s_refs is not None else "-"
    lines.append(f"  s_ref ({s_ref}); {counted(len(m.nd_tuples), 'tuple')}; units {', '.join(spec.units)}")
    lines.append(f"  {'x':>30} {'s':>30} {'source':>8} {'execution':>10}")
    for t in m.nd_tuples:
        x, s = (", ".join(f"{v:.2f}" for v in vector) for vector in (t.x, t.s))
        lines.append(f"  {'(' + x + ')':>30} {'(' + s + ')':>30} {t.source:>8} {t.execution:>10}")
    return lines


def show_lines(store: Store, name: str, rows: int = 11) -> list[str]:
    m = _mapping(store, name)
    if m.spec.is_nd:
        return _show_nd(m)
    spec, unit = m.spec, m.spec.unit
    what = f"{spec.kind} {spec.axis} of {spec.position}" + (" (FRAME WORLD)" if spec.frame == "world" else "")
    lines = [f"{m.name}: {what}, SENSORS {spec.sensors}, ESTIMATOR {spec.estimator}"]
    lines.append(f"  s_ref {m.s_ref if m.s_ref is not None else '-'}; {counted(len(m.tuples), 'tuple')}")
    lines.append(f"  {last_hit_rate(store, m)}")
    for sensor, d in sorted((m.sensors or {}).items()):  # what the data was learnt with
        described = "; ".join(v for v in (d.get("kind"), d.get("characteristic"), d.get("mount"), d.get("serial")) if v)
        lines.append(f"  sensor {sensor}: {described} ({d.get('unit') or 'no unit'})")
    lines.extend(tuple_lines(m.tuples, unit))
    x_all = [p[0] for p in spec.initial_table] + [t.x for t in m.tuples]
    s_all = [p[1] for p in spec.initial_table] + [t.s for t in m.tuples]
    lines.extend(estimate_lines(fit(spec.estimator, x_all, s_all, spec.initial_slope), spec, rows))
    return lines


def tuple_lines(tuples: Sequence[DataTuple], unit: str) -> list[str]:
    """S as a table: x, s, source, execution (``rp calib show`` and the debugger's ``calib``)."""
    lines = [f"  {'x (' + unit + ')':>12} {'s':>10} {'source':>8} {'execution':>10}"]
    lines.extend(f"  {t.x:>12.2f} {t.s:>10.2f} {t.source:>8} {t.execution:>10}" for t in tuples)
    return lines


def estimate_lines(estimate: Callable[[float], float], spec: MappingSpec, rows: int = 11) -> list[str]:
    """f_est sampled over RANGE at ``rows`` offsets."""
    low, high = spec.range
    lines = [f"  the estimate f_est over RANGE [{low:g}, {high:g}] {spec.unit}:"]
    lines.append(f"  {'x (' + spec.unit + ')':>12} {'f_est(x)':>10}")
    for i in range(rows):
        x = low + (high - low) * i / (rows - 1)
        lines.append(f"  {x:>12.2f} {estimate(x):>10.2f}")
    return lines


def export_text(store: Store, kind: str) -> str:
    mappings = store.active()
    if kind == "json":
        data = {
            "schema": EXPORT_SCHEMA,
            "mappings": [
                {
                    "name": m.name,
                    "spec": spec_to_json(m.spec),
                    "frame": list(m.frame.values()),
                    "s_ref": m.s_ref,
                    "s_ref_time": m.s_ref_time,
                    "tuples": [t._asdict() for t in m.tuples],
                    **({"s_refs": m.s_refs, "nd_tuples": [t._asdict() for t in m.nd_tuples]} if m.spec.is_nd else {}),
                }
                for m in mappings
            ],
        }
        return json.dumps(data, indent=1, allow_nan=False) + "\n"
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(["mapping", "x", "s", "time", "source", "execution"])
    for m in mappings:
        for x, s, t, src, n in m.tuples:
            writer.writerow([m.name, _decimal(x), _decimal(s), _decimal(t), src, n])
        for v in m.nd_tuples:  # an n-D mapping's: x and s as lists, one value per dimension / sensor expression
            xs, ss = (json.dumps([float(_decimal(c)) for c in vector]) for vector in (v.x, v.s))
            writer.writerow([m.name, xs, ss, _decimal(v.time), v.source, v.execution])
    return out.getvalue()


def _decimal(value: float) -> str:
    """10 significant digits: -26.9, not the float's -26.900000000000006 (the JSON export is exact)."""
    return f"{value:.10g}"


def import_file(store: Store, file: str, text: str, mapping: str | None) -> list[str]:
    """Import ``text``, read from ``file``, as JSON if ``file`` ends in .json, else as CSV: all of it or, if it
    fails midway (a bad entry, a mapping the store lacks), nothing — one transaction. ``rp calib import`` reads
    the file before it opens the store, and removes a store it created if this fails."""
    now = store.last_clock()
    with store.all_or_nothing():
        if Path(file).suffix.lower() == ".json":
            return _import_json(store, file, text, mapping, now)
        return _import_csv(store, file, text, mapping, now)


def _import_json(store: Store, file: str, text: str, only: str | None, now: float) -> list[str]:
    try:
        data = json.loads(text)
        if data.get("schema") != EXPORT_SCHEMA:
            found = data.get("schema")
            raise ConfigError(f"{file}: not an rp calib export (schema {found!r}, expected {EXPORT_SCHEMA})")
        lines = []
        for entry in data["mappings"]:
            if only is not None and entry["name"] != only:
                continue
            spec = spec_from_json(entry["spec"])
            if spec.is_nd:
                raise ConfigError(f"{file}: {spec.name} is an n-D mapping, which rp calib import cannot take yet")
            stored, warning = store.open_mapping(spec, Pose(*entry["frame"]))
            if warning:
                lines.append(f"warning: {warning}")
            if stored.s_ref is None and entry.get("s_ref") is not None:
                store.save_reference(stored.id, float(entry["s_ref"]), float(entry.get("s_ref_time") or now))
            rows = [
                DataTuple(float(t["x"]), float(t["s"]), float(t.get("time", now)), "import", int(t.get("execution", 0)))
                for t in entry["tuples"]
            ]
            store.add_tuples(stored.id, rows)
            lines.append(f"{spec.name}: {counted(len(rows), 'tuple')} imported into {store.path}")
        return lines
    except (KeyError, TypeError, ValueError, AttributeError) as error:
        raise ConfigError(f"{file}: not a valid rp calib export ({type(error).__name__}: {error})") from None


def _import_csv(store: Store, file: str, text: str, only: str | None, now: float) -> list[str]:
    reader = csv.DictReader(io.StringIO(text))
    columns = set(reader.fieldnames or ())
    if not {"x", "s"} <= columns:
        raise ConfigError(f"{file}: expected a CSV with columns x and s (and optionally mapping, time)")
    per_mapping: dict[str, list[DataTuple]] = {}
    for line, row in enumerate(reader, start=2):
        name = only or row.get("mapping") or ""
        if not name:
            raise UsageError(f"{file}:{line}: no mapping column: say which with --mapping NAME")
        if only is not None and row.get("mapping") not in (None, "", only):
            continue
        try:
            values = DataTuple(float(row["x"]), float(row["s"]), float(row.get("time") or now), "import", 0)
        except ValueError:
            raise ConfigError(f"{file}:{line}: expected numbers in x and s, got {row['x']!r}, {row['s']!r}") from None
        per_mapping.setdefault(name, []).append(values)
    lines = []
    for name, rows in per_mapping.items():
        stored = _mapping(store, name)
        if stored.spec.is_nd:
            raise ConfigError(f"{file}: {name} is an n-D mapping, which rp calib import cannot take yet")
        store.add_tuples(stored.id, rows)
        lines.append(f"{name}: {counted(len(rows), 'tuple')} imported into {store.path}")
    return lines or [f"{file}: no tuples to import"]


def reset_lines(store: Store, name: str) -> list[str]:
    _mapping(store, name)
    store.archive(name)
    return [f"{name}: archived in {store.path}; the next run calibrates it afresh"]


def reref_lines(store: Store, name: str, measure: Callable[[MappingSpec], float]) -> list[str]:
    """Measure s_ref anew with ``measure(spec)`` (the CLI binds it to a backend)."""
    m = _mapping(store, name)
    if m.spec.is_nd:
        raise UsageError(f"{name} is an n-D mapping: rp calib reref cannot measure it yet (run the program)")
    s_ref = measure(m.spec)
    old = f"{m.s_ref:.2f}" if m.s_ref is not None else "none"
    store.save_reference(m.id, s_ref, store.last_clock())
    return [f"{name}: s_ref {s_ref:.2f} (was {old})"]


def plot_mapping(store: Store, name: str, file: str) -> Path:
    """The stored tuples and the current estimate of ``name`` as a PNG."""
    from rplang.plot import plot_stored

    m = _mapping(store, name)
    if m.spec.is_nd:
        raise UsageError(f"{name} is an n-D mapping: rp calib show --plot draws 1-D change functions only")
    tuples = [tuple_json(t) for t in m.tuples]
    try:
        return plot_stored(m.spec, tuples, file, f"{store.path.name}: mapping {name}, {counted(len(tuples), 'tuple')}")
    except OSError as error:
        raise UsageError(f"cannot write '{file}': {error.strerror or error}") from None
