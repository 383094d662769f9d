"""What a 1-D and an n-D calibration share of Case 2: atReference, and a session's end (its tuples).

:class:`~rplang.engine.calibration.Calibration` drives a secant
:class:`~rplang.engine.secant.CorrectionSession`,
:class:`~rplang.engine.ndcalibration.NdCalibration` a Broyden
:class:`~rplang.engine.broyden.BroydenSession`; the signal is a number or a
vector. The bookkeeping around the session is the same and lives here once:
each reading is seen once (getCorrection's and atReference's share one), a
session that reaches the reference adds one tuple per motion and is a hit
with at most one motion, and one that fails is dropped without a tuple.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, Protocol

from rplang.engine.errors import CalibrationError
from rplang.engine.record import ExecutionStats
from rplang.engine.secant import SessionError


class Session(Protocol):
    """A correction session: readings in, done when at the reference, one tuple per motion once done."""

    @property
    def done(self) -> bool: ...

    @property
    def motions(self) -> int: ...

    def observe(self, signal: Any) -> bool: ...

    def tuples(self) -> Sequence[tuple[Any, Any]]: ...


class Case2(ABC):
    """The Case 2 bookkeeping of a calibration; subclasses hold ``session`` and ``stats`` and add tuples."""

    session: Any  # the open Session, or None
    stats: ExecutionStats
    _settled: bool  # a session just ended at the reference (atReference answers TRUE)
    _observed: int | None  # the number of the reading the session saw last

    @abstractmethod
    def add(self, x: Any, s: Any, time: float, source: str) -> None: ...

    @abstractmethod
    def in_dead_band(self, signal: Any) -> bool: ...

    def settle(self, signal: Any, time: float, reading: int | None = None) -> bool:
        """atReference: True when within SNR; closes an open Case 2 session.

        Right after getCorrection has declared the reference reached (and
        returned HERE), the answer is that decision: a second noisy reading at
        the same place must not reopen what the session closed.
        """
        if self._settled:
            self._settled = False
            return True
        if self.session is not None:
            try:
                done = self._observe(self.session, signal, reading)
            except SessionError as error:
                self.session = None
                raise CalibrationError(str(error)) from None
            if done:
                self._close(time)
            return done
        return self.in_dead_band(signal)

    def _observe(self, session: Session, signal: Any, reading: int | None) -> bool:
        """The session sees the reading (once: the readings at one correction are averaged)."""
        if reading is not None and reading == self._observed:
            return session.done
        self._observed = reading
        return session.observe(signal)

    def _close(self, time: float) -> None:
        session, self.session = self.session, None
        if session is None:
            return
        self._settled = True
        self.stats.record_hit(session.motions <= 1)
        for x, s in session.tuples():
            self.add(x, s, time, "secant")
