"""Case 2: a correction session of corrective motions (the paper's §4.1), made safe.

While an object is grasped, a robot motion changes the signal, so the robot
can correct by root finding: find the cumulative correction c at which the
signal h(c) = f_real(x0 + c) is back at the reference (0). The session keeps
the stack of (c_i, s_i): c_i is the total correction applied when s_i was
read, so the object's offset at reading i was c_i - c_final, and each motion
yields one data tuple when the session ends.

The first step comes from f_est: c_1 = -f_est⁻¹(s_0). Later steps use live
readings only — the secant through the last two pairs — with the safeguards
noise needs and the paper does not have:

* a secant through two readings closer than the SNR is noise, so the
  secant's second point is the newest earlier reading that differs from the
  current one by more than the SNR; while there is none, f_est's slope at
  the current signal is used, the step doubled with every motion so that a
  guess far too steep does not creep. Live readings beyond the noise always
  outvote f_est: letting a (wiggly, or simply wrong) estimate overrule a
  secant sent corrections to the RANGE limit in the simulated paper task;
* once the residual has changed sign the root is bracketed: keep the bracket
  and take Illinois (modified regula falsi) steps, which stay inside it and
  are still superlinear; a bracket that collapses while the signal is still
  outside the SNR was built on a misread (a spike) and is dropped;
* every correction is clamped to RANGE; a step that cannot move (a RANGE
  limit) first stays put to read again — one spike can fake a slope that
  points out of RANGE — and only then, like more than MAXCORRECTIONS motions
  or a non-finite reading, raises :class:`SessionError`; a session that ends
  in an error yields no tuple.

f_est is asked for at the first step that needs it (``fit``), not when the
session opens: a session whose first reading is already within SNR ends
without a motion, and must not cost a refit of the estimate (issue 20).

Several readings at one correction (say getCorrection's and atReference's)
are averaged. The session is a small stateful object because one evaluation
of h is one robot motion: SciPy's solvers, which call h synchronously, do not
fit.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from rplang.engine.changefn import Estimate

#: A bracketed step shorter than this share of RANGE's width means the bracket has collapsed.
MIN_STEP = 1e-6


class SessionError(Exception):
    """A correction session cannot go on."""


@dataclass(slots=True)
class _Reading:
    correction: float  # cumulative correction c (mm or deg)
    total: float = 0.0
    count: int = 0

    @property
    def signal(self) -> float:
        return self.total / self.count


@dataclass
class CorrectionSession:
    """The state of one Case 2 session of one mapping.

    ``fit`` makes f_est when a step first needs it (then it is kept: the session steps on one estimate
    throughout, as if given at the start — S does not change during a session); ``lambda: est`` for one at hand.
    """

    fit: Callable[[], Estimate]
    snr: float
    range: tuple[float, float]
    max_corrections: int
    name: str = "mapping"
    readings: list[_Reading] = field(default_factory=list)
    done: bool = False
    _bracket: tuple[tuple[float, float], tuple[float, float]] | None = None
    _held: bool = False  # the last step stayed put to read again
    _estimate: Estimate | None = field(default=None, init=False, repr=False)  # fit's, once a step asked

    @property
    def motions(self) -> int:
        return max(0, len(self.readings) - 1)

    @property
    def correction(self) -> float:
        """The cumulative correction the robot stands at now."""
        return self.readings[-1].correction if self.readings else 0.0

    def observe(self, signal: float) -> bool:
        """Record a reading at the current correction; True (and done) when within SNR."""
        if not math.isfinite(signal):
            raise SessionError(f"{self.name}: the signal is not a number ({signal})")
        if not self.readings:
            self.readings.append(_Reading(0.0))
        reading = self.readings[-1]
        reading.total += signal
        reading.count += 1
        if abs(reading.signal) <= self.snr:  # the mean of the readings at this correction
            self.done = True
        return self.done

    def next_correction(self) -> float:
        """The cumulative correction to move to next (the signal must have been observed)."""
        if self.done:
            return self.correction
        if self.motions >= self.max_corrections:
            raise SessionError(
                f"{self.name}: the signal did not reach the reference after {self.max_corrections} "
                "corrections (MAXCORRECTIONS); is RANGE wide enough, and is the SNR above the noise?"
            )
        low, high = self.range
        c = min(high, max(low, self._step()))
        if self._bracket is not None and abs(c - self.correction) < MIN_STEP * (high - low):
            # A bracket that collapses while the signal is still outside the SNR rests on a misread
            # (a spike): forget it and step from the current reading with f_est's slope.
            self._bracket = None
            current = self.readings[-1]
            c = min(high, max(low, current.correction - current.signal * self.f_est().inverse_slope(current.signal)))
        if abs(c - self.correction) < 1e-9:
            if not self._held:
                # One reading (a spike) can fake a slope that points out of RANGE: stay, read again here (the
                # readings at one correction are averaged), and only then give up.
                self._held = True
                return self.correction
            raise SessionError(
                f"{self.name}: the correction is stuck at {c:g} (the RANGE limit?) while the signal "
                f"is still {self.readings[-1].signal:g} away from the reference"
            )
        self._held = False
        self.readings.append(_Reading(c))
        return c

    def f_est(self) -> Estimate:
        """The estimate the steps read: ``fit``'s, made once."""
        if self._estimate is None:
            self._estimate = self.fit()
        return self._estimate

    def tuples(self) -> list[tuple[float, float]]:
        """Once done: one (offset, signal) tuple per motion (the paper's stack)."""
        if not self.done:
            return []
        final = self.correction
        return [(r.correction - final, r.signal) for r in self.readings[:-1]]

    # ---- the step
    def _step(self) -> float:
        current = self.readings[-1]
        c1, s1 = current.correction, current.signal
        if len(self.readings) == 1:
            return c1 - self.f_est().inverse(s1)
        previous = self.readings[-2]
        self._update_bracket(previous.correction, previous.signal, c1, s1)
        if self._bracket is not None:
            (a, sa), (b, sb) = self._bracket
            return b - sb * (b - a) / (sb - sa)
        fallback = s1 * self.f_est().inverse_slope(s1)
        partner = self._partner(s1)
        if partner is None:
            # The signal has not moved beyond the noise yet: f_est's slope, the step doubled per motion
            # so that a guess far too steep does not creep.
            return c1 - fallback * 2.0 ** (len(self.readings) - 2)
        slope = (c1 - partner.correction) / (s1 - partner.signal)  # dc/ds by the secant
        return c1 - s1 * slope

    def _partner(self, s1: float) -> _Reading | None:
        """The newest earlier reading whose signal differs from s1 by more than the noise (SNR)."""
        for reading in reversed(self.readings[:-1]):
            if abs(reading.signal - s1) > self.snr:
                return reading
        return None

    def _update_bracket(self, c0: float, s0: float, c1: float, s1: float) -> None:
        if self._bracket is None:
            if s0 * s1 < 0:
                self._bracket = ((c0, s0), (c1, s1))
            return
        (a, sa), (b, sb) = self._bracket
        if s1 * sb < 0:
            self._bracket = ((b, sb), (c1, s1))  # the old end b is the one kept
        else:
            self._bracket = ((a, sa / 2), (c1, s1))  # Illinois: halve the kept end's value
