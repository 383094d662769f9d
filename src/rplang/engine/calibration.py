"""One mapping's live calibration: s_ref, the data set S, and the two cases.

Case 1 (MODIFIES FALSE): :meth:`Calibration.correction` estimates where the
object is, x_est = f_est⁻¹(s_act), with a dead band and the RANGE clamp;
after the program's search, :meth:`Calibration.update` adds the tuple
(x_change, s_act) — the signal has not changed during the search.

Case 2 (MODIFIES TRUE): a motion alters the signal, so the robot corrects
with a *sequence* of motions. The first step comes from f_est, every later
one from the secant through the last two (correction, signal) pairs. Each
correction is cumulative: ``c`` is the total motion since the sequence
began, so the object's offset after it is x0 + c and the root is c = -x0.
When the signal is within SNR the sequence closes and every pair (c_i, s_i)
yields a tuple (c_i - c_final, s_i): the paper's stack of corrections.

Signals given to this module are relative (s - s_ref); the language
measures the sensors. Times are seconds of the backend's clock.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from rplang.engine.changefn import LinearEstimate
from rplang.engine.spec import MappingSpec


class CalibrationError(Exception):
    """The engine cannot do what was asked (e.g. update before getCorrection)."""


@dataclass(frozen=True, slots=True)
class DataTuple:
    """One element of S: offset x (mm or deg), relative signal s, and provenance."""

    x: float
    s: float
    time: float
    source: str  # "initial", "update", "secant" or "import"
    execution: int


@dataclass(slots=True)
class ExecutionStats:
    """What one execution did with this mapping."""

    corrections: int = 0
    updates: int = 0
    hit: bool | None = None
    tuples_added: int = 0


@dataclass(slots=True)
class _Sequence:
    """An open Case 2 correction sequence: (cumulative correction, signal) pairs."""

    pairs: list[tuple[float, float]] = field(default_factory=list)

    @property
    def current(self) -> float:
        return self.pairs[-1][0]


class Calibration:
    """S, s_ref and the correction logic of one mapping."""

    def __init__(self, spec: MappingSpec) -> None:
        self.spec = spec
        self.s_ref: float | None = None
        self.s_ref_time: float | None = None
        self.tuples: list[DataTuple] = [DataTuple(x, s, 0.0, "initial", 0) for x, s in spec.initial_table]
        self.execution = 0
        self.stats = ExecutionStats()
        self._estimate: LinearEstimate | None = None
        self._last_signal: float | None = None
        self._last_estimate: float | None = None
        self._sequence: _Sequence | None = None
        self._next: float | None = None

    # -- the estimate
    @property
    def estimate(self) -> LinearEstimate:
        """f_est, refitted lazily after S changed."""
        if self._estimate is None:
            self._estimate = LinearEstimate(((t.x, t.s) for t in self.tuples), self.spec.initial_slope)
        return self._estimate

    def add(self, x: float, s: float, time: float, source: str) -> None:
        self.tuples.append(DataTuple(x, s, time, source, self.execution))
        self.stats.tuples_added += 1
        self._estimate = None

    def set_reference(self, s_ref: float, time: float) -> None:
        self.s_ref, self.s_ref_time = s_ref, time

    def start_execution(self, number: int) -> None:
        self.execution = number
        self.stats = ExecutionStats()
        self._last_signal = self._last_estimate = None
        self._sequence = None
        self._next = None

    def in_dead_band(self, signal: float) -> bool:
        return abs(signal) <= self.spec.snr

    # -- Case 1
    def locate(self, signal: float) -> float:
        """Case 1: x_est for relative signal ``signal``: dead band, inverse, clamp."""
        self._last_signal = signal
        x_est = 0.0 if self.in_dead_band(signal) else self.spec.clamp(self.estimate.inverse(signal))
        self._last_estimate = x_est
        return x_est

    def update(self, x_change: float, time: float) -> None:
        """Case 1: the search found the object at ``x_change``; add (x_change, s_act)."""
        if self._last_signal is None or self._last_estimate is None:
            raise CalibrationError(
                f"update({self.spec.name}, ...) needs a getCorrection({self.spec.name}) before it in the same execution"
            )
        self.stats.updates += 1
        hit = abs(x_change - self._last_estimate) <= self.spec.tolerance_value()
        self.stats.hit = hit if self.stats.hit is None else self.stats.hit and hit
        if not hit or not self.in_dead_band(self._last_signal):
            self.add(x_change, self._last_signal, time, "update")

    # -- Case 2
    def step(self, signal: float, time: float) -> tuple[float, bool]:
        """Case 2: the next cumulative correction for the signal read now.

        Returns ``(c, done)``: move to base ⊕ c; ``done`` when the signal is
        already within SNR (c is then the current correction, no motion).
        """
        seq = self._sequence
        if seq is None:
            seq = self._sequence = _Sequence()
            current = 0.0
        else:
            current = self._next if self._next is not None else seq.current
        seq.pairs.append((current, signal))
        if self.in_dead_band(signal):
            self._close(time)
            return current, True
        if len(seq.pairs) > self.spec.max_corrections:
            self._sequence = None
            raise CalibrationError(
                f"{self.spec.name}: the signal did not reach the reference after "
                f"{self.spec.max_corrections} corrections (MAXCORRECTIONS)"
            )
        if len(seq.pairs) == 1:
            target = -self.estimate.inverse(signal)
        else:
            (c0, s0), (c1, s1) = seq.pairs[-2], seq.pairs[-1]
            if s1 == s0 or c1 == c0:
                target = c1 - self.estimate.slope_at(s1) * s1
            else:
                target = c1 - s1 * (c1 - c0) / (s1 - s0)
        self._next = self.spec.clamp(target)
        self.stats.corrections += 1
        return self._next, False

    def settle(self, signal: float, time: float) -> bool:
        """atReference: True when within SNR; closes an open Case 2 sequence."""
        if not self.in_dead_band(signal):
            return False
        if self._sequence is not None:
            current = self._next if self._next is not None else self._sequence.current
            self._sequence.pairs.append((current, signal))
            self._close(time)
        return True

    def _close(self, time: float) -> None:
        seq = self._sequence
        self._sequence, self._next = None, None
        if seq is None:
            return
        final = seq.pairs[-1][0]
        moves = len(seq.pairs) - 1
        hit = moves <= 1
        self.stats.hit = hit if self.stats.hit is None else self.stats.hit and hit
        for c, s in seq.pairs[:-1]:
            self.add(c - final, s, time, "secant")
