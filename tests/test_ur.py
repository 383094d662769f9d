"""The UR backend on the fake controller: the contract, the simulator's decisions, safety faults, the CLI."""

from __future__ import annotations

import inspect
import json
import re
from collections.abc import Callable
from pathlib import Path

import pytest

from rplang import backends
from rplang.api import load, load_source, run
from rplang.backends.base import Backend, BackendError
from rplang.backends.sim import SimBackend
from rplang.backends.ur import URBackend, load_robot, parse_robot
from rplang.backends.ur.backend import SafetyFault
from rplang.backends.ur.fake import FAULTS, FakeController, SimSite
from rplang.backends.ur.pose import to_ur
from rplang.backends.ur.rtde import OperatorSite
from rplang.cli import main
from rplang.errors import ConfigError
from rplang.geometry import Pose
from test_backends import BackendContract
from test_guarded import PROBE, still_cell

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "programs" / "pickup_rod.rp"
ROBOT = ROOT / "programs" / "pickup_rod.robot.toml"


def on_fake(seed: int = 0, robot: Path = ROBOT, sim: SimBackend | None = None) -> tuple[URBackend, FakeController]:
    """The UR backend on a fake controller over the paper's simulated cell (or ``sim``)."""
    spec = load_robot(robot)
    sim = sim if sim is not None else SimBackend(seed=seed)
    fake = FakeController(spec, sim)
    return URBackend(spec, lambda _host: fake.controller(), SimSite(sim)), fake


class TestURBackendOnTheFake(BackendContract):
    def make_backend(self) -> Backend:
        return on_fake()[0]


# ---- the fake is ur-rtde's shape ---------------------------------------------------------------


def _signatures(doc: str) -> list[list[tuple[str, str | None]]]:
    """(name, default) of each parameter of each overload in a pybind11 docstring (``f(self: T, a: float = 1)``)."""
    found = []
    for params in re.findall(r"^(?:\d+\. )?\w+\((.*)\) ->", doc, re.MULTILINE):
        overload = []
        for param in re.split(r",\s*(?![^\[]*\])", params):
            name, _, default = param.partition("=")
            if name.split(":")[0].strip() != "self" and param.strip():
                overload.append((name.split(":")[0].strip(), default.strip() or None))
        found.append(overload)
    return found


@pytest.mark.parametrize("module", ["rtde_control", "rtde_receive", "rtde_io"])
def test_the_fake_has_ur_rtdes_names_and_signatures(module: str) -> None:
    real = getattr(pytest.importorskip(module), {"rtde_control": "RTDEControlInterface",
        "rtde_receive": "RTDEReceiveInterface", "rtde_io": "RTDEIOInterface"}[module])  # fmt: skip
    from rplang.backends.ur import rtde

    protocol = {"rtde_control": rtde.ControlInterface, "rtde_receive": rtde.ReceiveInterface,
        "rtde_io": rtde.IOInterface}[module]  # fmt: skip
    names = [n for n in vars(protocol) if not n.startswith("_")]
    assert names
    for name in names:
        for implementation in (FakeController, protocol):  # the fake, and the protocol the backend is typed by
            params = inspect.signature(getattr(implementation, name)).parameters.values()
            ours = [(p.name, None if p.default is p.empty else repr(p.default)) for p in params if p.name != "self"]
            assert ours in _signatures(getattr(real, name).__doc__), f"{implementation.__name__}.{name}"


# ---- robot files --------------------------------------------------------------------------------


def test_the_shipped_robot_file_is_valid() -> None:
    robot = load_robot(ROBOT)
    assert set(robot.sensors) == {"Sensor1", "Sensor2", "ForceZ"}
    assert robot.lin.speed == 250 and robot.actions["vacuumOn"].confirm is not None


BASE = ROBOT.read_text(encoding="utf-8")


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ('host = "192.168.0.10"', "host = 10", r"robot\.host: expected a string, got 10"),
        ("max_age = 0.1", "max_age = 0", r"robot\.max_age: expected a positive number in s"),
        ("speed = 250", "speed = 2500", r"limits\.lin\.speed: expected at most 1000 mm/s"),
        ('input = "standard_analog_input0"', 'input = "tool_analog_input0"', r"sensors\.Sensor1\.input: expected"),
        ('force = "z"', 'force = "w"', r"sensors\.ForceZ\.force: expected one of"),
        ('output = "standard:0"', 'output = "standard:9"', r"actions\.vacuumOn\.output: expected"),
        ("timeout = 1.0", "timeout = -1", r"actions\.vacuumOn\.confirm\.timeout: expected a positive number"),
        ("[limits]", "[limits]\nspeedy = 1", r"limits\.speedy: unknown key \(known here: lin, ptp\)"),
        ("adc = { bits = 10,", "adc = { bits = 99,", r"sensors\.Sensor1\.adc\.bits: expected a whole number from 4"),
        ("z = 600, a = 0", "z = 1100, a = 0", r"robot\.home: \{x: 400, .*\} is outside the workspace: z = 1100\.0 mm"),
    ],
)
def test_a_bad_robot_file_names_the_file_and_key(old: str, new: str, message: str) -> None:
    assert old in BASE
    with pytest.raises(ConfigError, match=r"^r\.robot\.toml:\d+:\d+: " + message) as info:
        parse_robot(BASE.replace(old, new, 1), "r.robot.toml")
    assert info.value.span is not None  # the line that sets the key (or the table's header): where the caret goes
    line = BASE.replace(old, new, 1).split("\n")[info.value.span.line - 1]
    assert message.split(":")[0].replace("\\", "").split(".")[-1] in line  # robot.home's line says "home"


def test_a_robot_file_that_is_not_toml_has_a_position() -> None:
    with pytest.raises(ConfigError) as info:
        parse_robot("[robot\nhost = 1", "r.robot.toml")
    assert info.value.span is not None and info.value.span.line == 1


# ---- the paper's experiment: the same decisions as on the simulator ----------------------------


def _decisions(backend: Backend, executions: int) -> list[tuple[object, ...]]:
    report = run(load(PROGRAM, backend=backend), executions, out=lambda line: None)
    return [
        (r.number, r.steps, r.moves, r.error is None, round(r.cycle_time, 9),
         tuple((n, m.hit, m.corrections, m.searched, m.updates, m.x_est, m.signal, m.tuples_added)
               for n, m in sorted(r.mappings.items())))
        for r in report.executions
    ]  # fmt: skip


def test_the_paper_experiment_on_the_fake_makes_the_simulators_decisions() -> None:
    ur, fake = on_fake(seed=5)
    ours, simulator = _decisions(ur, 40), _decisions(SimBackend(seed=5), 40)
    assert ours == simulator
    assert sum(1 for d in ours if any(m[3] for m in d[5])) > 0  # it searched: a real run, not a trivial one
    assert {c for c, _ in fake.log} == {"moveJ_IK", "moveL", "setStandardDigitalOut"}


# ---- safety: every fault ends the execution at its line, stops the robot, keeps S ---------------


def _export(store: Path, capsys: pytest.CaptureFixture[str]) -> str:
    assert main(["calib", "export", str(store), "--format", "json"]) == 0
    return capsys.readouterr().out


@pytest.fixture
def faulty(monkeypatch: pytest.MonkeyPatch) -> Callable[[Callable[[FakeController], None]], FakeController]:
    """``--backend ur`` made of a fake controller that ``arm`` prepares (a fault to inject)."""

    def install(arm: Callable[[FakeController], None]) -> FakeController:
        ur, fake = on_fake(seed=2)
        arm(fake)
        import rplang.backends.ur

        monkeypatch.setattr(rplang.backends.ur, "create", lambda **options: ur)
        return fake

    return install


CASES = {
    "protective stop": (lambda f: f.faults.update({1: "protective stop"}), r"protective stop \(during the PTP"),
    "emergency stop": (lambda f: f.faults.update({1: "emergency stop"}), r"emergency stop \(during the PTP"),
    "disconnect": (lambda f: f.faults.update({1: "disconnect"}), r"connection to the controller at .* was lost"),
    "local mode": (lambda f: f.faults.update({1: "local mode"}), r"control script is not running.*remote control"),
    "robot idle": (lambda f: f.faults.update({1: "robot idle"}), r"the robot is not running \(robot mode 5\)"),
    "stale data": (
        lambda f: f.faults.update({1: "stale data"}),
        r"\w+: the controller's data is stale: its RTDE timestamp",
    ),
    "analog rail": (lambda f: FAULTS["analog rail"](f), r"Sensor1: a fault: standard_analog_input0 reads 10\.000 V"),
    "no confirm": (lambda f: f.dead_inputs.add(0), r"vacuumOn: the confirm input standard:0 did not read true"),
}


def test_every_fault_of_the_fake_is_exercised() -> None:
    assert set(FAULTS) <= set(CASES)


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_fault_ends_the_run_with_exit_70_at_its_line_and_keeps_s(
    case: str, faulty: Callable[..., FakeController], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "s.sqlite"
    learnt = ["run", str(PROGRAM), "-n", "4", "--seed", "2", "--store", str(store), "-q"]
    assert main(learnt) == 0
    before = _export(store, capsys)
    arm, message = CASES[case]
    fake = faulty(arm)
    code = main(["run", str(PROGRAM), "-n", "3", "--backend", "ur", "--store", str(store), "-q"])
    err = capsys.readouterr().err
    assert code == 70
    assert re.search(message, err), err
    assert re.search(r"pickup_rod\.rp:\d+:\d+", err), err  # the program line
    assert "Traceback" not in err
    assert re.search(r"rp: execution \d+ \(this run's \d+ of 3\) failed:", err), err  # the fault, not a later refusal
    assert any(command in ("stopL", "stopJ") for command, _ in fake.log)  # the robot was stopped
    after = _export(store, capsys)
    if case == "no confirm":  # the fault comes after update(Distance, HERE): each execution's tuple is kept
        old, new = (_tuples(text) for text in (before, after))
        assert new["Rotation"] == old["Rotation"]
        assert new["Distance"][: len(old["Distance"])] == old["Distance"]
        assert [t["source"] for t in new["Distance"][len(old["Distance"]) :]] == ["update"] * 3
    else:
        assert after == before


def _tuples(export: str) -> dict[str, list[dict[str, object]]]:
    return {m["name"]: m["tuples"] for m in json.loads(export)["mappings"]}


def test_a_safety_fault_is_latched_a_sensor_fault_is_not() -> None:
    ur, fake = on_fake()
    ur.reset(1)
    fake.rail = {"standard_analog_input0": 0.0}
    with pytest.raises(BackendError, match="at or beyond its electrical range") as info:
        ur.read("Sensor1")
    assert not isinstance(info.value, SafetyFault)
    ur.reset(2)  # a sensor fault ends the execution only
    fake.faults[fake.motions + 1] = "protective stop"
    with pytest.raises(SafetyFault, match="protective stop"):
        ur.move(ur.pose() + Pose(z=10), "LIN")
    assert fake.log[-1][0] == "stopL"
    sent = len(fake.log)
    ur.reset(3)
    with pytest.raises(SafetyFault, match="refused: the robot stopped on a fault in execution 2: protective stop"):
        ur.move(ur.pose() + Pose(z=10), "LIN")
    assert len(fake.log) == sent  # nothing more was sent


def test_workspace_limits_refuse_before_anything_is_sent() -> None:
    ur, fake = on_fake()
    ur.reset(1)
    sent = len(fake.log)
    with pytest.raises(BackendError, match=r"z = 50\.0 mm is outside the workspace \[120, 1000\] mm"):
        ur.move(ur.pose() + Pose(z=-550), "LIN")
    with pytest.raises(BackendError, match=r"c = 45\.0° is outside"):
        ur.move(ur.pose() + Pose(c=45), "PTP")
    assert len(fake.log) == sent


def test_speeds_are_the_robot_files_caps() -> None:
    ur, fake = on_fake()
    ur.reset(1)
    ur.move(ur.pose() + Pose(z=10), "LIN")
    ur.move(ur.pose() + Pose(z=10), "PTP")
    (lin, (_, speed, accel)), (ptp, (_, jspeed, jaccel)) = fake.log[-2:]
    assert (lin, speed, accel) == ("moveL", 0.25, 1.0)
    assert (ptp, jspeed, jaccel) == ("moveJ_IK", pytest.approx(1.0471975512), pytest.approx(1.3962634016))


def test_readings_come_through_the_adc_scaling_as_the_simulators_counts() -> None:
    ur, _fake = on_fake(seed=3)
    twin = SimBackend(seed=3)
    for b in (ur, twin):
        b.reset(1)
        b.move(Pose(600, 0, 200, 0, 180, 0), "PTP")
    assert [ur.read("Sensor1") for _ in range(5)] == [twin.read("Sensor1") for _ in range(5)]
    assert ur.sensors()["Sensor1"].unit == "counts" and ur.sensors()["ForceZ"].unit == "N"


# ---- the command line ---------------------------------------------------------------------------


def test_the_dry_run_prints_the_commands_of_one_execution(capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["run", str(PROGRAM), "--backend", "ur", "--dry-run", "--robot", str(ROBOT), "--no-store"])
    out = capsys.readouterr().out
    assert code == 0
    commands = [line for line in out.splitlines() if line.startswith("ur: ")]
    assert commands[0].startswith("ur: moveJ_IK([0.")
    assert "# PTP {x: " in commands[0]
    assert "ur: setStandardDigitalOut(0, True)" in commands
    assert commands[-1] == "ur: setStandardDigitalOut(0, False)"
    assert re.search(r"on the ur backend \(cell \S*pickup_rod\.robot\.toml, seed 0\)", out)  # names the robot file


def test_without_a_robot_file_the_message_says_where_it_goes(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    program = tmp_path / "p.rp"
    program.write_text("PROGRAM p() { x = 1; }\n", encoding="utf-8")
    assert main(["run", str(program), "--backend", "ur", "--no-store"]) == 64
    assert "--robot FILE or put <program>.robot.toml beside the program" in capsys.readouterr().err


def test_without_a_terminal_a_real_run_needs_yes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(PROGRAM), "--backend", "ur", "--robot", str(ROBOT), "--no-store"]) == 64
    assert "pass --yes" in capsys.readouterr().err


def test_without_ur_rtde_the_message_says_how_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "rtde_receive", None)  # an import of it now fails
    assert main(["run", str(PROGRAM), "--backend", "ur", "--robot", str(ROBOT), "--yes", "--no-store"]) == 64
    assert "pip install 'rplang[ur]'" in capsys.readouterr().err


def test_check_needs_no_controller(capsys: pytest.CaptureFixture[str]) -> None:
    assert "ur" in backends.available()
    assert main(["check", str(PROGRAM), "--backend", "ur"]) == 0
    assert ": ok" in capsys.readouterr().out


@pytest.mark.parametrize(("answer", "moves"), [("y", True), ("", False), ("no", False)])
def test_the_first_motion_waits_for_the_operator(answer: str, moves: bool) -> None:
    spec = load_robot(ROBOT)
    sim = SimBackend()
    fake = FakeController(spec, sim)
    asked: list[str] = []
    site = OperatorSite(ask=lambda question: asked.append(question) or answer)
    ur = URBackend(spec, lambda _host: fake.controller(), site)
    ur.reset(1)
    target = ur.pose() + Pose(z=10)
    if moves:
        ur.move(target, "LIN")
        ur.move(target + Pose(z=10), "LIN")
        assert [c for c, _ in fake.log] == ["moveL", "moveL"]
    else:
        with pytest.raises(
            BackendError, match="the operator did not confirm the first motion; the robot has not moved"
        ):
            ur.move(target, "LIN")
        assert fake.log == []
    assert len(asked) == 1 and "will now move LIN to {x: 400, y: 0, z: 610" in asked[0]


def test_a_guarded_motion_stops_where_the_condition_holds() -> None:
    ur, fake = on_fake()  # no reset: the rod lies at its nominal pose, its top face at z = 150
    ur.move(Pose(600, 0, 200, 0, 180, 0), "PTP")
    stopped = ur.move_until(Pose(600, 0, 140, 0, 180, 0), "LIN", lambda: ur.read("ForceZ") > 5.0)
    assert stopped
    assert fake.log[-1][0] == "stopL"
    assert ("moveL", (to_ur(Pose(600, 0, 140, 0, 180, 0)), 0.25, 1.0, True)) in fake.log  # sent asynchronously
    assert 150.0 <= ur.pose().z <= 151.0 + 1e-9  # the first controller cycle in contact, not the target


def test_a_guarded_motion_that_never_triggers_arrives() -> None:
    ur, fake = on_fake()
    target = ur.pose() + Pose(x=20)
    assert not ur.move_until(target, "LIN", lambda: False)
    assert ur.pose() == target and fake.log[-1][0] == "moveL"


def test_a_force_beyond_its_range_is_a_sensor_fault(tmp_path: Path) -> None:
    robot = tmp_path / "r.robot.toml"
    robot.write_text(BASE.replace('force = "z"', 'force = "z"\nrange = [-10, 10]'), encoding="utf-8")
    ur, _fake = on_fake(robot=robot)  # no reset: the rod at its nominal pose
    ur.move(Pose(600, 0, 150, 0, 180, 0), "LIN")  # pressing on the rod: the simulated 20 N
    with pytest.raises(BackendError, match=r"ForceZ: a fault: (19|20)\.\d N is beyond its range \[-10, 10\]") as info:
        ur.read("ForceZ")
    assert not isinstance(info.value, SafetyFault)


def test_a_dry_run_leaves_the_store_alone(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    program = tmp_path / "pickup_rod.rp"
    program.write_text(PROGRAM.read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / "pickup_rod.robot.toml").write_text(BASE, encoding="utf-8")
    assert main(["run", str(program), "--backend", "ur", "--dry-run", "-n", "2"]) == 0
    assert "in memory only" in capsys.readouterr().out
    assert not (tmp_path / "pickup_rod.calib.sqlite").exists()


def test_check_and_the_dry_run_need_no_ur_rtde(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import sys

    for module in ("rtde_control", "rtde_receive", "rtde_io"):
        monkeypatch.setitem(sys.modules, module, None)  # as if ur-rtde were not installed
    assert main(["check", str(PROGRAM), "--backend", "ur"]) == 0
    assert main(["run", str(PROGRAM), "--backend", "ur", "--dry-run", "-q"]) == 0
    assert "ur: moveJ_IK(" in capsys.readouterr().out


def test_the_ur_options_need_the_ur_backend(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", str(PROGRAM), "--dry-run", "--no-store"]) == 64  # not a silent run on the simulator
    assert "--robot, --dry-run and --yes are for --backend ur" in capsys.readouterr().err


# ---- guarded motions through the language (MOVE ... UNTIL) -------------------------------------


@pytest.mark.parametrize(
    ("below", "stopped"), [(Pose(600, 0, 130, 0, 180, 0), True), (Pose(900, 0, 130, 0, 180, 0), False)]
)
def test_move_until_in_a_program_runs_on_the_ur_backend_as_on_the_simulator(
    below: Pose, stopped: bool, tmp_path: Path
) -> None:
    source = PROBE.replace("x: 600, y: 0, z: 130", f"x: {below.x:g}, y: 0, z: 130")  # over the rod, or beside it
    ur, fake = on_fake(sim=SimBackend(still_cell(tmp_path), seed=3))
    for backend in (ur, SimBackend(still_cell(tmp_path), seed=3)):
        out: list[str] = []
        report = run(load_source(source, "probe.rp", backend=backend), out=out.append)
        assert report.failures == 0
        z, early = out[0].split()
        assert early == ("TRUE" if stopped else "FALSE"), backend.name
        # the rod's top face is at z = 150: contact is read within a controller cycle's (a simulator update's) travel
        assert (149.0 <= float(z) <= 151.0) if stopped else float(z) == 130.0, (backend.name, z)
    assert ("moveL", (to_ur(below), 0.25, 1.0, True)) in fake.log  # sent asynchronously, at the robot file's speed
    assert (fake.log[-1][0] == "stopL") is stopped


def test_a_condition_that_holds_at_once_sends_no_motion(tmp_path: Path) -> None:
    source = PROBE.replace("UNTIL ForceZ() > 5", "UNTIL TRUE")
    for backend in (on_fake(sim=SimBackend(still_cell(tmp_path)))[0], SimBackend(still_cell(tmp_path))):
        out: list[str] = []
        run(load_source(source, "probe.rp", backend=backend), out=out.append)
        assert out == ["200 TRUE"], backend.name  # the tool stayed above the rod
    ur, fake = on_fake()
    sent = len(fake.log)
    assert ur.move_until(ur.pose() + Pose(z=10), "LIN", lambda: True)
    assert len(fake.log) == sent  # nothing sent, not even a stop
    with pytest.raises(BackendError, match=r"LIN motion refused: .*the robot has not moved"):
        ur.move_until(Pose(5000, 0, 600, 0, 180, 0), "LIN", lambda: True)  # the workspace is checked first


def test_a_sensor_fault_in_the_condition_stops_the_guarded_motion() -> None:
    ur, fake = on_fake()
    ur.reset(1)
    fake.faults[fake.motions + 1] = "analog rail"  # Sensor1 reads the rail after the motion's first step
    with pytest.raises(BackendError, match=r"Sensor1: a fault: standard_analog_input0 reads 10\.000 V") as info:
        ur.move_until(ur.pose() + Pose(z=-100), "LIN", lambda: ur.read("Sensor1") < 0)
    assert not isinstance(info.value, SafetyFault)  # a sensor fault: the execution fails, the run goes on
    assert fake.log[-1][0] == "stopL" and fake.getAsyncOperationProgress() == -1  # the robot no longer moves
    ur.reset(2)  # and the next execution starts as usual
    assert ur.pose().close_to(ur.robot.home)


@pytest.mark.parametrize(
    ("fault", "message"),
    [
        ("protective stop", r"protective stop \(during the guarded LIN motion to"),
        ("disconnect", r"the connection to the controller at .* was lost \(during the guarded LIN motion"),
        ("stale data", r"ForceZ: the controller's data is stale"),
    ],
)
def test_a_safety_fault_during_a_guarded_motion_is_exit_70_at_its_line(
    fault: str, message: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    program = tmp_path / "probe.rp"
    program.write_text(PROBE, encoding="utf-8")
    ur, fake = on_fake(sim=SimBackend(still_cell(tmp_path), seed=3))
    fake.faults[2] = fault  # motion 1: MOVE above; motion 2: the guarded descent
    import rplang.backends.ur

    monkeypatch.setattr(rplang.backends.ur, "create", lambda **options: ur)
    code = main(["run", str(program), "--backend", "ur", "--no-store", "-q"])
    err = capsys.readouterr().err
    assert code == 70
    assert re.search(message, err), err
    assert "probe.rp:6:" in err and "Traceback" not in err  # the guarded MOVE (or its condition): line 6
    assert [c for c, _ in fake.log].count("stopL") >= 1 and fake.getAsyncOperationProgress() == -1


def test_the_dry_run_prints_a_guarded_motion_and_its_stop(capsys: pytest.CaptureFixture[str]) -> None:
    program = ROOT / "programs" / "search_and_update.rp"
    argv = ["run", str(program), "--backend", "ur", "--dry-run", "--robot", str(ROBOT), "--no-store", "-n", "2"]
    assert main(argv) == 0
    commands = [line for line in capsys.readouterr().out.splitlines() if line.startswith("ur: ")]
    assert any(re.match(r"ur: moveL\(\[.*\], 0\.25, 1, True\)  # LIN ", c) for c in commands)  # asynchronous
    assert "ur: stopL(10)" in commands  # a probe touched the part
