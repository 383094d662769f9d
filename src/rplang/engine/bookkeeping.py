"""What every live calibration keeps per execution, 1-D or n-D: the execution, the clock, s_ref, the stats.

:class:`~rplang.engine.calibration.Calibration` (a number per signal) and
:class:`~rplang.engine.ndcalibration.NdCalibration` (a vector) keep the
same bookkeeping around their estimates, so it lives here once: the
execution's number and fresh :class:`~rplang.engine.record.ExecutionStats`
at its start, the time of the last reading (AGE counts back from it), s_ref
and when it was measured, the last Case 1 estimate's signal (what an update
pairs with), and :class:`~rplang.engine.casetwo.Case2`'s session state.
Plain attributes and one-line methods: 1-D calls them once or twice an
execution, so they cost what they did inside the class.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar

from rplang.engine.casetwo import Case2
from rplang.engine.record import ExecutionStats
from rplang.engine.spec import MappingSpec

#: A signal: a float (1-D) or an array of one per sensor expression (n-D).
Signal = TypeVar("Signal")


class Bookkeeping(Case2, Generic[Signal]):
    """The per-execution state of a calibration whose signals are ``Signal``s; subclasses fit and correct."""

    def __init__(self, spec: MappingSpec) -> None:
        self.spec = spec
        self.s_ref: Signal | None = None
        self.s_ref_time: float | None = None
        self.execution = 0
        self.now = 0.0
        self.track_drift = 0.0  # REFERENCE TRACK: the smoothed residual of updates (kept in the store; 1-D only)
        self.stats = ExecutionStats(case=2 if spec.modifies else 1)
        self.session: Any = None  # Case 2: the open session
        self._last_signal: Signal | None = None
        self._last_estimate: Signal | None = None
        self._settled = False  # Case 2: a session just ended at the reference (atReference answers TRUE)
        self._observed: int | None = None  # Case 2: the number of the reading the session saw last

    def observed(self, time: float) -> None:
        """A signal was read at ``time`` (s): AGE windows count back from it."""
        self.now = time

    def set_reference(self, s_ref: Signal, time: float) -> None:
        self.s_ref, self.s_ref_time = s_ref, time

    def start_execution(self, number: int) -> None:
        self.execution = number
        self.stats = ExecutionStats(case=2 if self.spec.modifies else 1)
        self._last_signal = self._last_estimate = None
        self.session = None
        self._settled = False

    @property
    def last_signal(self) -> Signal | None:
        """The signal the last Case 1 estimate was made for (what update pairs with its offset)."""
        return self._last_signal
