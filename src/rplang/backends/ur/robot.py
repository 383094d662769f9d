"""Robot files: a UR cell described in TOML, validated key by key like cell files.

``<program>.robot.toml`` beside the program (or ``rp run --robot FILE``)
says where the controller is, where its base stands in the program's world
frame, how fast it may go, where the tool may go, and what is wired where::

    [robot]
    host = "192.168.0.10"
    home = { x = 400, y = 0, z = 600, b = 180 }   # reset() moves here (PTP)
    base = { x = 0, y = 0, z = 0 }                # the base in the world frame (default: the same frame)
    max_age = 0.1                                 # s: older RTDE data is a fault

    [limits]
    lin = { speed = 250, acceleration = 1000 }    # mm/s, mm/s²: moveL
    ptp = { speed = 60, acceleration = 80 }       # deg/s, deg/s² of the joints: moveJ_IK

    [workspace]                                   # as in a cell file, in the world frame
    x = [-100, 1200]
    ...

    [sensors.Sensor1]
    input = "standard_analog_input0"              # or standard_analog_input1, output_double_register_12 … 19
    range = [0, 10]                               # V: a reading at or beyond either end is a fault
    adc = { bits = 10, reference = 5.0 }          # readings in counts, as the program's SNR means them

    [sensors.ForceZ]
    force = "z"                                   # an axis of the TCP wrench: x, y, z (N), rx, ry, rz (N m)

    [actions.vacuumOn]
    output = "standard:0"                         # standard:0-7, configurable:0-7, tool:0-1
    value = true
    confirm = { input = "standard:0", value = true, timeout = 1.0 }

Every mistake is one :class:`~rplang.errors.ConfigError` (exit 65) naming
the file and the key, at the line and column that write it; unknown keys are
errors. The reference is
docs/ur.md.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from rplang.backends.tomlfile import WORKSPACE_EXAMPLE, Reader, Workspace, parse_toml, read_text, read_workspace
from rplang.backends.ur.pose import Frame
from rplang.errors import ConfigError
from rplang.geometry import Pose

#: The most a robot file may allow: a UR's own limits for the tool (mm/s) and the joints (deg/s).
MAX_LIN_SPEED_MM_S = 1000.0
MAX_PTP_SPEED_DEG_S = 180.0
ANALOG_INPUTS = ("standard_analog_input0", "standard_analog_input1")
#: The output double registers ur-rtde 1.6.5's receive interface asks the controller for (its recipe).
USER_REGISTERS = range(12, 20)
FORCE_AXES = ("x", "y", "z", "rx", "ry", "rz")
#: Digital I/O banks and the number of pins; inputs are bits of getDigitalInState (standard 0-7,
#: configurable 8-15, tool 16-17).
BANKS = {"standard": (8, 0), "configurable": (8, 8), "tool": (2, 16)}
_REGISTER = re.compile(r"output_double_register_(\d+)$")
_PIN = re.compile(r"(standard|configurable|tool):(\d+)$")


@dataclass(frozen=True)
class Caps:
    """Speed and acceleration of one kind of motion (LIN: mm/s, mm/s²; PTP: deg/s, deg/s² of the joints)."""

    speed: float
    acceleration: float


@dataclass(frozen=True)
class AnalogSensor:
    """A sensor on an analog input (or an output double register a URScript copies a tool input into)."""

    name: str
    input: str  # "standard_analog_input0", "standard_analog_input1" or "output_double_register_N" (12-19)
    range: tuple[float, float]  # V: a reading at or beyond either end is a fault (a rail, an open wire)
    adc: tuple[int, float] | None  # (bits, reference V): readings in counts, else in volts
    doc: str = ""

    @property
    def unit(self) -> str:
        return "counts" if self.adc else "V"

    def value(self, volts: float) -> float:
        """A voltage in the program's unit: ADC counts with ``adc``, else volts."""
        if self.adc is None:
            return volts
        bits, reference = self.adc
        top = 2**bits - 1
        return float(min(top, max(0, round(volts / reference * top))))


@dataclass(frozen=True)
class ForceAxis:
    """A sensor that is one axis of the controller's TCP wrench (getActualTCPForce), times ``scale``."""

    name: str
    axis: int  # 0-5: x, y, z, rx, ry, rz
    scale: float
    range: tuple[float, float] | None  # N or N m: beyond is a fault (an overload)
    doc: str = ""

    @property
    def unit(self) -> str:
        return "N" if self.axis < 3 else "N m"


@dataclass(frozen=True)
class Pin:
    """A digital pin: ``bank`` is standard, configurable or tool."""

    bank: str
    number: int

    @property
    def bit(self) -> int:
        """The pin's bit in the controller's digital input state."""
        return BANKS[self.bank][1] + self.number

    def __str__(self) -> str:
        return f"{self.bank}:{self.number}"


@dataclass(frozen=True)
class Confirm:
    """An input that confirms an action (vacuum reached) within ``timeout`` seconds."""

    input: Pin
    value: bool
    timeout: float


@dataclass(frozen=True)
class DigitalAction:
    """An action: set ``output`` to ``value``, then wait for ``confirm`` if given."""

    name: str
    output: Pin
    value: bool
    confirm: Confirm | None
    doc: str = ""


@dataclass(frozen=True)
class Robot:
    """A validated robot file."""

    file: str
    host: str
    frame: Frame
    home: Pose
    max_age: float  # s
    lin: Caps
    ptp: Caps
    workspace: Workspace
    poses: Mapping[str, Pose]
    sensors: Mapping[str, AnalogSensor | ForceAxis]
    actions: Mapping[str, DigitalAction]


def load_robot(path: str | Path) -> Robot:
    """Read and validate a robot file."""
    return parse_robot(read_text(path, "robot file"), str(path))


#: What a message about a missing top-level table shows to add (docs/ur.md has the whole file).
EXAMPLES = {
    "robot": 'host = "192.168.0.10"\nhome = { x = 400, y = 0, z = 600, a = 0, b = 180, c = 0 }   # mm, degrees',
    "limits": "lin = { speed = 250, acceleration = 1000 }   # mm/s, mm/s²\n"
    "ptp = { speed = 60, acceleration = 80 }      # degrees/s, degrees/s² of the joints",
    "workspace": WORKSPACE_EXAMPLE,
}


def parse_robot(text: str, file: str = "<robot>") -> Robot:
    """Validate robot-file text."""
    r = Reader(file, text)
    top = r.table(
        parse_toml(text, file), "", ("robot", "limits", "workspace"), ("poses", "sensors", "actions"), EXAMPLES
    )
    robot = r.table(top["robot"], "robot", ("host", "home"), ("base", "max_age"))
    limits = r.table(top["limits"], "limits", ("lin", "ptp"))
    workspace = read_workspace(r, top["workspace"])
    home = r.pose(robot["home"], "robot.home")
    outside = workspace.violation(home)
    if outside:  # every execution starts with a motion there: it would be refused each time
        raise r.error("robot.home", f"{home} is outside the workspace: {outside}")
    return Robot(
        file=file,
        host=_host(r, robot["host"]),
        frame=Frame(r.pose(robot.get("base", {}), "robot.base")),
        home=home,
        max_age=r.number(robot.get("max_age", 0.1), "robot.max_age", "s", positive=True),
        lin=_caps(r, limits["lin"], "limits.lin", "mm/s", MAX_LIN_SPEED_MM_S),
        ptp=_caps(r, limits["ptp"], "limits.ptp", "degrees/s", MAX_PTP_SPEED_DEG_S),
        workspace=workspace,
        poses=r.each(top.get("poses", {}), "poses", lambda _n, v, p: r.pose(v, p)),
        sensors=r.each(top.get("sensors", {}), "sensors", lambda n, v, p: _sensor(r, n, v, p)),
        actions=r.each(top.get("actions", {}), "actions", lambda n, v, p: _action(r, n, v, p)),
    )


def _host(r: Reader, node: object) -> str:
    host = r.string(node, "robot.host")
    if not host or any(c.isspace() for c in host):
        raise r.fail("robot.host", "the controller's host name or IP address", node)
    return host


def _caps(r: Reader, node: object, path: str, unit: str, most: float) -> Caps:
    t = r.table(node, path, ("speed", "acceleration"))
    speed = r.number(t["speed"], f"{path}.speed", unit, positive=True)
    if speed > most:
        raise r.fail(f"{path}.speed", f"at most {most:g} {unit} (the robot's own limit)", speed)
    return Caps(speed, r.number(t["acceleration"], f"{path}.acceleration", f"{unit}²", positive=True))


def _sensor(r: Reader, name: str, node: object, path: str) -> AnalogSensor | ForceAxis:
    if isinstance(node, dict) and "force" in node:
        t = r.table(node, path, ("force",), ("scale", "range", "doc"))
        axis = r.string(t["force"], f"{path}.force", FORCE_AXES)
        unit = "N" if FORCE_AXES.index(axis) < 3 else "N m"
        scale = r.number(t.get("scale", 1.0), f"{path}.scale", "")
        if scale == 0:
            raise r.fail(f"{path}.scale", "a non-zero number", scale)
        limits = r.interval(t["range"], f"{path}.range", unit) if "range" in t else None
        return ForceAxis(name, FORCE_AXES.index(axis), scale, limits, r.string(t.get("doc", ""), f"{path}.doc"))
    t = r.table(node, path, ("input",), ("range", "adc", "doc"))
    source = r.string(t["input"], f"{path}.input")
    register = _REGISTER.match(source)
    if source not in ANALOG_INPUTS and not (register and int(register.group(1)) in USER_REGISTERS):
        expected = "standard_analog_input0, standard_analog_input1 or output_double_register_12 to _19"
        raise r.fail(f"{path}.input", expected, source)
    adc = None
    if "adc" in t:
        a = r.table(t["adc"], f"{path}.adc", ("bits", "reference"))
        adc = (
            r.integer(a["bits"], f"{path}.adc.bits", 4, 24),
            r.number(a["reference"], f"{path}.adc.reference", "volts", positive=True),
        )
    return AnalogSensor(
        name, source, r.interval(t.get("range", [0.0, 10.0]), f"{path}.range", "volts"), adc,
        r.string(t.get("doc", ""), f"{path}.doc"),
    )  # fmt: skip


def _pin(r: Reader, node: object, path: str) -> Pin:
    match = _PIN.match(node) if isinstance(node, str) else None
    if match is None or int(match.group(2)) >= BANKS[match.group(1)][0]:
        raise r.fail(path, '"standard:0"-"standard:7", "configurable:0"-"configurable:7" or "tool:0"-"tool:1"', node)
    return Pin(match.group(1), int(match.group(2)))


def _flag(r: Reader, node: object, path: str) -> bool:
    if not isinstance(node, bool):
        raise r.fail(path, "true or false", node)
    return node


def _action(r: Reader, name: str, node: object, path: str) -> DigitalAction:
    t = r.table(node, path, ("output", "value"), ("confirm", "doc"))
    confirm = None
    if "confirm" in t:
        c = r.table(t["confirm"], f"{path}.confirm", ("input", "value", "timeout"))
        timeout = r.number(c["timeout"], f"{path}.confirm.timeout", "s", positive=True)
        if not math.isfinite(timeout) or timeout > 60:
            raise r.fail(f"{path}.confirm.timeout", "at most 60 s", timeout)
        confirm = Confirm(
            _pin(r, c["input"], f"{path}.confirm.input"), _flag(r, c["value"], f"{path}.confirm.value"), timeout
        )
    return DigitalAction(
        name, _pin(r, t["output"], f"{path}.output"), _flag(r, t["value"], f"{path}.value"), confirm,
        r.string(t.get("doc", ""), f"{path}.doc"),
    )  # fmt: skip


__all__ = ["AnalogSensor", "Caps", "ConfigError", "DigitalAction", "ForceAxis", "Robot", "load_robot", "parse_robot"]
