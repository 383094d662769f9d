"""The engine's records, without numpy: a data tuple, and what one execution did with a mapping.

Both cross module boundaries — the data set, the store, the report, plots and
``rp calib`` all speak :class:`DataTuple`; the engine fills an
:class:`ExecutionStats` during an execution and the report keeps that same
object as the execution's record. Nothing here imports numpy, so a report can
be read (and a program checked) without it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple


class DataTuple(NamedTuple):
    """One element of S: offset ``x`` (mm or deg), signal ``s`` relative to s_ref, when and how it was gathered.

    A named tuple, so that the store's rows and CSV lines unpack to it in the same field order.
    """

    x: float
    s: float
    time: float  # s of the calibration clock
    source: str  # one of rplang.engine.dataset.SOURCES
    execution: int  # 0 for the INITIAL TABLE


class NdTuple(NamedTuple):
    """One element of an n-D mapping's S: offsets ``x`` (mm or deg, one per dimension), signals ``s`` relative
    to s_ref (one per sensor expression), when and how it was gathered (as :class:`DataTuple`)."""

    x: tuple[float, ...]
    s: tuple[float, ...]
    time: float
    source: str
    execution: int


@dataclass(slots=True)
class ExecutionStats:
    """What one execution did with one mapping: the engine fills it, the report keeps it."""

    case: int = 1  # 1 (MODIFIES FALSE) or 2 (MODIFIES TRUE)
    hit: bool | None = None  # Case 1: update at the estimate's pose; Case 2: at most one corrective motion
    corrections: int = 0  # Case 2 motions
    searches: int = 0  # Case 1 updates away from the estimate's pose (the program searched)
    updates: int = 0
    within_tolerance: bool | None = None  # Case 1: every update's offset within TOLERANCE of x_est (not a hit)
    readings: int = 0  # signal readings taken for the mapping (each of SAMPLES counts; s_ref's do not)
    x_est: float | None = None  # the first estimate of the object's offset (mm or deg)
    x_true: float | None = None  # the true offset, where the backend knows it (reports only)
    signal: float | None = None  # the first signal of the execution (relative to s_ref)
    tuples_added: int = 0
    # An n-D mapping: the first estimate, the truth and the first signal, one value per dimension (signal);
    # x_est, x_true and signal then hold the first dimension's.
    x_est_all: tuple[float, ...] | None = None
    x_true_all: tuple[float, ...] | None = None
    signal_all: tuple[float, ...] | None = None

    @property
    def searched(self) -> bool:
        """Case 1: did the program have to search (an update missed the estimate)?"""
        return self.searches > 0

    def record_hit(self, hit: bool) -> None:
        self.hit = hit if self.hit is None else self.hit and hit

    def record_within_tolerance(self, within: bool) -> None:
        self.within_tolerance = within if self.within_tolerance is None else self.within_tolerance and within

    def to_json(self) -> dict[str, Any]:
        """The report's form (schema rplang.report/2): ``searched`` as a truth value."""
        data: dict[str, Any] = {
            "case": self.case, "hit": self.hit, "corrections": self.corrections, "searched": self.searched,
            "updates": self.updates, "within_tolerance": self.within_tolerance, "readings": self.readings,
            "x_est": self.x_est, "x_true": self.x_true, "signal": self.signal, "tuples_added": self.tuples_added,
        }  # fmt: skip
        if self.x_est_all is not None or self.x_true_all is not None:  # an n-D mapping's (1-D reports unchanged)
            data.update(x_est_all=self.x_est_all, x_true_all=self.x_true_all, signal_all=self.signal_all)
        return data
