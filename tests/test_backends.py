"""The backend contract: every backend passes this suite (docs/backends.md).

A driver for a real cell subclasses :class:`BackendContract` in its own
tests and implements :meth:`BackendContract.make_backend` (and, if home + 10
mm in z is not a safe pose for it, :meth:`BackendContract.safe_pose`).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rplang.backends import available, create
from rplang.backends.base import ActionInfo, Backend, BackendError, GuardsMotions, SensorInfo
from rplang.backends.fake import FakeBackend
from rplang.backends.sim import SimBackend
from rplang.geometry import Pose


class BackendContract:
    """What the interpreter relies on. Subclass and implement make_backend()."""

    def make_backend(self) -> Backend:
        raise NotImplementedError

    def safe_pose(self, backend: Backend) -> Pose:
        return backend.pose() + Pose(z=10.0)

    @pytest.fixture
    def backend(self) -> Backend:
        backend = self.make_backend()
        backend.reset(1)
        return backend

    def test_it_is_a_backend(self, backend: Backend) -> None:
        assert isinstance(backend, Backend)
        assert isinstance(backend.name, str) and backend.name

    def test_declarations(self, backend: Backend) -> None:
        sensors, actions = backend.sensors(), backend.actions()
        assert sensors and all(isinstance(s, SensorInfo) and s.name == n for n, s in sensors.items())
        assert all(isinstance(a, ActionInfo) and a.name == n and a.arity >= 0 for n, a in actions.items())
        assert all(isinstance(p, Pose) for p in backend.poses().values())

    def test_a_move_arrives_and_takes_time(self, backend: Backend) -> None:
        target = self.safe_pose(backend)
        before = backend.time()
        backend.move(target, "LIN")
        assert backend.pose().close_to(target)
        assert backend.time() >= before

    def test_a_guarded_motion_stops_at_once_or_ends_at_its_target(self, backend: Backend) -> None:
        if not isinstance(backend, GuardsMotions):
            pytest.skip("no guarded motions (the optional GuardsMotions protocol)")
        start, target = backend.pose(), self.safe_pose(backend)
        assert backend.move_until(target, "LIN", lambda: True) is True  # met before it starts: no motion
        assert backend.pose().close_to(start)
        before = backend.time()
        assert backend.move_until(target, "LIN", lambda: False) is False  # never met: at the target
        assert backend.pose().close_to(target)
        assert backend.time() >= before

    def test_readings_are_numbers_and_time_never_runs_back(self, backend: Backend) -> None:
        last = backend.time()
        for name in backend.sensors():
            try:
                value = backend.read(name)
            except BackendError:
                continue  # a fault is allowed; it must be this exception
            assert isinstance(value, float) and math.isfinite(value)
            assert backend.time() >= last
            last = backend.time()

    def test_unknown_names_are_backend_errors(self, backend: Backend) -> None:
        with pytest.raises(BackendError, match="no sensor named"):
            backend.read("NoSuchSensor")
        with pytest.raises(BackendError, match="no action named"):
            backend.act("noSuchAction", [])

    def test_wait_lets_time_pass(self, backend: Backend) -> None:
        before = backend.time()
        backend.wait(0.25)
        assert backend.time() == pytest.approx(before + 0.25)

    def test_reference_readings_are_given_for_the_sensors_asked(self, backend: Backend) -> None:
        names = list(backend.sensors())[:2]
        readings = backend.measure_reference(names, 3)
        assert set(readings) == set(names)
        assert all(isinstance(v, float) and math.isfinite(v) for v in readings.values())

    def test_stop_can_be_called_at_any_time(self, backend: Backend) -> None:
        backend.stop()
        backend.stop()


class TestFakeBackend(BackendContract):
    def make_backend(self) -> Backend:
        return FakeBackend()


class TestSimBackend(BackendContract):
    def make_backend(self) -> Backend:
        return SimBackend(seed=1)


def test_the_registry_knows_both_and_defaults_to_the_simulator() -> None:
    assert {"fake", "sim"} <= set(available())
    assert create().name == "sim"
    assert create("fake").name == "fake"


def test_optional_protocols_are_declared_by_the_backend_and_forwarded_by_a_wrapper() -> None:
    from rplang.backends.base import DelegatingBackend, Describes, GroundTruth

    sim, fake = SimBackend(seed=7), FakeBackend(seed=3)
    assert isinstance(sim, GroundTruth) and isinstance(sim, Describes)
    assert not isinstance(fake, GroundTruth) and isinstance(fake, Describes)
    frame = Pose(400.0, 0.0, 100.0, 0.0, 180.0, 0.0)
    sim.reset(1)  # a rod placed off its nominal pose: a truth other than 0
    wrapped = DelegatingBackend(sim)
    assert wrapped.describe() == sim.describe() and sim.describe().seed == 7
    truth = sim.truth(frame, "TRANSLATION", "X")
    assert truth is not None and truth != 0.0 and wrapped.truth(frame, "TRANSLATION", "X") == truth
    over_fake = DelegatingBackend(fake)
    assert over_fake.describe().seed == 3 and over_fake.describe().cell is None
    assert over_fake.truth(frame, "TRANSLATION", "X") is None  # the fake knows no truth: none is made up
    assert over_fake.true_curve(frame, "TRANSLATION", "X", [("Sensor1", 1.0)], (-10.0, 10.0)) == []


def test_a_program_runs_on_the_cell_beside_it(tmp_path: Path) -> None:
    from rplang.backends import for_program
    from rplang.paths import cell_path_for, store_path_for

    program = tmp_path / "task.rp"
    assert cell_path_for(program) is None
    assert store_path_for(program) == tmp_path / "task.calib.sqlite"
    cell = tmp_path / "task.cell.toml"
    cell.write_text((Path(__file__).parents[1] / "programs" / "pickup_rod.cell.toml").read_text())
    chosen = for_program(program, seed=2)
    assert isinstance(chosen, SimBackend) and chosen.describe().cell == str(cell)


def test_a_wrapper_hands_out_no_reader_so_its_read_sees_every_reading() -> None:
    """``sensor_reader`` reads a wrapper (a tracer, a test's script, the throughput benchmark's recorder) through
    its ``read``; the simulator hands out its own reader, the fake none."""
    from rplang.backends.base import DelegatingBackend, HandsReaders, sensor_reader

    class Counting(DelegatingBackend):
        def __init__(self, inner: Backend) -> None:
            super().__init__(inner)
            self.seen: list[str] = []

        def read(self, sensor: str) -> float:
            self.seen.append(sensor)
            return self.inner.read(sensor)

    sim, twin = SimBackend(seed=4), SimBackend(seed=4)
    assert isinstance(sim, HandsReaders) and not isinstance(FakeBackend(), HandsReaders)
    wrapped = Counting(sim)
    assert not isinstance(wrapped, HandsReaders)
    sim.reset(1)
    twin.reset(1)
    read = sensor_reader(wrapped, "Sensor1")
    assert [read() for _ in range(3)] == [sensor_reader(twin, "Sensor1")() for _ in range(3)]
    assert wrapped.seen == ["Sensor1"] * 3


def test_a_simulator_subclass_that_overrides_read_is_read_through_it() -> None:
    """A subclass's own ``read`` (a test's tracer on the simulator itself) is what its handed-out reader calls: the
    channel's reader would skip it."""
    from rplang.backends.base import sensor_reader

    class Counting(SimBackend):
        seen = 0

        def read(self, sensor: str) -> float:
            self.seen += 1
            return super().read(sensor)

    sim, twin = Counting(seed=4), SimBackend(seed=4)
    sim.reset(1)
    twin.reset(1)
    read = sensor_reader(sim, "Sensor1")
    assert [read() for _ in range(3)] == [sensor_reader(twin, "Sensor1")() for _ in range(3)]
    assert sim.seen == 3
