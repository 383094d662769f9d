"""A fake UR controller whose world is the simulator's, for tests and ``rp run --dry-run``.

:class:`FakeController` offers the methods of ur-rtde's
``RTDEControlInterface``, ``RTDEReceiveInterface`` and ``RTDEIOInterface``
that the backend uses, with their names and signatures, over a
:class:`~rplang.backends.sim.SimBackend`:

* the tool pose follows the commanded motions (``moveL`` is the
  simulator's LIN, ``moveJ_IK`` its PTP), converted back from metres and
  rotation vectors through the robot file's frame;
* an analog input reads the voltage of the simulated sensor of the same
  name as the robot file's sensor: its ADC counts back in volts, so the
  backend's ADC scaling returns exactly the simulator's counts; a
  simulated sensor fault reads 0 V, the rail;
* the TCP wrench carries the simulated force sensors on their axes (each
  read of the wrench reads every one of them: with more than one force
  sensor the simulator's clock, and so its decisions, would differ);
* a digital output that the robot file wires to an action performs the
  simulator's action; its confirm input turns on when the action worked;
* the RTDE timestamp is the simulator's clock;
* an asynchronous motion (a guarded one) runs in steps of
  :data:`ASYNC_STEP`, one each time ``getAsyncOperationProgress`` is asked
  (each a simulated motion, so each costs the cell's settle time); a fault
  scheduled for it happens after its first step.

So the paper's experiment run through the UR backend on this fake makes the
same decisions as on the simulator with the same seed. Faults are injected
by setting attributes (:attr:`connected`, :attr:`frozen_at`, :attr:`rail`,
:attr:`dead_inputs`, ...) or, during a given motion, through
:attr:`FakeController.faults` (names in :data:`FAULTS`); every command
sent is in :attr:`log` and, given ``echo``, printed as it is sent (the dry
run).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator

from rplang.backends.base import BackendError
from rplang.backends.sim import SimBackend
from rplang.backends.sim.cell import DistanceSensor
from rplang.backends.ur.pose import from_ur, to_ur
from rplang.backends.ur.robot import AnalogSensor, ForceAxis, Robot
from rplang.backends.ur.rtde import Controller
from rplang.geometry import Pose

ASYNC_STEP = 1.0  # mm or degrees: how far an asynchronous motion goes each time its progress is asked


def _show(values: object) -> str:
    if isinstance(values, list):
        return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"
    return f"{values:.6g}" if isinstance(values, float) else repr(values)


def _protective_stop(c: FakeController) -> None:
    c.safety_mode = 3


def _emergency_stop(c: FakeController) -> None:
    c.emergency_stopped = True


def _disconnect(c: FakeController) -> None:
    c.connected = False


def _freeze(c: FakeController) -> None:
    c.frozen_at = c.sim.time()


def _local_mode(c: FakeController) -> None:
    c.program_running = False  # the pendant was switched to local control: the control script ends


def _idle(c: FakeController) -> None:
    c.robot_mode = 5  # IDLE: powered, brakes engaged (a power-off would read 3)


def _rail(c: FakeController) -> None:
    c.rail = {"standard_analog_input0": 10.0, "standard_analog_input1": 10.0}


#: Faults a test can schedule for a motion: ``controller.faults[3] = "protective stop"``.
FAULTS = {
    "protective stop": _protective_stop,
    "emergency stop": _emergency_stop,
    "disconnect": _disconnect,
    "stale data": _freeze,
    "local mode": _local_mode,
    "robot idle": _idle,
    "analog rail": _rail,
}
MID_MOTION = ("protective stop", "emergency stop", "disconnect")  # these end the motion they happen in


class FakeController:
    """The three ur-rtde interfaces in one object, over a simulated cell (see the module's docstring)."""

    def __init__(self, robot: Robot, sim: SimBackend, echo: Callable[[str], None] | None = None) -> None:
        self.robot = robot
        self.sim = sim
        self.echo = echo
        self.log: list[tuple[str, tuple[object, ...]]] = []
        # The controller's state; a test sets these to inject faults.
        self.connected = True
        self.program_running = True
        self.robot_mode = 7
        self.safety_mode = 1
        self.emergency_stopped = False
        self.faults: dict[int, str] = {}  # motion number (1-based) -> a fault of FAULTS that happens during it
        self.frozen_at: float | None = None  # the RTDE timestamp stops advancing at this simulated time
        self.rail: dict[str, float] = {}  # analog input name -> the volts it reads instead
        self.dead_inputs: set[int] = set()  # digital input bits that never turn on
        self.motions = 0
        self._pending: list[tuple[str, Pose]] = []  # the asynchronous motion's steps, the next one last
        self._pending_fault: str | None = None  # a fault of FAULTS that happens at its first step
        self._inputs: dict[int, bool] = {}

    def controller(self) -> Controller:
        """This fake as the backend's :class:`Controller` (one object plays all three interfaces)."""
        return Controller(self, self, self)

    def _send(self, command: str, *args: object, note: str = "") -> None:
        if not self.connected:
            raise RuntimeError("RTDE: not connected to the controller")
        self.log.append((command, args))
        if self.echo is not None:
            self.echo(f"{command}({', '.join(_show(a) for a in args)})" + (f"  # {note}" if note else ""))

    # ---- RTDEControlInterface
    def moveL(
        self, pose: list[float], speed: float = 0.25, acceleration: float = 1.2, asynchronous: bool = False
    ) -> bool:
        return self._motion("moveL", "LIN", pose, speed, acceleration, asynchronous)

    def moveJ_IK(
        self, pose: list[float], speed: float = 1.05, acceleration: float = 1.4, asynchronous: bool = False
    ) -> bool:
        return self._motion("moveJ_IK", "PTP", pose, speed, acceleration, asynchronous)

    def _motion(
        self, command: str, kind: str, pose: list[float], speed: float, acceleration: float, asynchronous: bool
    ) -> bool:
        target = from_ur(pose, self.robot.frame, near=self.sim.pose())
        self._send(command, pose, speed, acceleration, *((True,) if asynchronous else ()), note=f"{kind} {target}")
        self.motions += 1
        fault = self.faults.pop(self.motions, None)
        if asynchronous:  # the motion runs in steps, one each time its progress is asked for
            start = self.sim.pose()
            d = target - start
            steps = max(1, math.ceil(max(start.distance_to(target), abs(d.a), abs(d.b), abs(d.c)) / ASYNC_STEP))
            self._pending = [(kind, start + d.scaled(i / steps)) for i in range(steps, 0, -1)]
            self._pending_fault = fault  # it happens after the first step: mid-motion
            return True
        if fault is not None:
            FAULTS[fault](self)
            if fault in MID_MOTION:
                return False
        if self.safety_mode != 1 or self.emergency_stopped or not self.connected:
            return False
        try:
            self.sim.move(target, kind)
        except BackendError:  # the simulator refuses a collision: a real robot's collision detection stops it
            self.safety_mode = 3
            return False
        return True

    def stopL(self, a: float = 10.0, asynchronous: bool = False) -> None:
        self._stop("stopL", a)

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> None:
        self._stop("stopJ", a)

    def _stop(self, command: str, a: float) -> None:
        self.log.append((command, (a,)))  # a stop is recorded even when the connection is gone
        if self.echo is not None:
            self.echo(f"{command}({a:g})")
        self._pending = []
        self.sim.stop()

    def getAsyncOperationProgress(self) -> int:
        """The next step of the asynchronous motion: its number from 0, or -1 when none runs."""
        if not self._pending:
            return -1
        kind, pose = self._pending.pop()
        try:
            self.sim.move(pose, kind)
        except BackendError:  # a collision on the way: the controller's protective stop
            self._pending = []
            self.safety_mode = 3
        fault, self._pending_fault = self._pending_fault, None
        if fault is not None:
            FAULTS[fault](self)
            if fault in MID_MOTION:  # the controller ends the motion here
                self._pending = []
        return len(self._pending)

    def isConnected(self) -> bool:
        return self.connected

    def isProgramRunning(self) -> bool:
        return self.program_running

    def disconnect(self) -> None:
        self.connected = False

    # ---- RTDEReceiveInterface
    def getTimestamp(self) -> float:
        now = self.sim.time()
        return now if self.frozen_at is None else min(now, self.frozen_at)

    def getActualTCPPose(self) -> list[float]:
        return to_ur(self.sim.pose(), self.robot.frame)

    def getActualTCPForce(self) -> list[float]:
        wrench = [0.0] * 6
        for spec in self.robot.sensors.values():
            if isinstance(spec, ForceAxis):
                wrench[spec.axis] = self.sim.read(spec.name) / spec.scale
        return wrench

    def getStandardAnalogInput0(self) -> float:
        return self._analog("standard_analog_input0")

    def getStandardAnalogInput1(self) -> float:
        return self._analog("standard_analog_input1")

    def getOutputDoubleRegister(self, arg0: int) -> float:
        return self._analog(f"output_double_register_{arg0}")

    def _analog(self, source: str) -> float:
        if source in self.rail:
            return self.rail[source]
        for spec in self.robot.sensors.values():
            if isinstance(spec, AnalogSensor) and spec.input == source:
                return self._volts(spec)
        return 0.0  # nothing wired

    def _volts(self, spec: AnalogSensor) -> float:
        """The simulated sensor's ADC counts as the voltage the ADC saw (0 V on a sensor fault)."""
        try:
            counts = self.sim.read(spec.name)
        except BackendError:
            return 0.0
        simulated = self.sim.cell.sensors[spec.name]
        if not isinstance(simulated, DistanceSensor):
            return counts  # a force sensor on an analog input: its newtons as volts
        return float(counts / (2**simulated.adc_bits - 1) * simulated.adc_reference)

    def getDigitalInState(self, arg0: int) -> bool:
        return self._inputs.get(arg0, False) and arg0 not in self.dead_inputs

    def getRobotMode(self) -> int:
        return self.robot_mode

    def getSafetyMode(self) -> int:
        return 7 if self.emergency_stopped else self.safety_mode

    def isProtectiveStopped(self) -> bool:
        return self.safety_mode == 3

    def isEmergencyStopped(self) -> bool:
        return self.emergency_stopped

    # ---- RTDEIOInterface
    def setStandardDigitalOut(self, arg0: int, arg1: bool) -> bool:
        return self._output("setStandardDigitalOut", "standard", arg0, arg1)

    def setConfigurableDigitalOut(self, arg0: int, arg1: bool) -> bool:
        return self._output("setConfigurableDigitalOut", "configurable", arg0, arg1)

    def setToolDigitalOut(self, arg0: int, arg1: bool) -> bool:
        return self._output("setToolDigitalOut", "tool", arg0, arg1)

    def _output(self, command: str, bank: str, pin: int, value: bool) -> bool:
        self._send(command, pin, value)
        for action in self.robot.actions.values():
            if action.output.bank == bank and action.output.number == pin and action.value == value:
                try:
                    self.sim.act(action.name, [])
                    worked = True
                except BackendError:
                    worked = False
                if action.confirm is not None:
                    self._inputs[action.confirm.input.bit] = (
                        action.confirm.value if worked else not action.confirm.value
                    )
        return True


class SimSite:
    """The site of a fake controller: the simulator's clock, parts and reference placement."""

    def __init__(self, sim: SimBackend) -> None:
        self.sim = sim

    def prepare(self) -> None:
        """Nothing to supervise."""

    def now(self) -> float:
        return self.sim.time()

    def sleep(self, seconds: float) -> None:
        self.sim.wait(seconds)

    def new_part(self, execution: int) -> None:
        self.sim.reset(execution)  # a new rod, and the simulated robot at the cell's home

    @contextlib.contextmanager
    def reference(self) -> Iterator[None]:
        with self.sim.presented():  # as SimBackend.measure_reference presents it: the same decisions
            yield

    def confirm(self, question: str) -> None:
        """Nobody to ask: the simulated robot may move."""
