"""The workspace check every motion asks (tomlfile.Workspace): holds() is refuse()'s fast path and agrees with it."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rplang.backends.base import BackendError
from rplang.backends.tomlfile import Workspace
from rplang.geometry import Pose

PAPER = Workspace((-100.0, 1200.0), (-800.0, 900.0), (120.0, 1000.0), b=(150.0, 210.0), c=(-30.0, 30.0))
OPEN = Workspace((-math.inf, math.inf), (-800.0, 900.0), (120.0, math.inf))


@pytest.mark.parametrize("workspace", [PAPER, OPEN], ids=["bounded", "unbounded"])
@pytest.mark.parametrize("bad", [math.inf, -math.inf, math.nan])
def test_a_coordinate_not_finite_is_refused_within_any_bounds(workspace: Workspace, bad: float) -> None:
    for pose in (Pose(bad, 0.0, 500.0, 0.0, 180.0), Pose(600.0, 0.0, bad, 0.0, 180.0)):
        assert not workspace.holds(pose)
        with pytest.raises(BackendError, match="not finite"):
            workspace.refuse(pose, "LIN", "the robot has stopped")


coordinates = st.floats(-2000, 2000)
turns = st.floats(-180, 180)


@given(coordinates, coordinates, coordinates, turns, turns, turns)
def test_holds_exactly_where_violation_finds_nothing(
    x: float, y: float, z: float, a: float, b: float, c: float
) -> None:
    pose = Pose(x, y, z, a, b, c)
    for workspace in (PAPER, OPEN):
        assert workspace.holds(pose) == (workspace.violation(pose) is None)
