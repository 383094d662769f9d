"""What the run's two bindings of mappings share: :mod:`rplang.calibrations` (1-D) and :mod:`rplang.ndcalibrations`.

What to say when a mapping's readings fail (:class:`CalibrationUseError` and its messages), the frame a
mapping's dimensions are meant in (:func:`task_axes`), and the store both persist in
(:class:`CalibrationStore`), :func:`trimmed_mean` (SAMPLES), and a reference signal measured or given
(:func:`reference_signal`, :func:`reference_given`). A sensor combination's signal
(:func:`combination_mean`) is the 1-D binding's alone: the n-D binding sums its expressions itself (a call a
reading fewer). Both bindings import this module; the 1-D one makes the n-D one, which reaches it back only through the
protocol :class:`~rplang.ndcalibrations.Owner` (no import circle).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol

from rplang.backends.base import Backend, BackendError, sensor_reader
from rplang.engine.record import DataTuple, NdTuple
from rplang.geometry import Pose

if TYPE_CHECKING:
    from rplang.engine.spec import MappingSpec

#: Readings averaged to measure a reference signal s_ref.
REFERENCE_SAMPLES = 10

#: Receives the engine's decisions as events (rp run --trace).
Trace = Callable[[dict[str, Any]], None]


def combination_mean(backend: Backend, terms: Sequence[tuple[str, float]], n: int) -> Callable[[], float]:
    """``mean()``: the :func:`trimmed_mean` of n readings of ``Σ k · sensor``, each sensor read in the order of
    ``terms`` per reading, through its reader (:func:`~rplang.backends.base.sensor_reader`).

    What a mapping's signal reads on every call, so for one or two terms (every shipped mapping) the readings
    and their mean are one function, written out: a call a signal instead of three (a reader, its list and the
    mean), the same float — the same expressions in the same order (a written-out ``k1 * a + k2 * b`` differs
    from ``sum(k * read() ...)`` at most in the sign of a zero, which the mean, a ``sum`` too, takes off again).
    Which readings the mean keeps is decided here, once (:func:`_kept`), for any number of terms. One reading
    (SAMPLES 1, the default: every Case 2 correction of the shipped task) is its own mean: ``0.0 + v`` is what
    ``sum([v]) / 1`` gives, the sign of a zero included (``sum`` adds to 0; ``/ 1`` changes no bit), without the
    list, its sort, slice and sum.
    """
    first, last, kept = _kept(n)
    reads = [(sensor_reader(backend, name), k) for name, k in terms]
    if len(reads) == 1:
        ((read, k),) = reads
        if n == 1:
            return lambda: 0.0 + k * read()

        def mean() -> float:
            return sum(sorted([k * read() for _ in range(n)])[first:last]) / kept

        return mean
    if len(reads) == 2:
        (read1, k1), (read2, k2) = reads
        if n == 1:
            return lambda: 0.0 + (k1 * read1() + k2 * read2())

        def mean_of_two() -> float:
            return sum(sorted([k1 * read1() + k2 * read2() for _ in range(n)])[first:last]) / kept

        return mean_of_two
    return lambda: sum(sorted([sum(k * read() for read, k in reads) for _ in range(n)])[first:last]) / kept


class CalibrationUseError(Exception):
    """A mapping was used wrongly at run time (update before getCorrection, a secant that cannot go on)."""


class StoredCalibration(Protocol):
    """What a store gives back for one mapping."""

    @property
    def id(self) -> int: ...
    @property
    def s_ref(self) -> float | None: ...
    @property
    def s_ref_time(self) -> float | None: ...
    @property
    def tuples(self) -> Sequence[DataTuple]: ...
    @property
    def track_drift(self) -> float: ...
    @property
    def nd_tuples(self) -> Sequence[NdTuple]: ...
    @property
    def s_refs(self) -> Sequence[float] | None: ...


class GrowingTuples(Protocol):
    """A data set S as a store reads a span of it when a group of executions commits
    (:class:`~rplang.engine.dataset.DataSet`): S only grows while its generation stays."""

    @property
    def generation(self) -> int: ...
    def since(self, start: int) -> list[DataTuple]: ...


#: (mapping id, S, start, stop): S's tuples [start, stop), what an execution added, read when its group commits.
TupleSpan = tuple[int, GrowingTuples, int, int]


class CalibrationStore(Protocol):
    """Where the calibrations persist (rplang.store.Store is one)."""

    def open_mapping(
        self, spec: MappingSpec, frame: Pose, sensors: Mapping[str, Mapping[str, str]] | None = None
    ) -> tuple[StoredCalibration, str | None]: ...
    def save_reference(self, mapping_id: int, s_ref: float, when: float) -> None: ...
    def save_references(self, mapping_id: int, s_ref: Sequence[float], when: float) -> None: ...
    def commit_execution(
        self,
        run: int,
        number: int,
        clock: float,
        tuples: Iterable[tuple[int, DataTuple]],
        error: str | None = None,
        track_drift: Iterable[tuple[int, float]] = (),
        hits: Iterable[tuple[int, bool]] = (),
        nd_tuples: Iterable[tuple[int, NdTuple]] = (),
        spans: Iterable[TupleSpan] = (),
    ) -> None: ...
    def last_clock(self) -> float: ...


def trimmed_mean(readings: Sequence[float]) -> float:
    """The mean of the readings, the highest and the lowest left out when there are three or more.

    A motor-switching spike (0.1-0.2 V, 20-40 counts on the GP2D12's ADC) is one
    reading far off; in a plain mean of 8 it still moves the signal by 2.5-5
    counts, as much as the SNR. On the paper's task (20 seeds x 100, SAMPLES 8)
    Distance searches per 100 fell from 4.35 to 3.80 at 10 mV and from 5.25 to
    5.05 at 20 mV; seeds 21-60: 4.08 to 3.88 and 5.80 to 5.58.
    """
    first, last, kept = _kept(len(readings))
    return sum(sorted(readings)[first:last]) / kept


def _kept(n: int) -> tuple[int, int, int]:
    """Of n readings, sorted: the slice the trimmed mean sums, and how many it keeps (all of fewer than three).

    Summing one or two readings sorted gives the bits their sum unsorted gives (``a + b`` is ``b + a``, the
    sign of a zero included, as ``sum`` starts from 0), so one rule serves every n.
    """
    return (0, n, n) if n < 3 else (1, n - 1, n - 2)


def reference_signal(backend: Backend, spec: MappingSpec, position: Pose | None = None) -> float:
    """s_ref of a mapping: the backend presents the object at the reference; its signal, averaged."""
    readings = backend.measure_reference(spec.sensors.sensors, REFERENCE_SAMPLES, position)
    return sum(k * readings[name] for name, k in spec.sensors.terms)


def reference_failed(name: str, why: str) -> str:
    """What to say when s_ref of mapping ``name`` cannot be measured, and what to do about it."""
    return (
        f"measuring the reference signal s_ref of mapping {name} failed: {why}. s_ref is measured at the "
        f"mapping's first use with the object presented at its reference and the robot where the program has "
        f"brought it: use {name} first where its sensors see the object (its POSITION, or with the object in "
        f"the gripper), call reference({name}) at such a point, or give s_ref as a number: REFERENCE <signal>;"
    )


def reference_given(name: str) -> str:
    """What to say when reference(name) meets a REFERENCE row that gives s_ref as a number."""
    return (
        f"reference({name}): the REFERENCE row of {name} gives s_ref as a number; "
        "remove the number to measure s_ref here, or this call to keep the number"
    )


def reference_unread(name: str, error: BackendError) -> str:
    """What to say when reference(name) cannot read the sensors."""
    return (
        f"reference({name}) could not read the sensors: {error}. Call it where the sensors see the object at "
        "its reference"
    )


def task_axes(spec: MappingSpec, position: Pose) -> Pose:
    """The frame whose axes the mapping's DIMENSION is meant in: its POSITION's tool frame or the world's."""
    return position.world_axes() if spec.frame == "world" else position
