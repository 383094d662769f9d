"""The data set S: every data tuple a mapping has gathered, kept whole.

Columnar numpy storage that grows by doubling, so recording a tuple is O(1)
amortised and |S| = 10⁶ costs 29 bytes a tuple (x, s, time: float64;
execution: int32; source: int8). Estimators never see S itself, only a
:meth:`DataSet.view` — the newest ``window`` tuples, or those younger than
``age`` seconds — so drift handling restricts what is fitted while the raw
data stays untouched.

An isotonic fit wants its view in the stable order by offset (ties by position, as
``np.argsort(x, kind="stable")`` gives it: ~20 µs on FORGET's window of 454 tuples, a quarter of
a refit). :meth:`DataSet.by_offset` keeps that order as the window slides (:class:`_ByOffset`):
S only grows at its end, so between two refits the window loses its oldest tuples and gains the
newest. A lost tuple is the first of its ties (it is older than every tuple left), so it sits
where ``bisect_left`` finds its offset; a new one is the last of its ties, ``bisect_right``'s
place. Each is a bisection of a list of floats and one slice moved in the index buffer (Rotation's
refits: ~7 k instructions an execution at the C level where the sort took ~53 k; about half the sort's
CPU time with the Python around it). Anything but such a slide — S cleared, the window's start moved back, many
tuples at once — sorts again, so the order is the argsort's, bit for bit, whatever came before.

Units: x in mm or degrees (the mapping's dimension), s in the signal's unit
relative to s_ref, time in seconds of the backend's clock.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from rplang.engine.record import DataTuple

SOURCES = ("initial", "update", "secant", "import")
_SOURCE_CODE = {name: i for i, name in enumerate(SOURCES)}

#: The root's offset (x = 0 at s_ref), which an isotonic fit puts after the window's tuples (:meth:`DataSet.by_offset`).
ROOT = 0.0

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]


#: The dtypes of a packed S's columns: x, s, time, execution, source code.
_PACKED = (np.float64, np.float64, np.float64, np.int64, np.uint8)


@runtime_checkable
class PackedTuples(Protocol):
    """Tuples that can hand over their columns (``rplang.store.StoredTuples``), then a few rows."""

    rows: Sequence[DataTuple]

    def packed(self) -> tuple[Any, Any, Any, Any, bytes] | None: ...

    def __iter__(self) -> Iterator[DataTuple]: ...


@dataclass(frozen=True, slots=True)
class View:
    """What an estimator sees of S: offsets and signals (read-only arrays)."""

    x: FloatArray
    s: FloatArray
    time: FloatArray

    def __len__(self) -> int:
        return len(self.x)


class DataSet:
    """S, append-only; :attr:`version` changes whenever it does."""

    def __init__(self, capacity: int = 16) -> None:
        self._x = np.empty(capacity)
        self._s = np.empty(capacity)
        self._t = np.empty(capacity)
        self._execution = np.empty(capacity, dtype=np.int32)
        self._source = np.empty(capacity, dtype=np.int8)
        self._n = 0
        self.version = 0
        self._readonly()
        self._by_offset = _ByOffset()

    def __getstate__(self) -> dict[str, Any]:  # the read-only views are views of the columns: rebuilt, not copied
        return {k: v for k, v in self.__dict__.items() if k not in ("_x_ro", "_s_ro", "_t_ro", "_by_offset")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._readonly()
        self._by_offset = _ByOffset()

    def _readonly(self) -> None:
        """Read-only views of the columns: a view's slices of them are read-only already (no flag set a view)."""
        self._x_ro, self._s_ro, self._t_ro = _frozen(self._x), _frozen(self._s), _frozen(self._t)

    def __len__(self) -> int:
        return self._n

    @property
    def generation(self) -> int:
        """``version - len``: changes only when S is cleared (between two, S only grew)."""
        return self.version - self._n

    def __iter__(self) -> Iterator[DataTuple]:
        for i in range(self._n):
            yield self[i]

    def __getitem__(self, i: int) -> DataTuple:
        """Tuple ``i`` as plain Python values (the columns stay numpy inside)."""
        if not -self._n <= i < self._n:
            raise IndexError(i)
        i %= self._n
        return DataTuple(
            float(self._x[i]), float(self._s[i]), float(self._t[i]),
            SOURCES[int(self._source[i])], int(self._execution[i]),
        )  # fmt: skip

    def time_at(self, i: int) -> float:
        """The time of tuple ``i`` (s)."""
        if not -self._n <= i < self._n:
            raise IndexError(i)
        return float(self._t[i % self._n])

    def pairs(self, start: int, stop: int) -> tuple[list[float], list[float]]:
        """Offsets and signals of tuples [start, stop) as plain floats (an incremental fit's new tuples)."""
        stop = min(stop, self._n)
        return self._x[start:stop].tolist(), self._s[start:stop].tolist()

    def since(self, start: int) -> list[DataTuple]:
        """The tuples from index ``start`` on, as :meth:`__getitem__` gives them: what a group of executions added,
        read once at the store's flush (which slices each execution's span out of it).

        Each column's range is read at once (``tolist`` gives the floats and ints ``float()``/``int()`` give one
        element at a time), not five numpy scalars a tuple.
        """
        stop = self._n
        if start >= stop:
            return []
        sources = [SOURCES[code] for code in self._source[start:stop].tolist()]
        columns = (self._x[start:stop].tolist(), self._s[start:stop].tolist(), self._t[start:stop].tolist())
        return list(map(DataTuple._make, zip(*columns, sources, self._execution[start:stop].tolist(), strict=True)))

    def append(self, x: float, s: float, time: float, source: str, execution: int) -> None:
        """Record one tuple. ``x`` and ``s`` must be finite."""
        if not (math.isfinite(x) and math.isfinite(s)):  # not numpy's: a ufunc call on a float costs 1 µs
            raise ValueError(f"a data tuple must be finite, got ({x}, {s})")
        if self._n == len(self._x):
            self._grow()
        n = self._n
        self._x[n], self._s[n], self._t[n] = x, s, time
        self._source[n] = _SOURCE_CODE[source]
        self._execution[n] = execution
        self._n = n + 1
        self.version += 1

    def extend(self, tuples: Iterable[DataTuple]) -> None:
        """Record tuples in order (S restored from a store).

        Tuples that can hand over their columns at once (a store's snapshots: ``tuples.packed()``, then
        ``tuples.rows``) are copied as arrays, not tuple by tuple.
        """
        packed, rows = (tuples.packed(), tuples.rows) if isinstance(tuples, PackedTuples) else (None, tuples)
        if packed is None:
            for t in tuples:
                self.append(t.x, t.s, t.time, t.source, t.execution)
            return
        x, s, time, execution, source = (np.frombuffer(c, dtype=d) for c, d in zip(packed, _PACKED, strict=True))
        if not (np.isfinite(x).all() and np.isfinite(s).all()):
            raise ValueError("a data tuple must be finite")
        n, start = len(x), self._n
        while len(self._x) < start + n:
            self._grow()
        for column, values in ((self._x, x), (self._s, s), (self._t, time), (self._execution, execution)):
            column[start : start + n] = values
        self._source[start : start + n] = source
        self._n = start + n
        self.version += n
        for t in rows:
            self.append(t.x, t.s, t.time, t.source, t.execution)

    def _grow(self) -> None:
        size = 2 * len(self._x)
        for name in ("_x", "_s", "_t", "_execution", "_source"):
            old = getattr(self, name)
            new = np.empty(size, dtype=old.dtype)
            new[: self._n] = old[: self._n]
            setattr(self, name, new)
        self._readonly()

    def clear(self) -> None:
        self._n = 0
        self.version += 1

    def by_offset(self, window: int | None) -> IntArray:
        """The stable order by offset of :meth:`view` ``(window)``'s offsets followed by the root's (:data:`ROOT`).

        ``np.argsort(np.append(self.view(window).x, ROOT), kind="stable")``, the same permutation (ties by
        position: the root last among its equals, -0.0 too), kept as the window slides rather than sorted again.
        """
        stop = self._n
        start = 0 if window is None else max(0, stop - window)
        return self._by_offset.order(self._x, start, stop, self.version - stop)  # (self.generation, written out)

    def view(
        self, window: int | None = None, age: float | None = None, now: float | None = None, end: int | None = None
    ) -> View:
        """The tuples an estimator may use: at most the newest ``window``, none older than ``age`` s.

        ``end``: of S's first ``end`` tuples only (the view S gave when it was that large).
        """
        stop = self._n if end is None else min(max(end, 0), self._n)
        start = 0 if window is None else max(0, stop - window)
        x, s, t = self._x_ro[start:stop], self._s_ro[start:stop], self._t_ro[start:stop]
        if age is not None and now is not None:
            keep = t >= now - age
            x, s, t = _frozen(x[keep]), _frozen(s[keep]), _frozen(t[keep])
        return View(x, s, t)


class _ByOffset:
    """A window [start, stop) of S's offsets and the root's (:data:`ROOT`) after it, in the stable order by offset.

    ``keys``: the offsets so ordered (plain floats, for :mod:`bisect`); ``buffer[:size]``: their indices in
    S (the root's slot holds anything: its index is the window's length, written when the order is read).
    ``generation`` is S's ``version - len``, which changes only when S is cleared.
    """

    __slots__ = ("buffer", "generation", "keys", "size", "start", "stop")

    #: A slide of more tuples than this (gone and new) sorts again: then the sort is the cheaper.
    SLIDE_AT_MOST = 64

    def __init__(self) -> None:
        self.generation, self.start, self.stop = -1, 0, 0
        self.keys: list[float] = []
        self.buffer: IntArray = np.empty(0, dtype=np.intp)
        self.size = 0

    def order(self, x: FloatArray, start: int, stop: int, generation: int) -> IntArray:
        """The stable order of ``x[start:stop]`` and the root after it (indices into that, the root's last)."""
        moved = (start - self.start) + (stop - self.stop)
        if (
            generation != self.generation
            or start < self.start
            or stop < self.stop
            or moved > self.SLIDE_AT_MOST
            or self.size + stop - self.stop > len(self.buffer)
        ):
            self._sort(x, start, stop, generation)
        elif moved:
            self._slide(x, start, stop)
        order = self.buffer[: self.size] - start
        order[bisect.bisect_right(self.keys, ROOT) - 1] = stop - start  # the root: the last of its ties
        return order

    def _sort(self, x: FloatArray, start: int, stop: int, generation: int) -> None:
        offsets = np.append(x[start:stop], ROOT)
        order = np.argsort(offsets, kind="stable")
        self.keys = offsets[order].tolist()
        self.size = len(order)
        self.buffer = np.empty(2 * self.size + self.SLIDE_AT_MOST, dtype=np.intp)
        self.buffer[: self.size] = order + start
        self.generation, self.start, self.stop = generation, start, stop

    def _slide(self, x: FloatArray, start: int, stop: int) -> None:
        """Drop the tuples before ``start`` (oldest first), take in those from :attr:`stop` to ``stop``."""
        keys, buffer, size = self.keys, self.buffer, self.size
        first_new = max(self.stop, start)  # a window that moved past its old end keeps none of it
        for offset in x[self.start : min(start, self.stop)].tolist():  # older than all left: first of its ties
            i = bisect.bisect_left(keys, offset)
            del keys[i]
            buffer[i : size - 1] = buffer[i + 1 : size]
            size -= 1
        for index, offset in enumerate(x[first_new:stop].tolist(), first_new):  # newer: the last, before the root
            i = bisect.bisect_right(keys, offset)
            if offset == ROOT:  # (-0.0 too)
                i -= 1
            keys.insert(i, offset)
            buffer[i + 1 : size + 1] = buffer[i:size]
            buffer[i] = index
            size += 1
        self.size, self.start, self.stop = size, start, stop


def _frozen(a: FloatArray) -> FloatArray:
    view = a.view()
    view.flags.writeable = False
    return view
