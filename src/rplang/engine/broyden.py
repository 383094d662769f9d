"""Case 2 of an n-D mapping: a correction session by Broyden's method (the paper's §4.1, last paragraph).

The n-D twin of :mod:`rplang.engine.secant`. While the object is grasped a
motion changes the m signals, so the robot corrects by root finding in n
dimensions: find the cumulative correction c (n,) at which the signal
h(c) = f_real(x0 + c) (m,) is back at the reference (0). The session keeps
the stack of (c_i, s_i); when it ends at c_final, the object's offset at
reading i was c_i - c_final, and each motion yields one n-D data tuple —
the paper's stack of corrections, unchanged.

The first step comes from f_est: c_1 = -f_est⁻¹(s_0). f_est is asked for at the first step that needs it
(``fit``), not when the session opens: a session whose first reading is already within SNR ends without a
motion, and costs no refit of the estimate (issue 20), as in the 1-D session. Then the Jacobian
estimate B (m×n, initially f_est's at s_0) takes Broyden's "good" rank-one
update after every motion,

    B += (Δs - B·Δc) Δcᵀ / (Δcᵀ Δc),

(the secant condition B·Δc = Δs, the least change to B), and the step is
c ← c - B⁺·s, solved in the least-squares sense with each signal weighted by
1/SNR (m > n sensor expressions). The safeguards are the 1-D session's:

* an update from a Δs within the noise (every |Δs_j| ≤ SNR_j) would fit the
  noise: B is kept, and the step is doubled with every such motion, so a
  guess far too steep does not creep;
* every correction is clamped to RANGE, per dimension; a step that cannot
  move (all at a RANGE limit) first stays put to read again — one spike can
  fake a direction out of RANGE — and only then raises
  :class:`~rplang.engine.secant.SessionError`, as do more than
  MAXCORRECTIONS motions and a non-finite reading (a dimension held at its
  limit while the others jitter in the noise ends so: the error names RANGE);
* a wrong initial B (a sign flipped, a sensor that sees another dimension)
  is what the update repairs: the first motion measures Δs along Δc and B
  then predicts that direction right. A B that stays singular (no sensor
  sees a dimension) moves nothing there and ends in the MAXCORRECTIONS error
  that names the mapping;
* a session that ends in an error yields no tuple.

With one dimension and one signal, Broyden's update *is* the secant; the 1-D
mappings keep :mod:`rplang.engine.secant` (bracketing, the partner
reading), and their decisions are untouched by this module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from rplang.engine.dataset import FloatArray
from rplang.engine.ndchangefn import LocalLinearEstimate, solve
from rplang.engine.secant import SessionError

__all__ = ["BroydenSession", "SessionError"]

#: A correction that moves less than this (mm or deg, along every dimension) does not move.
STUCK = 1e-9


@dataclass(slots=True)
class _Reading:
    correction: FloatArray  # cumulative correction c (n,), mm or deg
    total: FloatArray  # sum of the signals read here (m,)
    count: int = 0

    @property
    def signal(self) -> FloatArray:
        mean: FloatArray = self.total / self.count
        return mean


@dataclass
class BroydenSession:
    """The state of one Case 2 session of one n-D mapping.

    ``fit`` makes f_est when a step first needs it (then it is kept: S does not change during a session);
    ``lambda: est`` for one at hand. ``snr``: (m,) signal units; ``ranges``: (n, 2) mm or deg.
    """

    fit: Callable[[], LocalLinearEstimate]
    snr: FloatArray
    ranges: FloatArray
    max_corrections: int
    name: str = "mapping"
    readings: list[_Reading] = field(default_factory=list)
    done: bool = False
    jacobian: FloatArray | None = None  # B, from f_est at the first signal
    _quiet: int = 0  # motions in a row whose signal change stayed within the noise
    _held: bool = False  # the last step stayed put to read again
    _estimate: LocalLinearEstimate | None = field(default=None, init=False, repr=False)  # fit's, once asked

    @property
    def n(self) -> int:
        return len(self.ranges)

    @property
    def motions(self) -> int:
        return max(0, len(self.readings) - 1)

    @property
    def correction(self) -> FloatArray:
        """The cumulative correction (n,) the robot stands at now."""
        return self.readings[-1].correction.copy() if self.readings else np.zeros(self.n)

    def f_est(self) -> LocalLinearEstimate:
        """The estimate the steps read: ``fit``'s, made once."""
        if self._estimate is None:
            self._estimate = self.fit()
        return self._estimate

    def observe(self, signal: FloatArray) -> bool:
        """Record a reading (m,) at the current correction; True (and done) when every signal is within SNR."""
        signal = np.asarray(signal, dtype=float)
        if not np.isfinite(signal).all():
            raise SessionError(f"{self.name}: a signal is not a number ({signal.tolist()})")
        if not self.readings:
            self.readings.append(_Reading(np.zeros(self.n), np.zeros_like(signal)))
        reading = self.readings[-1]
        reading.total = reading.total + signal
        reading.count += 1
        if (np.abs(reading.signal) <= self.snr).all():
            self.done = True
        return self.done

    def next_correction(self) -> FloatArray:
        """The cumulative correction (n,) to move to next (the signal must have been observed)."""
        if self.done:
            return self.correction
        if self.motions >= self.max_corrections:
            raise SessionError(
                f"{self.name}: the signals did not reach the reference after {self.max_corrections} "
                "corrections (MAXCORRECTIONS); is RANGE wide enough, is every SNR above its noise, and does "
                "some sensor see every dimension?"
            )
        current = self.correction
        c = np.clip(self._step(), self.ranges[:, 0], self.ranges[:, 1])
        if (np.abs(c - current) < STUCK).all():
            if not self._held:
                self._held = True  # one reading (a spike) can fake a direction out of RANGE: read again here
                return current
            raise SessionError(
                f"{self.name}: the correction is stuck at {_show(c)} (a RANGE limit?) while the signals are "
                f"still {_show(self.readings[-1].signal)} away from the reference"
            )
        self._held = False
        self.readings.append(_Reading(c, np.zeros_like(self.snr)))
        return c.copy()

    def tuples(self) -> list[tuple[FloatArray, FloatArray]]:
        """Once done: one (offset (n,), signal (m,)) tuple per motion (the paper's stack)."""
        if not self.done or self.motions == 0:  # no motion, no tuple (and no fit for a reference)
            return []
        last = self.readings[-1]
        jacobian = self.jacobian if self.jacobian is not None else self.f_est().jacobian(last.signal)
        # "Within SNR" is not "at the reference": the session stops at the first reading inside the noise,
        # on the side it came from. Where the reference lies is the last correction minus the offset its
        # residual signal still shows, by B; without that, every tuple's offset leans towards the start.
        reference = last.correction - solve(jacobian, last.signal, self.snr)
        return [(r.correction - reference, r.signal) for r in self.readings[:-1]]

    # ---- the step
    def _step(self) -> FloatArray:
        current = self.readings[-1]
        s1 = current.signal
        if self.jacobian is None:
            self.jacobian = self.f_est().jacobian(s1)
        if len(self.readings) == 1:
            return current.correction - self.f_est().inverse(s1)
        previous = self.readings[-2]
        dc, ds = current.correction - previous.correction, s1 - previous.signal
        if (np.abs(ds) <= self.snr).all():  # the signals have not moved beyond the noise: keep B, double the step
            self._quiet += 1
        elif dc @ dc > 0:
            self._quiet = 0
            self.jacobian = self.jacobian + np.outer(ds - self.jacobian @ dc, dc) / (dc @ dc)
        step: FloatArray = -solve(self.jacobian, s1, self.snr) * 2.0**self._quiet
        return current.correction + step


def _show(values: FloatArray) -> str:
    return "(" + ", ".join(f"{v:g}" for v in values) + ")"
