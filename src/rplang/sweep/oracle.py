"""The special calibrations of a study: frozen (no learning) and the oracle.

* **frozen** — f_est stays the mapping's initial estimate (the bisecting
  line, or its INITIAL TABLE) and nothing is added to S: what learning buys
  is measured against it.
* **oracle** — f_est is the run's true change function, sampled noise-free
  from the backend (:class:`~rplang.backends.base.GroundTruth`) over the
  mapping's RANGE along its task axes (FRAME WORLD: the world's), the tool
  at the POSITION, and frozen: the floor that noise leaves.

Both are Calibration factories for :class:`~rplang.session.Session`'s
``calibration`` option, the seam a study uses instead of changing a
calibration after it was made.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from rplang.backends.base import Backend, GroundTruth
from rplang.binding import task_axes
from rplang.engine.calibration import Calibration
from rplang.engine.spec import MappingSpec
from rplang.errors import ConfigError
from rplang.geometry import Pose


class FrozenCalibration(Calibration):
    """A calibration whose S never grows: its estimate is the one it started with."""

    def add(self, x: float, s: float, time: float, source: str) -> None:
        """Tuples are not kept: f_est does not learn."""


def frozen(spec: MappingSpec, frame: Pose) -> Calibration:
    """No learning: the initial estimate forever."""
    return FrozenCalibration(spec)


def oracle(backend: Backend) -> Callable[[MappingSpec, Pose], Calibration]:
    """The oracle's factory on ``backend``: each mapping frozen on its true curve."""
    if not isinstance(backend, GroundTruth):
        raise ConfigError(f"run.calibration = oracle needs a backend that knows its true curves, not '{backend.name}'")
    truth = backend

    def make(spec: MappingSpec, frame: Pose) -> Calibration:
        axes = task_axes(spec, frame)  # FRAME WORLD: the world's axes; the tool still at (and as) the POSITION
        curve = truth.true_curve(axes, spec.kind, spec.axis, spec.sensors.terms, spec.range, position=frame)
        return FrozenCalibration(replace(spec, initial_table=tuple(curve)))

    return make
