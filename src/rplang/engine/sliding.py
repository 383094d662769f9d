"""The isotonic fit of a FORGET (or WINDOW) window, kept as the window slides instead of refitted.

Why: a live calibration with a bounded window refits after every new tuple
(issue 20: 1.6 refits an execution, the isotonic one ~30 numpy calls over
FORGET's 455 points). Yet one new tuple changes little of the fit: the
tuple itself, the one leaving the window, and the root's weight relative to
the others. :class:`SlidingIsotonic` keeps the fit's blocks and repairs
only the blocks those three touch.

The weights are anchored. FORGET weighs tuple i of |S| = n tuples
λ^(n-1-i), so every weight changes with every tuple; but weighted PAVA is
scale-invariant (multiplying every weight by one factor leaves the fit
unchanged), so tuple i is weighed λ^(A-1-i) from an anchor A on, and only
the root's weight moves: it stays :data:`~rplang.engine.changefn.REFERENCE_WEIGHT`
times the newest tuple's, 10·λ^(A-n). The anchor is |S| rounded down to a
multiple of :data:`ANCHOR_EVERY` = 1,024 (fewer for a small λ, so that the
weights stay within 2^±400: :func:`anchor_every`); at each multiple the
state is rebuilt from the window as it is then (a few ms at 455 tuples).

Local repair is exact PAVA. The final blocks left of a block B are the PAVA
stack of that prefix, and the blocks right of B a valid pre-pooling of the
rest, both unchanged by a change inside B. So for a change in B: the left
blocks are the stack, B's points (re-formed) are pushed one by one, then the
right blocks as units, pooling as PAVA pools (while the block below is not
below the new one, ``>=``), until a right block is pushed without pooling:
the rest is as it was. Cost O(|B| + poolings), not O(window).

A pure function of S. A block's mean is its members' Σw·s / Σw, each sum by
:func:`math.fsum` over the members (correctly rounded, so independent of the
order in which blocks were pooled), and the state at |S| = n is, by
construction, the rebuild at the anchor A(n) followed by one step per tuple
from A(n) to n (a fresh calibration given S — a run continued from the store
— takes exactly that path: at most 1,023 steps, ~20 ms). The tests also hold
it bit for bit to a rebuild at n with the same anchor (:meth:`SlidingIsotonic.rebuilt`), which is
what makes it *the* isotonic fit of the window; purity does not rest on that equality.

What it returns is what :func:`~rplang.engine.changefn.isotonic_fit`'s knots
are: tied offsets (within :data:`~rplang.engine.changefn.KNOT_RESOLUTION`
of the next) one point, the direction the sign of Σw·x·s (here exactly, by
fsum), one knot per run of blocks whose means lie within KNOT_RESOLUTION, at
the run's weighted mean offset, with the first block's mean. **Floats differ
from a batch refit's in their last bits** (the anchored weights, and fsum'd
sums where numpy's pairwise sums were): the knots, so x_est, and so the
offsets recorded after a hit. The same fit mathematically; every decision of
the benchmarks and the shipped program unchanged (benchmarks/README.md).

Units: offsets x in mm or deg, signals s relative to s_ref.
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections import deque

import numpy as np

from rplang.engine.dataset import DataSet

#: The anchor of the weights is |S| rounded down to a multiple of this (:func:`anchor_every`); rebuilt there.
ANCHOR_EVERY = 1024
#: ... or of a smaller power of two for a small FORGET factor: anchored weights stay below 2^±RANGE_BITS.
RANGE_BITS = 400
#: Offsets (and block means) closer than this are one point (one knot): as changefn.KNOT_RESOLUTION.
RESOLUTION = 1e-9

_ROOT = -1  # the root's id among the tuples' (theirs are their indices in S)


def anchor_every(factor: float, window: int) -> int:
    """The anchors' spacing for FORGET's ``factor`` over a ``window``: the largest power of two at most
    :data:`ANCHOR_EVERY` whose weights λ^-(spacing) … λ^(window) stay within 2^±RANGE_BITS."""
    every = ANCHOR_EVERY
    while every > 1 and factor < 1 and max(every, window) * -math.log2(factor) > RANGE_BITS:
        every //= 2
    return every


class SlidingIsotonic:
    """The isotonic fit of S's newest ``window`` tuples weighed by FORGET's ``factor`` (1: all alike), and the root.

    :meth:`knots` brings it to S as it is and returns the knots. ``reference_weight``: the root's weight
    relative to the newest tuple's; ``initial_slope``: the direction when the data give none.
    """

    def __init__(self, factor: float, window: int, reference_weight: float, initial_slope: float) -> None:
        if not 0 < factor <= 1 or window < 1:
            raise ValueError("SlidingIsotonic needs 0 < factor <= 1 and a window of at least one tuple")
        if factor < 1 and window * -math.log2(factor) > RANGE_BITS:  # the window's oldest weight would underflow
            raise ValueError(f"SlidingIsotonic's weights over a window of {window} at {factor} leave 2^±{RANGE_BITS}")
        self.factor, self.window = factor, window
        self.reference_weight, self.initial_slope = reference_weight, initial_slope
        self._key: tuple[DataSet, int] | None = None  # the S it follows; version - len changes when S is cleared
        self.size = 0  # |S| the state is of
        self.anchor = 0
        self.every = anchor_every(factor, window)

    # -- the public path
    def knots(self, data: DataSet) -> tuple[list[float], list[float], bool]:
        """(offsets ascending, their signals, increasing) of the fit to ``data`` as it is now.

        The lists are the state's own: copy them before keeping them past the next call.
        """
        n = len(data)
        key = (data, data.version - n)  # (data.generation, without its property's call: every knots())
        anchor = n - n % self.every
        if self._key != key or not self.anchor == anchor <= self.size <= n:
            self._build(data, anchor, anchor)
            self._key = key
        if self.size < n:
            for x, s in zip(*data.pairs(self.size, n), strict=True):
                self._step(data, x, s)
        return self._knots()

    def rebuilt(self, data: DataSet, anchor: int) -> SlidingIsotonic:
        """A state built from scratch on ``data`` with weights anchored at ``anchor`` (<= |S|): what :meth:`knots`
        must agree with, bit for bit."""
        other = SlidingIsotonic(self.factor, self.window, self.reference_weight, self.initial_slope)
        other._build(data, anchor, len(data))
        other._key = (data, data.generation)
        return other

    # -- building
    def _build(self, data: DataSet, anchor: int, size: int) -> None:
        """The fit to S's first ``size`` tuples from scratch, weights anchored at ``anchor``."""
        self.anchor, self.size = anchor, size
        start = max(0, size - self.window)
        xs, ss = data.pairs(start, size)
        factor = self.factor
        weights = [factor ** (anchor - 1 - i) for i in range(start, size)]
        self._ring: deque[tuple[int, float, float]] = deque()  # (id, x, w·x·s) of the window's tuples, oldest first
        root_w = self._root_weight()
        rows = [(0.0, _ROOT, root_w, 0.0, 0.0)]
        for i, x, s, w in zip(range(start, size), xs, ss, weights, strict=True):
            wx = w * x
            self._ring.append((i, x, wx * s))
            rows.append((x, i, w, w * s, wx))
        # Stable: the root first among equal offsets, then by age, as insertions keep them (found at once).
        rows.sort(key=lambda row: row[0])
        self._x = [r[0] for r in rows]
        self._id = [r[1] for r in rows]
        self._w = [r[2] for r in rows]
        self._ws = [r[3] for r in rows]
        self._wx = [r[4] for r in rows]
        self._root_w = root_w
        self._trend = math.fsum(t for _, _, t in self._ring)
        self._trend_error = abs(self._trend)
        self.increasing = self._trend > 0 if self._trend != 0 else self.initial_slope > 0
        # The blocks, by offset: each one's first offset, mean signal, mean offset.
        self._lo: list[float] = []
        self._mean: list[float] = []
        self._mean_x: list[float] = []
        self._links = 0  # adjacent blocks whose means lie within RESOLUTION (one knot): rare
        self._repair(0, 0, 0, len(self._x))

    def _root_weight(self) -> float:
        """The root's weight: ``reference_weight`` times the newest tuple's (λ^(A-n) anchored)."""
        return self.reference_weight * self.factor ** (self.anchor - self.size)

    # -- one tuple more
    def _step(self, data: DataSet, x: float, s: float) -> None:
        """S grew by the tuple (x, s): add it, drop the one leaving the window, move the root's weight."""
        i = self.size
        self.size = size = i + 1
        w = self.factor ** (self.anchor - 1 - i)
        wx = w * x
        term = wx * s
        self._ring.append((i, x, term))
        self._add_trend(term)
        old = self._ring.popleft() if len(self._ring) > self.window else None
        if old is not None:
            self._add_trend(-old[2])
        if self._direction() != self.increasing:  # the fit turns over: every block changes
            self._build(data, self.anchor, size)
            return
        xs = self._x
        p = bisect_right(xs, x)
        xs.insert(p, x)
        self._id.insert(p, i)
        self._w.insert(p, w)
        self._ws.insert(p, w * s)
        self._wx.insert(p, wx)
        # The new tuple's point may join points of neighbouring blocks (offsets within RESOLUTION).
        a, b, n = p, p + 1, len(xs)
        while a > 0 and xs[a] - xs[a - 1] <= RESOLUTION:
            a -= 1
        while b < n and xs[b] - xs[b - 1] <= RESOLUTION:
            b += 1
        self._repair_blocks(xs[a], xs[b - 1])
        if old is not None:
            _, x_old, _ = old
            p = self._position(x_old, old[0])
            for column in (xs, self._id, self._w, self._ws, self._wx):
                del column[p]
            self._repair_blocks(x_old, x_old)
        root_w = self.reference_weight * w  # _root_weight(): λ^(A - size) is the new tuple's λ^(A - 1 - i), one pow
        if root_w != self._root_w:
            self._root_w = root_w
            p = self._position(0.0, _ROOT)
            self._w[p] = root_w
            if not self._alone(p):
                self._repair_blocks(0.0, 0.0)

    def _alone(self, p: int) -> bool:
        """Is the tuple at position ``p`` a block of its own, one point (no offset within RESOLUTION of it)?

        Then the root's new weight changes nothing but its own: the block's mean is fsum of its one w·s (the
        root's 0.0) over its weight, 0.0 whatever the weight, and its mean offset 0.0 alike, so the repair
        would write back what is there (the blocks around it are PAVA's, strictly ordered about that 0.0).
        On the shipped task the root is alone at every step: a repair saved a tuple (issue 20).
        """
        xs, lo = self._x, self._lo
        if (p > 0 and xs[p] - xs[p - 1] <= RESOLUTION) or (p + 1 < len(xs) and xs[p + 1] - xs[p] <= RESOLUTION):
            return False
        # The block holding p: it starts at p, the next block at p + 1. k >= 0: the first block starts at
        # xs[0] <= xs[p] (the repairs before this call left every block's key fresh).
        k = bisect_right(lo, xs[p]) - 1
        return lo[k] == xs[p] and self._start(k + 1) == p + 1

    def _add_trend(self, term: float) -> None:
        """Σw·x·s += term, and the bound of the running sum's rounding error (in units of 2⁻⁵³) with it."""
        self._trend += term
        self._trend_error += abs(self._trend)

    def _direction(self) -> bool:
        """The sign of Σw·x·s over the window — exactly: the running sum where it is sure, else math.fsum."""
        trend = self._trend
        if abs(trend) <= 2.0**-52 * self._trend_error:
            trend = self._trend = math.fsum(t for _, _, t in self._ring)
            self._trend_error = abs(trend)
        return trend > 0 if trend != 0 else self.initial_slope > 0

    def _position(self, x: float, i: int) -> int:
        """Where tuple ``i`` at offset ``x`` lies in the offset order (equal offsets are few)."""
        p = bisect_left(self._x, x)
        ids = self._id
        while ids[p] != i:
            p += 1
        return p

    # -- the repair
    def _repair_blocks(self, low: float, high: float) -> None:
        """Repair the blocks holding offsets ``low`` … ``high`` after a change there."""
        lo = self._lo
        first = max(bisect_right(lo, low) - 1, 0)
        stop = max(bisect_right(lo, high), first + 1)
        self._repair(first, stop, self._start(first), self._start(stop))

    def _start(self, k: int) -> int:
        """Position of block k's first tuple (len at the end). A deleted first tuple leaves its block's key
        stale until the repair: ``bisect_left`` still finds the block's first remaining one."""
        if k >= len(self._lo):
            return len(self._x)
        if k <= 0:
            return 0
        return bisect_left(self._x, self._lo[k])

    def _repair(self, first: int, stop: int, start: int, end: int) -> None:
        """PAVA again over blocks [first, stop), which hold tuple positions [start, end), against the rest.

        The blocks left of ``first`` are the stack, popped when pooled; the points of the region are pushed one
        by one; then the blocks from ``stop`` on as units, until one stays as it was.
        """
        xs, w, ws = self._x, self._w, self._ws
        mean = self._mean
        increasing = self.increasing
        fsum = math.fsum
        count = len(mean)
        if stop == first + 1 and start < end:
            q = start + 1
            while q < end and xs[q] - xs[q - 1] <= RESOLUTION:
                q += 1
            if q == end:  # one block of one point: unless it pools, a new mean for it (the common case)
                one = end == start + 1  # one tuple: its own sums (fsum's of one term, -0.0 as 0.0), no slices
                total = w[start] if one else fsum(w[start:end])
                m = (ws[start] + 0.0 if one else fsum(ws[start:end])) / total
                below = mean[first - 1] if first else None
                above = mean[stop] if stop < count else None
                if (below is None or ((below < m) if increasing else (below > m))) and (
                    above is None or ((m < above) if increasing else (m > above))
                ):
                    was = mean[first]
                    if below is not None:
                        self._links += (abs(m - below) <= RESOLUTION) - (abs(was - below) <= RESOLUTION)
                    if above is not None:
                        self._links += (abs(above - m) <= RESOLUTION) - (abs(above - was) <= RESOLUTION)
                    self._lo[first] = xs[start]
                    mean[first] = m
                    wx = self._wx
                    self._mean_x[first] = (wx[start] + 0.0 if one else fsum(wx[start:end])) / total
                    return
        elif start == end and (
            first == 0
            or stop >= count
            or ((mean[first - 1] < mean[stop]) if increasing else (mean[first - 1] > mean[stop]))
        ):  # the region emptied (its one tuple left the window) and the blocks about it stay apart: they are dropped
            old_links = self._links_around(first, stop)
            del self._lo[first:stop], mean[first:stop], self._mean_x[first:stop]
            self._links += self._links_around(first, first) - old_links
            return
        left = first  # blocks [0, left) of the old lists are the bottom of the stack ...
        starts: list[int] = []  # ... and these its top: the new blocks' first positions, means and Σw
        means: list[float] = []
        sums: list[float] = []
        p, right = start, stop
        while True:
            if p < end:  # the region's next point
                q = p + 1
                while q < end and xs[q] - xs[q - 1] <= RESOLUTION:
                    q += 1
                # one tuple: its own sums (fsum's of one term, -0.0 as 0.0)
                total, weighted = (w[p], ws[p] + 0.0) if q == p + 1 else (fsum(w[p:q]), fsum(ws[p:q]))
                block, m, unit = p, weighted / total, False
                p = q
            elif right < count:  # a block right of the region, whole
                block, m, unit, q = -1, mean[right], True, -1
            else:
                break
            pooled = False
            while True:  # pool while the block below is not below this one
                if starts:
                    below = means[-1]
                elif left > 0:
                    below = mean[left - 1]
                else:
                    break
                if (below < m) if increasing else (below > m):
                    break
                if starts:
                    block = starts.pop()
                    means.pop()
                    sums.pop()
                else:
                    left -= 1
                    block = self._start(left)
                if q < 0:
                    q = self._start(right + 1)
                total = fsum(w[block:q])
                m = fsum(ws[block:q]) / total
                pooled = True
            if unit:
                if not pooled:  # it and every block after it stay as they were
                    break
                right += 1
            starts.append(block)
            means.append(m)
            sums.append(total)
        wx = self._wx
        ends = [*starts[1:], self._start(right)] if starts else []
        # (a one-tuple block's fsum is its term + 0.0, as above)
        mean_x = [
            (wx[a] + 0.0 if b == a + 1 else fsum(wx[a:b])) / total
            for a, b, total in zip(starts, ends, sums, strict=True)
        ]
        old_links = self._links_around(left, right)
        self._lo[left:right] = [xs[a] for a in starts]
        mean[left:right] = means
        self._mean_x[left:right] = mean_x
        self._links += self._links_around(left, left + len(starts)) - old_links

    def _links_around(self, first: int, stop: int) -> int:
        """Links (means within RESOLUTION: one knot) between blocks first - 1 … stop."""
        mean, links = self._mean, 0
        for k in range(max(first, 1), min(stop + 1, len(mean))):
            if abs(mean[k] - mean[k - 1]) <= RESOLUTION:
                links += 1
        return links

    # -- the knots
    def _knots(self) -> tuple[list[float], list[float], bool]:
        mean, mean_x = self._mean, self._mean_x
        if not self._links:
            return mean_x, mean, self.increasing
        # Runs of blocks whose means lie within RESOLUTION are one knot: the run's mean offset, its first mean.
        # Such runs are few (blocks of tied signals whose means round apart), so they are found with numpy.
        m = np.array(mean)
        linked = (np.flatnonzero(np.abs(m[1:] - m[:-1]) <= RESOLUTION) + 1).tolist()
        kx, ks = list(mean_x), list(mean)
        w, wx = self._w, self._wx
        j = len(linked) - 1
        while j >= 0:  # each run from its last link back to its first block, the later runs first
            last = linked[j]
            while j > 0 and linked[j - 1] == linked[j] - 1:
                j -= 1
            first = linked[j] - 1
            a, b = self._start(first), self._start(last + 1)
            kx[first] = math.fsum(wx[a:b]) / math.fsum(w[a:b])
            del kx[first + 1 : last + 1], ks[first + 1 : last + 1]
            j -= 1
        return kx, ks, self.increasing
