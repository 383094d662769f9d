"""The backend contract: every backend passes this suite (docs/backends.md).

A driver for a real cell subclasses :class:`BackendContract` in its own
tests and implements :meth:`BackendContract.make_backend` (and, if home + 10
mm in z is not a safe pose for it, :meth:`BackendContract.safe_pose`).
"""

from __future__ import annotations

import math

import pytest

from rplang.backends import available, create
from rplang.backends.base import ActionInfo, Backend, BackendError, SensorInfo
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
