"""Poses: component arithmetic, tolerant equality, motion along a task frame."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rplang.geometry import MAX_ANGLE_DEG, AngleError, Matrix, Pose, _rot, abc_rotation, matmul, transpose, wrap_deg

angles = st.floats(-179.0, 179.0)
amounts = st.floats(-30.0, 30.0)
frames = st.builds(
    Pose,
    st.floats(-1000, 1000),
    st.floats(-1000, 1000),
    st.floats(-1000, 1000),
    angles,
    st.floats(-80.0, 80.0),  # away from gimbal lock
    angles,
)


def test_offset_and_difference_are_inverse() -> None:
    p = Pose(600, 10, 150, 0, 180, 0)
    q = p + Pose(z=50)
    assert q.z == 200
    assert (q - p).close_to(Pose(z=50))


def test_angles_wrap_into_half_open_interval() -> None:
    assert wrap_deg(190) == -170
    assert wrap_deg(-180) == 180
    assert wrap_deg(180) == 180
    assert (Pose(a=170) + Pose(a=20)).a == pytest.approx(-170)


def test_equality_tolerance_is_a_hundredth() -> None:
    p = Pose(600)
    assert p.close_to(p + Pose(x=0.009))
    assert not p.close_to(p + Pose(x=0.011))
    assert not p.close_to(p + Pose(c=0.02))


@pytest.mark.parametrize("kind", ["TRANSLATION", "ROTATION"])
@pytest.mark.parametrize("axis", ["X", "Y", "Z"])
@given(frame=frames, amount=amounts)
def test_moving_along_a_frame_axis_is_measured_back(kind: str, axis: str, frame: Pose, amount: float) -> None:
    moved = frame.moved(frame, kind, axis, amount)
    assert moved.offset_along(frame, kind, axis) == pytest.approx(amount, abs=1e-6)


@given(frame=frames, amount=amounts)
def test_translation_keeps_orientation_and_distance(frame: Pose, amount: float) -> None:
    moved = frame.moved(frame, "TRANSLATION", "X", amount)
    assert moved.distance_to(frame) == pytest.approx(abs(amount), abs=1e-6)
    assert (moved.a, moved.b, moved.c) == (frame.a, frame.b, frame.c)


@given(frame=frames, amount=amounts)
def test_rotation_keeps_the_tool_point(frame: Pose, amount: float) -> None:
    moved = frame.moved(frame, "ROTATION", "Z", amount)
    assert math.dist((moved.x, moved.y, moved.z), (frame.x, frame.y, frame.z)) == 0


@given(st.floats(-MAX_ANGLE_DEG, MAX_ANGLE_DEG), st.sampled_from("abc"))
def test_a_pose_holds_its_angles_normalised(angle: float, name: str) -> None:
    """Issue 21 item 3: one normalisation, where the pose is made; the rotation is the given angle's."""
    pose = Pose(**{name: angle})
    held = pose.component(name)
    assert -180.0 < held <= 180.0
    assert math.isclose(math.remainder(held - angle, 360.0), 0.0, abs_tol=1e-9)
    # The matrix of the held angle is that of the given one (for an angle small enough for radians() to be exact).
    if abs(angle) < 1e4:
        given_rotation = abc_rotation(*(angle if k == name else 0.0 for k in "abc"))
        for row, want in zip(pose.rotation(), given_rotation, strict=True):
            assert all(math.isclose(u, v, abs_tol=1e-9) for u, v in zip(row, want, strict=True))


@pytest.mark.parametrize("angle", [MAX_ANGLE_DEG * 1.000001, -1e300, math.inf, math.nan])
def test_an_angle_beyond_the_bound_is_refused_naming_the_component(angle: float) -> None:
    with pytest.raises(AngleError) as info:
        Pose(x=600, b=angle)
    assert info.value.component == "b" and str(info.value).startswith("b = ")


def _nearer_as_before(x: float, y: float, z: float, r: Matrix, near: Pose) -> Pose:
    """Pose.from_rotation as it was before it compared the candidates' angles without making both poses."""
    b = math.degrees(math.asin(max(-1.0, min(1.0, -r[2][0]))))
    a = math.degrees(math.atan2(r[1][0], r[0][0]))
    c = math.degrees(math.atan2(r[2][1], r[2][2]))
    pose, other = Pose(x, y, z, a, b, c), Pose(x, y, z, a + 180.0, 180.0 - b, c + 180.0)

    def turn(p: Pose) -> float:
        return sum(abs(wrap_deg(u - v)) for u, v in ((p.a, near.a), (p.b, near.b), (p.c, near.c)))

    return other if turn(other) < turn(pose) else pose


@given(frames, st.sampled_from("XYZ"), amounts, frames)
def test_a_turn_chooses_the_nearer_angles_bit_for_bit_as_before(
    frame: Pose, axis: str, amount: float, here: Pose
) -> None:
    rf = frame.rotation()
    r = matmul(matmul(matmul(rf, _rot("XYZ".index(axis), amount)), transpose(rf)), here.rotation())
    before = _nearer_as_before(here.x, here.y, here.z, r, here)
    assert here.moved(frame, "ROTATION", axis, amount).values() == before.values()  # the same floats
    tool_down = Pose(b=180.0)
    assert (
        Pose.from_rotation(0.0, 0.0, 0.0, r, near=tool_down).values()
        == _nearer_as_before(0, 0, 0, r, tool_down).values()
    )


@pytest.mark.parametrize("near", [Pose(), Pose(b=180.0), Pose(a=-179.0, b=170.0, c=179.0), Pose(a=90.0, c=-90.0)])
def test_angles_at_minus_180_are_held_as_180_bit_for_bit_as_before(near: Pose) -> None:
    # atan2(-0.0, -1.0) is -180°: the one angle in [-180, 180] that a pose holds otherwise (as 180°)
    r: Matrix = ((-1.0, 0.0, 0.0), (-0.0, 1.0, 0.0), (0.0, -0.0, -1.0))
    made = Pose.from_rotation(1.0, 2.0, 3.0, r, near=near)
    assert made.values() == _nearer_as_before(1.0, 2.0, 3.0, r, near).values()
    assert -180.0 < made.a <= 180.0 and -180.0 < made.c <= 180.0


def test_a_pose_is_made_by_position_or_keyword_and_stays_frozen() -> None:
    p = Pose(1.0, 2.0, z=3.0, c=-190.0)
    assert p.values() == (1.0, 2.0, 3.0, 0.0, 0.0, 170.0)
    assert p == Pose(1.0, 2.0, 3.0, 0.0, 0.0, 170.0) and hash(p) == hash(Pose(1.0, 2.0, 3.0, 0.0, 0.0, 170.0))
    with pytest.raises(AttributeError):
        p.x = 5.0  # type: ignore[misc]


def test_a_pose_equals_only_a_pose_as_a_dataclass_compares() -> None:
    p = Pose(1.0, 2.0, 3.0)
    assert p != (1.0, 2.0, 3.0, 0.0, 0.0, 0.0) and p != "p" and p != None  # noqa: E711 (== None is the case)
    assert p.__eq__(p.values()) is NotImplemented
    assert p != Pose(1.0, 2.0, 3.0, c=1.0)
