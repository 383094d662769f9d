"""The backend protocol: what a robot cell (real or simulated) offers the language.

A backend owns the robot, its sensors and its actions. The interpreter only
talks to it through :class:`Backend`; a backend never imports the
interpreter. The sensors and actions it declares become callable names in
programs (``Sensor1()``, ``vacuumOn()``), checked before anything moves.

Units: poses in mm and degrees, times in seconds, sensor readings in the
sensor's own unit (ADC counts for the paper's distance sensors).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from functools import partial
from typing import Protocol, runtime_checkable

from rplang.geometry import Pose
from rplang.records import record

#: What an action may take and return: numbers, truth values, strings, poses.
ActionValue = float | bool | str | Pose | None


#: Seeds are whole numbers 0 <= seed < SEED_LIMIT: numpy's generators refuse negative ones, and the
#: calibration store keeps a run's seed in a signed 64-bit column.
SEED_LIMIT = 2**63


def valid_seed(seed: int) -> int:
    """``seed`` if 0 <= seed < :data:`SEED_LIMIT`; else ``ValueError`` saying what a seed is."""
    if not 0 <= seed < SEED_LIMIT:
        raise ValueError(f"a seed is a whole number from 0 to 2**63 - 1, got {seed}")
    return seed


#: A taught pose of the cell, or a table of them (a pallet's places), which a program reads as a list.
Taught = Pose | tuple[Pose, ...]


class BackendError(Exception):
    """The cell refused or failed (a sensor fault, a workspace violation, a failed grasp)."""


@record(slots=True)
class SensorInfo:
    """A sensor as programs see it: ``name()`` returns a reading in ``unit``.

    ``kind``, ``characteristic`` and ``mount`` describe the physical sensor, ``serial`` which unit of it is
    fitted (a serial number; the simulator's: its cell's ``units`` number), each empty where the backend
    cannot tell. The store keeps that description with every mapping that reads the sensor, and archives
    the mapping's data when it changes: data learnt with one sensor never calibrates another silently.
    """

    name: str
    unit: str = ""
    doc: str = ""
    kind: str = ""  # "distance", "force", …
    characteristic: str = ""  # the signal's curve, in words and numbers
    mount: str = ""  # where it sits and looks
    serial: str = ""  # which unit: another unit of the same type has its own gain and offset

    def description(self) -> dict[str, str]:
        """What the store compares between runs: kind, characteristic, unit, mount, serial."""
        return {
            "kind": self.kind,
            "characteristic": self.characteristic,
            "unit": self.unit,
            "mount": self.mount,
            "serial": self.serial,
        }


@record(slots=True)
class ActionInfo:
    """An action as programs see it: ``name(arg, ...)`` with ``arity`` arguments."""

    name: str
    arity: int = 0
    returns: str = "none"  # "none", "number", "bool", "string" or "pose"
    doc: str = ""


@runtime_checkable
class Backend(Protocol):
    """A robot cell. Every method may raise :class:`BackendError`."""

    name: str

    def sensors(self) -> Mapping[str, SensorInfo]:
        """The sensors programs may read, by name."""
        ...

    def actions(self) -> Mapping[str, ActionInfo]:
        """The actions programs may call, by name."""
        ...

    def poses(self) -> Mapping[str, Taught]:
        """Taught poses (or tables of them) the program may refer to by name (may be empty)."""
        ...

    def reset(self, execution: int) -> None:
        """Prepare execution number ``execution`` (1-based): new part, robot at home."""
        ...

    def pose(self) -> Pose:
        """The robot's current pose (``HERE``)."""
        ...

    def move(self, target: Pose, kind: str) -> None:
        """Move to ``target``; ``kind`` is ``"PTP"`` or ``"LIN"``."""
        ...

    def read(self, sensor: str) -> float:
        """One reading of ``sensor``; waits for the sensor's next update."""
        ...

    def measure_reference(self, sensors: Sequence[str], samples: int, position: Pose | None = None) -> dict[str, float]:
        """Present the object at its reference and return each sensor's mean reading, the robot where it is.

        ``position`` is the mapping's POSITION: an object the gripper holds is presented as if it had been
        grasped at its nominal place with the tool at ``position``. A simulator places the object itself; a
        real cell asks the operator.
        """
        ...

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        """Perform a named action."""
        ...

    def wait(self, seconds: float) -> None:
        """Let ``seconds`` pass."""
        ...

    def time(self) -> float:
        """The cell's clock in seconds."""
        ...

    def stop(self) -> None:
        """Stop all motion now (called on every error before the process exits)."""
        ...


@runtime_checkable
class GuardsMotions(Protocol):
    """A backend that can stop a motion on a condition (``MOVE LIN p UNTIL cond;``).

    A real driver maps it to the controller's own guarded move (a KRL interrupt, RAPID's ``SearchL``, a UR
    "until contact"); the simulator steps the tool along the path at the sensors' update period.
    """

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        """Move towards ``target`` and stop as soon as ``until()`` is TRUE; True if it stopped early.

        ``until`` is checked before the motion starts and then at every sensor update along the path; the
        tool stops where it first held (within one update period's travel). If it never holds, the motion
        ends at ``target`` and the result is False.
        """
        ...


@runtime_checkable
class HandsReaders(Protocol):
    """A backend that hands out a sensor's reading as a function of its own (:func:`sensor_reader`).

    What the calibrations ask of a mapping's sensor for a whole run, once, and then call for every
    reading: one call a reading instead of :meth:`Backend.read`'s two (its lookup of the sensor, then the
    sensor's own reading). A backend that offers none is read through ``read``.
    """

    def reader(self, sensor: str) -> Callable[[], float]:
        """``read(sensor)`` as a function: every call is one reading, the same as ``read(sensor)`` then, its
        faults included (an unknown sensor's at the reading, as ``read``'s)."""
        ...


def sensor_reader(backend: Backend, sensor: str) -> Callable[[], float]:
    """The function that reads ``sensor`` on ``backend``: its own (:class:`HandsReaders`), else ``read`` bound to
    the name.

    A :class:`DelegatingBackend` hands out none, so a wrapper that sees every ``read`` (a tracer, a test's
    script, a recorder) keeps seeing every reading.
    """
    if isinstance(backend, HandsReaders):
        return backend.reader(sensor)
    return partial(backend.read, sensor)


@record(slots=True)
class Description:
    """Where a run's numbers came from: the random seed and the cell file, where the backend has them."""

    seed: int | None = None
    cell: str | None = None  # the cell file's path


@runtime_checkable
class Describes(Protocol):
    """A backend that can say which seed and cell file it runs with (reports name them)."""

    def describe(self) -> Description:
        """The seed and the cell file (each None where the backend has none)."""
        ...


@runtime_checkable
class GroundTruth(Protocol):
    """A backend that knows the truth a real cell hides (a simulator): for reports, plots and oracles."""

    def truth(self, frame: Pose, kind: str, axis: str) -> float | None:
        """The object's true offset from ``frame`` along a mapping's dimension (mm or deg), None if unknown."""
        ...

    def true_curve(
        self,
        frame: Pose,
        kind: str,
        axis: str,
        terms: Sequence[tuple[str, float]],
        span: tuple[float, float],
        points: int = 49,
        position: Pose | None = None,
    ) -> list[tuple[float, float]]:
        """The noise-free change function (offset, s - s_ref) over ``span``; empty if unknown.

        ``frame`` holds the axes the offset is meant along (a mapping's task axes: its POSITION, or the
        world's axes at it for FRAME WORLD); ``position`` is the tool's pose at the reference, the mapping's
        POSITION (default ``frame``): where a sensor on the tool looks from, oriented as the tool is.
        """
        ...


@runtime_checkable
class ResumesClock(Protocol):
    """A backend whose clock restarts at 0 with every run (a simulator) and can be set on instead."""

    def resume_clock(self, seconds: float) -> bool:
        """Read on from ``seconds`` (never back); False if this backend cannot (then the caller offsets it)."""
        ...


def guards_unsupported(backend: str) -> str:
    """The refusal of a backend without :class:`GuardsMotions`."""
    return f"the {backend} backend cannot stop a motion on a condition (MOVE ... UNTIL): it has no move_until"


class DelegatingBackend:
    """A backend that forwards everything to ``inner``: subclass it to change one thing (scripts, tracing).

    It forwards the optional protocols too (:class:`Describes`, :class:`GroundTruth`, :class:`ResumesClock`,
    :class:`GuardsMotions`):
    where ``inner`` does not implement one, it answers as a backend that does not know (no seed, no truth, no
    curve, a clock it cannot set). It hands out no readers (:class:`HandsReaders`): every reading passes its
    ``read``, which a subclass may change.
    """

    def __init__(self, inner: Backend) -> None:
        self.inner = inner
        self.name = inner.name
        self._truth = inner if isinstance(inner, GroundTruth) else None
        self._describes = inner if isinstance(inner, Describes) else None
        self._clock = inner if isinstance(inner, ResumesClock) else None

    def describe(self) -> Description:
        return self._describes.describe() if self._describes is not None else Description()

    def truth(self, frame: Pose, kind: str, axis: str) -> float | None:
        return self._truth.truth(frame, kind, axis) if self._truth is not None else None

    def true_curve(
        self,
        frame: Pose,
        kind: str,
        axis: str,
        terms: Sequence[tuple[str, float]],
        span: tuple[float, float],
        points: int = 49,
        position: Pose | None = None,
    ) -> list[tuple[float, float]]:
        if self._truth is None:
            return []
        return self._truth.true_curve(frame, kind, axis, terms, span, points, position)

    def resume_clock(self, seconds: float) -> bool:
        return self._clock.resume_clock(seconds) if self._clock is not None else False

    def sensors(self) -> Mapping[str, SensorInfo]:
        return self.inner.sensors()

    def actions(self) -> Mapping[str, ActionInfo]:
        return self.inner.actions()

    def poses(self) -> Mapping[str, Taught]:
        return self.inner.poses()

    def reset(self, execution: int) -> None:
        self.inner.reset(execution)

    def pose(self) -> Pose:
        return self.inner.pose()

    def move(self, target: Pose, kind: str) -> None:
        self.inner.move(target, kind)

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        """Forwarded to ``inner``; a backend without guarded motions refuses one (a BackendError)."""
        if not isinstance(self.inner, GuardsMotions):
            raise BackendError(guards_unsupported(self.inner.name))
        return self.inner.move_until(target, kind, until)

    def read(self, sensor: str) -> float:
        return self.inner.read(sensor)

    def measure_reference(self, sensors: Sequence[str], samples: int, position: Pose | None = None) -> dict[str, float]:
        return self.inner.measure_reference(sensors, samples, position)

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        return self.inner.act(action, args)

    def wait(self, seconds: float) -> None:
        self.inner.wait(seconds)

    def time(self) -> float:
        return self.inner.time()

    def stop(self) -> None:
        self.inner.stop()
