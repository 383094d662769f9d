"""The Universal Robots backend: the language's motions, sensors and actions over ur-rtde.

Safe by construction:

* Every target is checked against the robot file's workspace exactly as the
  simulator checks its cell's (:meth:`Workspace.violation`) before anything
  is sent; the speeds and accelerations are the robot file's, and nothing a
  program does can raise them.
* Before each motion, after it and with each reading the controller's state
  is checked: the connections, emergency and protective stops, the safety
  mode, the robot running and rp's control script running (remote control).
  Any of these, a reading older than ``max_age`` (its RTDE timestamp has not
  advanced) or a controller call that fails is a :class:`SafetyFault`: the
  robot is stopped, the fault is latched, and every later command refuses
  until a new backend is made — the rest of the run sends nothing.
* A reading at or beyond its input's electrical range is a sensor fault (a
  :class:`~rplang.backends.base.BackendError` like the simulator's): the
  execution fails there and the value never reaches the engine.
* The first motion waits for the operator's confirmation (:class:`Site`).

The controller and the site are given (``connect``, ``site``), so the same
code runs on a real controller and on the fake one (:mod:`.fake`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

from rplang.backends.base import ActionInfo, ActionValue, BackendError, Description, SensorInfo
from rplang.backends.ur.pose import from_ur, to_ur
from rplang.backends.ur.robot import AnalogSensor, DigitalAction, ForceAxis, Robot
from rplang.backends.ur.rtde import Controller, Site
from rplang.geometry import Pose

ROBOT_MODE_RUNNING = 7
#: UR safety modes in which the robot may move (normal, reduced).
SAFE_MODES = (1, 2)
SAFETY_MODES = {
    3: "protective stop", 4: "recovery", 5: "safeguard stop", 6: "system emergency stop",
    7: "robot emergency stop", 8: "violation", 9: "fault", 10: "validate joint id", 11: "undefined",
    12: "automatic mode safeguard stop", 13: "system three-position enabling stop",
}  # fmt: skip
POLL_S = 0.002  # one controller cycle at 500 Hz: how often a confirm input is looked at


class SafetyFault(BackendError):
    """The robot cannot go on (a stop, a lost connection, stale data): the run ends."""


class URBackend:
    """A UR robot behind the backend protocol, described by a :class:`Robot` file."""

    name = "ur"

    def __init__(
        self, robot: Robot, connect: Callable[[str], Controller], site: Site, *, seed: int | None = None
    ) -> None:
        self.robot = robot
        self.seed = seed  # the simulated world's seed behind a fake controller (a dry run); None on a robot
        self._connect = connect
        self.site = site
        self.controller: Controller | None = None
        self.fault: str | None = None  # the latched safety fault
        self._confirmed = False
        self._target: Pose | None = None  # the last commanded pose: HERE while the robot stands on it
        self._last_kind = "LIN"
        self._done = True  # what the controller answered to the last motion command
        self._last_stamp = -math.inf  # s: the newest RTDE timestamp seen
        self._offset: float | None = None  # host clock minus RTDE timestamp at the fastest delivery seen (s)
        self._execution = 0

    # ---- declarations (no connection needed: rp check)
    def sensors(self) -> Mapping[str, SensorInfo]:
        return {n: SensorInfo(n, s.unit, s.doc) for n, s in self.robot.sensors.items()}

    def actions(self) -> Mapping[str, ActionInfo]:
        return {n: ActionInfo(n, 0, "none", a.doc) for n, a in self.robot.actions.items()}

    def poses(self) -> Mapping[str, Pose]:
        return self.robot.poses

    def describe(self) -> Description:
        """For reports: the robot file in the cell's place (and a dry run's seed)."""
        return Description(seed=self.seed, cell=self.robot.file)

    # ---- the controller
    def _controller(self) -> Controller:
        if self.fault is not None:
            raise SafetyFault(f"refused: the robot stopped on a fault in execution {self.fault}; clear it, run again")
        if self.controller is None:
            self.site.prepare()
            self.controller = self._connect(self.robot.host)
        return self.controller

    def _halt(self, cause: str) -> SafetyFault:
        """Stop the robot, latch ``cause`` and return the fault to raise."""
        self.stop()
        self.fault = f"{self._execution}: {cause}"
        return SafetyFault(f"{cause}; the robot has stopped")

    def _check(self, when: str) -> Controller:
        """The controller, if it is fit to go on; else stop and raise (``when``: "before the LIN motion", ...)."""
        c = self._controller()
        try:
            cause = self._unfit(c)
        except RuntimeError as error:
            cause = f"the controller failed: {error}"
        if cause is not None:
            raise self._halt(f"{cause} ({when})")
        return c

    def _unfit(self, c: Controller) -> str | None:
        r = c.receive
        if not (r.isConnected() and c.control.isConnected()):
            return f"the connection to the controller at {self.robot.host} was lost"
        stamp = r.getTimestamp()
        if stamp < self._last_stamp:  # ur-rtde parses a garbled package into zeros: time runs back
            return (
                f"the controller sent a malformed data package (its RTDE timestamp went back from "
                f"{self._last_stamp:.3f} s to {stamp:.3f} s)"
            )
        self._last_stamp = stamp
        if r.isEmergencyStopped():
            return "emergency stop"
        if r.isProtectiveStopped():
            return "protective stop"
        mode = r.getSafetyMode()
        if mode not in SAFE_MODES:
            return f"the controller is in safety mode {mode} ({SAFETY_MODES.get(mode, 'unknown')})"
        robot_mode = r.getRobotMode()
        if robot_mode != ROBOT_MODE_RUNNING:
            return f"the robot is not running (robot mode {robot_mode}): power it on and release the brakes"
        if not c.control.isProgramRunning():
            return "rp's control script is not running on the controller: is it in remote control mode?"
        return None

    # ---- the world
    def reset(self, execution: int) -> None:
        """Execution ``execution``: the site's new part, and the robot at home (a PTP motion if it is not).

        After a safety fault nothing happens here: the execution's first command refuses, at its line, so
        the run's report shows the fault where it happened and every later execution fails at once.
        """
        if self.fault is not None:
            return
        self._execution = execution
        self._check("at the start of the execution")
        self.site.new_part(execution)
        if not self.pose().close_to(self.robot.home):
            self.move(self.robot.home, "PTP")
        self._target = self.robot.home

    def pose(self) -> Pose:
        c = self._controller()
        try:
            actual = from_ur(c.receive.getActualTCPPose(), self.robot.frame, near=self._target or self.robot.home)
        except (RuntimeError, ValueError) as error:
            raise self._halt(f"the controller's TCP pose cannot be read: {error}") from None
        # Standing on the commanded pose (within 0.01 mm and 0.01°), HERE is that pose: the program's
        # arithmetic then does not pick up the controller's micrometre jitter.
        return self._target if self._target is not None and actual.close_to(self._target) else actual

    def move(self, target: Pose, kind: str) -> None:
        self._send_motion(target, kind, asynchronous=False)
        self._check(f"during the {kind} motion to {target}")
        if not self._done:
            raise self._halt(f"the controller did not complete the {kind} motion to {target}")
        self._target = target

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        """A guarded motion (``MOVE … UNTIL``, :class:`~rplang.backends.base.GuardsMotions`): towards
        ``target`` until ``until()`` holds, then stopL (or stopJ).

        ``until`` is looked at before anything is sent (a condition that already holds moves nothing, as
        on the simulator), then once per controller cycle (2 ms) while the controller runs the motion
        asynchronously (moveL or moveJ_IK with ``asynchronous``); it typically reads a sensor through
        :meth:`read`. Returns True if the condition stopped the robot (HERE is then where it stopped),
        False if it arrived first. Whatever ends the loop otherwise — a safety fault, a sensor fault in
        the condition, Ctrl-C — stops the robot before it is raised on: no asynchronous motion outlives it.
        """
        self._send_checks(target, kind)
        if until():
            return True
        c = self._send_motion(target, kind, asynchronous=True)
        try:
            while True:
                if until():
                    self.stop()
                    self._target = None
                    self._check(f"after the guarded {kind} motion stopped")
                    return True
                try:
                    running = c.control.getAsyncOperationProgress() >= 0
                except RuntimeError as error:
                    raise self._halt(f"the guarded {kind} motion to {target} failed: {error}") from None
                self._check(f"during the guarded {kind} motion to {target}")
                if not running:
                    self._target = target
                    return False
                self.site.sleep(POLL_S)
        except BaseException:
            if self.fault is None:  # a fault has stopped it already
                self.stop()
            self._target = None
            raise

    def _send_checks(self, target: Pose, kind: str) -> None:
        """A target that is not finite or outside the workspace is refused before anything is sent."""
        self.robot.workspace.refuse(target, kind, "the robot has not moved")

    def _send_motion(self, target: Pose, kind: str, asynchronous: bool) -> Controller:
        """Check, confirm and send one motion at the robot file's speed; ``_done`` is what the controller said."""
        self._send_checks(target, kind)
        c = self._check(f"before the {kind} motion")
        if not self._confirmed:
            self.site.confirm(f"the UR at {self.robot.host} will now move {kind} to {target}: go on?")
            self._confirmed = True
        pose = to_ur(target, self.robot.frame)
        self._last_kind = kind
        try:
            if kind == "LIN":
                caps = self.robot.lin
                self._done = c.control.moveL(pose, caps.speed / 1000.0, caps.acceleration / 1000.0, asynchronous)
            else:
                caps = self.robot.ptp
                speed, acceleration = math.radians(caps.speed), math.radians(caps.acceleration)
                self._done = c.control.moveJ_IK(pose, speed, acceleration, asynchronous)
        except RuntimeError as error:
            raise self._halt(f"the {kind} motion to {target} failed: {error}") from None
        return c

    # ---- sensors
    def read(self, sensor: str) -> float:
        spec = self.robot.sensors.get(sensor)
        if spec is None:
            raise BackendError(f"no sensor named '{sensor}'")
        c = self._check(f"reading {sensor}")
        try:
            raw = self._raw(c, spec)
            stamp = c.receive.getTimestamp()
        except RuntimeError as error:
            raise self._halt(f"{sensor} cannot be read: {error}") from None
        self._fresh(sensor, stamp)
        if isinstance(spec, ForceAxis):
            value = raw * spec.scale
            if spec.range is not None and not spec.range[0] <= value <= spec.range[1]:
                low, high = spec.range
                raise BackendError(
                    f"{sensor}: a fault: {value:.1f} {spec.unit} is beyond its range [{low:g}, {high:g}]"
                )
            return value
        low, high = spec.range
        if not low < raw < high:
            raise BackendError(
                f"{sensor}: a fault: {spec.input} reads {raw:.3f} V, at or beyond its electrical range "
                f"{low:g}-{high:g} V (a rail: an open wire or a sensor out of range)"
            )
        return spec.value(raw)

    def _raw(self, c: Controller, spec: AnalogSensor | ForceAxis) -> float:
        r = c.receive
        if isinstance(spec, ForceAxis):
            return float(r.getActualTCPForce()[spec.axis])
        if spec.input == "standard_analog_input0":
            return float(r.getStandardAnalogInput0())
        if spec.input == "standard_analog_input1":
            return float(r.getStandardAnalogInput1())
        return float(r.getOutputDoubleRegister(int(spec.input.rsplit("_", 1)[1])))

    def _fresh(self, sensor: str, stamp: float) -> None:
        """A reading whose RTDE timestamp lags the host's clock by more than ``max_age`` is stale: a fault.

        The two clocks have different origins; their offset is the smallest lag seen so far (the
        fastest delivery), so a timestamp that stops advancing shows up as a growing lag.
        """
        lag = self.site.now() - stamp
        self._offset = lag if self._offset is None else min(self._offset, lag)
        age = lag - self._offset
        if age > self.robot.max_age:
            raise self._halt(
                f"{sensor}: the controller's data is stale: its RTDE timestamp ({stamp:.3f} s) is {age:.3f} s "
                f"behind (robot.max_age = {self.robot.max_age:g} s)"
            )

    def measure_reference(self, sensors: Sequence[str], samples: int, position: Pose | None = None) -> dict[str, float]:
        """The site presents the object at its reference (the operator, or the simulator); mean of ``samples``.

        ``position`` (the mapping's POSITION) is the protocol's; the operator presents the object where the
        robot is, so it plays no part here.
        """
        self._check("before the reference measurement")
        with self.site.reference():
            return {name: sum(self.read(name) for _ in range(samples)) / samples for name in sensors}

    # ---- actions
    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        spec = self.robot.actions.get(action)
        if spec is None:
            raise BackendError(f"no action named '{action}'")
        c = self._check(f"before {action}")
        try:
            self._set(c, spec)
        except RuntimeError as error:
            raise self._halt(f"{action}: setting {spec.output} failed: {error}") from None
        if spec.confirm is not None:
            self._await(c, spec)
        return None

    def _set(self, c: Controller, spec: DigitalAction) -> None:
        pin, io = spec.output, c.io
        setter = {"standard": io.setStandardDigitalOut, "configurable": io.setConfigurableDigitalOut}.get(
            pin.bank, io.setToolDigitalOut
        )
        if not setter(pin.number, spec.value):
            raise RuntimeError("the controller refused")

    def _await(self, c: Controller, spec: DigitalAction) -> None:
        confirm = spec.confirm
        assert confirm is not None
        deadline = self.site.now() + confirm.timeout
        while c.receive.getDigitalInState(confirm.input.bit) != confirm.value:
            if self.site.now() >= deadline:
                raise BackendError(
                    f"{spec.name}: the confirm input {confirm.input} did not read "
                    f"{'true' if confirm.value else 'false'} within {confirm.timeout:g} s"
                )
            self.site.sleep(POLL_S)

    # ---- the clock
    def wait(self, seconds: float) -> None:
        self.site.sleep(max(0.0, seconds))

    def time(self) -> float:
        return self.site.now()

    def stop(self) -> None:
        """Decelerate whatever motion runs (stopL or stopJ, as the last motion was); never raises."""
        if self.controller is None:
            return
        try:
            if self._last_kind == "PTP":
                self.controller.control.stopJ()
            else:
                self.controller.control.stopL()
        except RuntimeError:
            pass  # a lost connection: the controller's own watchdog stops the robot

    def close(self) -> None:
        """Disconnect from the controller."""
        if self.controller is not None:
            self.controller.disconnect()
            self.controller = None
