"""The receive path on the wire: ur-rtde's real RTDEReceiveInterface against a loopback RTDE server.

The server (tests/rtde_loopback.py) runs in a child process and speaks the
documented protocol; the backend reads through the real library. Control
and I/O stay on the fake (ur-rtde's control interface uploads URScript to
port 30002 and waits for it to call back: no loopback can run that script).
Each test is bounded: faulthandler ends the process if one hangs.
"""

from __future__ import annotations

import dataclasses
import faulthandler
import re
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from rplang.backends.sim import SimBackend
from rplang.backends.ur import URBackend, load_robot, parse_robot
from rplang.backends.ur.backend import SafetyFault
from rplang.backends.ur.fake import FakeController
from rplang.backends.ur.rtde import Controller, OperatorSite
from rtde_loopback import loopback

rtde_receive = pytest.importorskip("rtde_receive")

ROBOT = Path(__file__).resolve().parents[1] / "programs" / "pickup_rod.robot.toml"
HOME = [0.4, 0.0, 0.6, 0.0, 3.141592653589793, 0.0]  # the robot file's home in metres and a rotation vector
VALUES = {"standard_analog_input0": 1.25, "standard_analog_input1": 2.5, "actual_TCP_pose": HOME,
          "actual_TCP_force": [0.0, 0.0, 12.5, 0.0, 0.0, 0.0]}  # fmt: skip
BOUND_S = 5.0  # how long a broken server may take to be noticed
# A test that expects no stale-data fault (or another fault) reads with this max_age, not the robot file's 0.1 s:
# at load 8-12 a loopback server or ur-rtde's receive thread went unscheduled for 0.10-0.13 s, a stale-data
# fault before the fault under test. Only the 'silent' server's test is about staleness: it keeps the file's.
TOLERANT_AGE_S = 1.0


@pytest.fixture(autouse=True)
def bounded() -> Iterator[None]:
    faulthandler.dump_traceback_later(60, exit=True)  # a hang ends the run with a traceback, never waits forever
    yield
    faulthandler.cancel_dump_traceback_later()


def _backend(host: str, max_age: float | None = TOLERANT_AGE_S) -> tuple[URBackend, FakeController]:
    robot = load_robot(ROBOT)
    if max_age is not None:
        robot = dataclasses.replace(robot, max_age=max_age)
    fake = FakeController(robot, SimBackend())  # control and I/O only
    receive = rtde_receive.RTDEReceiveInterface(host)
    backend = URBackend(robot, lambda _h: Controller(fake, receive, fake), OperatorSite(yes=True, ask=lambda q: ""))
    return backend, fake


def test_the_real_receive_interface_reads_through_the_backend() -> None:
    with loopback("ok", values=VALUES) as server:
        ur, _fake = _backend(server.host)
        ur.reset(1)  # the controller reports the home pose: no motion
        assert ur.pose().close_to(ur.robot.home)
        assert ur.read("Sensor1") == round(1.25 / 5.0 * 1023)  # volts through the robot file's ADC scaling
        assert ur.read("Sensor2") == round(2.5 / 5.0 * 1023)
        assert ur.read("ForceZ") == 12.5
        ur.close()
        packages = server.collect()
    kinds = [k for k, _ in packages]
    assert kinds[:2] == ["V", "v"] and "O" in kinds and kinds[-1] == "S"
    assert struct.unpack(">H", packages[0][1]) == (2,)  # protocol version 2
    setup = dict(packages)["O"]
    assert struct.unpack(">d", setup[:8]) == (500.0,)  # an e-Series controller: 500 Hz
    names = setup[8:].decode().split(",")
    assert {"timestamp", "actual_TCP_pose", "standard_analog_input0", "safety_mode", "robot_mode"} <= set(names)


def _until_fault(ur: URBackend) -> SafetyFault:
    deadline = time.monotonic() + BOUND_S
    while time.monotonic() < deadline:
        try:
            ur.read("Sensor1")
        except SafetyFault as fault:
            return fault
        time.sleep(0.02)
    raise AssertionError(f"no fault within {BOUND_S} s")


@pytest.mark.parametrize(
    ("mode", "message"),
    [
        ("silent", r"Sensor1: the controller's data is stale: its RTDE timestamp \(\d+\.\d+ s\) is \d+\.\d+ s behind"),
        ("malformed", r"the controller sent a malformed data package \(its RTDE timestamp went back"),
        ("close", r"the connection to the controller at 192\.168\.0\.10 was lost \(reading Sensor1\)"),
    ],
)
def test_a_broken_server_is_a_clear_fault_and_the_robot_stops(mode: str, message: str) -> None:
    with loopback(mode, after=25, values=VALUES) as server:
        ur, fake = _backend(server.host, max_age=None if mode == "silent" else TOLERANT_AGE_S)
        ur.reset(1)
        fault = _until_fault(ur)
        assert re.search(message, str(fault)), str(fault)
        assert fake.log[-1][0] == "stopL"  # the robot was told to stop
        with pytest.raises(SafetyFault, match="refused: the robot stopped on a fault"):
            ur.read("Sensor1")
        ur.close()


def test_a_tool_input_copied_into_an_output_register_reads_through_the_real_interface() -> None:
    text = ROBOT.read_text(encoding="utf-8").replace(
        'input = "standard_analog_input1"', 'input = "output_double_register_12"'
    )
    robot = dataclasses.replace(parse_robot(text, "tool.robot.toml"), max_age=TOLERANT_AGE_S)
    with loopback("ok", values={**VALUES, "output_double_register_12": 0.75}) as server:
        receive = rtde_receive.RTDEReceiveInterface(server.host)
        fake = FakeController(robot, SimBackend())
        ur = URBackend(robot, lambda _h: Controller(fake, receive, fake), OperatorSite(yes=True, ask=lambda q: ""))
        assert ur.read("Sensor2") == round(0.75 / 5.0 * 1023)  # ur-rtde 1.6.5 reads registers 12-19 (its recipe)
        ur.close()


def test_a_text_message_between_data_packages_is_no_fault() -> None:
    with loopback("message", values=VALUES) as server:
        ur, _fake = _backend(server.host)
        ur.reset(1)
        deadline = time.monotonic() + 0.5
        while time.monotonic() < deadline:  # readings stay fresh and valid across the 'M' package
            assert ur.read("Sensor1") == round(1.25 / 5.0 * 1023)
            time.sleep(0.02)
        ur.close()
