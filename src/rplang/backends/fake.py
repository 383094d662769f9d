"""A recording fake backend for tests: scripted sensors, logged commands.

Nothing is simulated. Every command is appended to :attr:`FakeBackend.log`
as a tuple, so a test can assert what a program did. Sensor values are
scripted per sensor:

* a number: every reading returns it;
* a sequence: readings consume it in order, and the last value repeats;
* a callable ``f(backend) -> float``: called for each reading (it can look
  at ``backend.pose()`` to fake a world);
* ``None`` or NaN as a reading: a sensor fault.

A guarded motion (``MOVE … UNTIL``) checks its condition twice: before it
starts (met: no motion) and at its target.

The default set of sensors and actions is the paper's cell (two distance
sensors, a force sensor, a vacuum gripper), so the paper's program checks
and runs on it unchanged. The reference reading of each sensor is its value
at the reference, given by ``reference`` (default: the scripted value, the
first one of a sequence, 0 for a callable).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from rplang.backends.base import ActionInfo, ActionValue, BackendError, Description, SensorInfo
from rplang.geometry import Pose

Script = float | Sequence[float | None] | Callable[["FakeBackend"], float | None]

PAPER_SENSORS: dict[str, Script] = {"Sensor1": 400.0, "Sensor2": 400.0, "ForceZ": 10.0}
PAPER_ACTIONS: dict[str, ActionInfo] = {
    "vacuumOn": ActionInfo("vacuumOn", 0, doc="switch the vacuum gripper on"),
    "vacuumOff": ActionInfo("vacuumOff", 0, doc="switch the vacuum gripper off"),
}


class FakeBackend:
    """A backend that does what it is told and records it."""

    name = "fake"

    def __init__(
        self,
        sensors: Mapping[str, Script] | None = None,
        actions: Mapping[str, ActionInfo] | None = None,
        *,
        reference: Mapping[str, float] | None = None,
        poses: Mapping[str, Pose | tuple[Pose, ...]] | None = None,
        home: Pose | None = None,
        action_results: Mapping[str, Callable[..., ActionValue]] | None = None,
        seed: int | None = None,
    ) -> None:
        self._scripts: dict[str, Script] = dict(PAPER_SENSORS if sensors is None else sensors)
        self._actions = dict(PAPER_ACTIONS if actions is None else actions)
        self._reference = dict(reference or {})
        self._poses = dict(poses or {})
        self._results = dict(action_results or {})
        self.home = home or Pose(0.0, 0.0, 500.0, 0.0, 180.0, 0.0)
        self._pose = self.home
        self._cursor: dict[str, int] = {}
        self._clock = 0.0
        self.seed = seed
        self.log: list[tuple[Any, ...]] = []
        self.stopped = False

    # -- declarations
    def describe(self) -> Description:
        return Description(self.seed)

    def sensors(self) -> Mapping[str, SensorInfo]:
        return {name: SensorInfo(name) for name in self._scripts}

    def actions(self) -> Mapping[str, ActionInfo]:
        return self._actions

    def poses(self) -> Mapping[str, Pose | tuple[Pose, ...]]:
        return self._poses

    # -- commands
    def reset(self, execution: int) -> None:
        self.log.append(("reset", execution))
        self._pose = self.home

    def pose(self) -> Pose:
        return self._pose

    def move(self, target: Pose, kind: str) -> None:
        self.log.append(("move", kind, target))
        self._clock += 0.5
        self._pose = target

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        """A guarded motion in two checks: before it starts (met: no motion) and at ``target``."""
        if until():
            self.log.append(("move_until", kind, target, True))
            return True
        self.move(target, kind)
        met = until()
        self.log.append(("move_until", kind, target, met))
        return met

    def read(self, sensor: str) -> float:
        script = self._scripts.get(sensor)
        if script is None:
            raise BackendError(f"no sensor named '{sensor}'")
        value: float | None
        if callable(script):
            value = script(self)
        elif isinstance(script, int | float):
            value = float(script)
        else:
            i = self._cursor.get(sensor, 0)
            value = script[min(i, len(script) - 1)]
            self._cursor[sensor] = i + 1
        self._clock += 0.04
        if value is None or not math.isfinite(value):
            self.log.append(("read", sensor, None))
            raise BackendError(f"sensor {sensor} returned no valid reading")
        self.log.append(("read", sensor, value))
        return float(value)

    def measure_reference(self, sensors: Sequence[str], samples: int, position: Pose | None = None) -> dict[str, float]:
        self.log.append(("reference", tuple(sensors)))
        out = {}
        for name in sensors:
            if name in self._reference:
                out[name] = float(self._reference[name])
            else:
                out[name] = _first_value(self._scripts.get(name))
        return out

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        if action not in self._actions:
            raise BackendError(f"no action named '{action}'")
        self.log.append(("act", action, tuple(args)))
        result = self._results.get(action)
        return result(*args) if result is not None else None

    def wait(self, seconds: float) -> None:
        self.log.append(("wait", seconds))
        self._clock += seconds

    def time(self) -> float:
        return self._clock

    def stop(self) -> None:
        self.log.append(("stop",))
        self.stopped = True

    # -- for tests
    def commands(self, kind: str) -> list[tuple[Any, ...]]:
        """The logged commands of one kind ("move", "read", "act", ...)."""
        return [entry for entry in self.log if entry[0] == kind]


def _first_value(script: Script | None) -> float:
    if isinstance(script, int | float):
        return float(script)
    if script is None or callable(script) or not script or script[0] is None:
        return 0.0
    return float(script[0])
