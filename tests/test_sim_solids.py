"""Properties of the simulator's solids (boxes, cylinders, pockets, holes): rays and points agree.

Where a ray first enters a solid, the point lies on its surface; a little before it, outside; a little
after, inside. A point is inside exactly when its gap is negative. Checked on random rays and shapes.
"""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from rplang.backends.sim import world
from rplang.backends.sim.model import Cavity, Shape, WorldObject
from rplang.geometry import Pose, abc_rotation

EPS = 1e-3  # mm: a step before or after the entry point


def body_of(shape: Shape, a: float, b: float, c: float) -> world.Body:
    spec = WorldObject("part", shape.size, Pose(), {}, (1.0, 1.0), shape)
    return world.Body(spec, (10.0, -20.0, 30.0), abc_rotation(a, b, c), 0.0)


sizes = st.floats(20, 200)


def _pocketed(kind: str, w: float, h: float, share: float, deep: float) -> Shape:
    across = w * share
    return Shape(
        "box", (w, w, h), 2, Cavity(kind, (across, across if kind == "cylinder" else across / 2, h * deep), (0, 0))
    )


shapes = st.one_of(
    st.builds(lambda w, length, h: Shape("box", (w, length, h)), sizes, sizes, sizes),
    st.builds(lambda d, h: Shape("cylinder", (d, d, h), 2), sizes, sizes),
    st.builds(lambda d, h: Shape("cylinder", (d, h, d), 1), sizes, sizes),
    st.builds(_pocketed, st.sampled_from(("box", "cylinder")), sizes, sizes, st.floats(0.2, 0.8), st.floats(0.2, 1.0)),
)  # fmt: skip
angles = st.floats(-180, 180)
unit = st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(lambda v: math.hypot(*v) > 0.1)


def inside(body: world.Body, point: world.Vector) -> bool:
    """Deeper than rounding: a ray grazing a face (rotated by a float) may count as touching it or not."""
    return world.gap(body, point)[0] < -1e-6


@settings(max_examples=400, deadline=None)
@given(shapes, angles, angles, angles, unit, st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_a_ray_enters_where_the_solid_begins(
    shape: Shape, a: float, b: float, c: float, direction: world.Vector, u: float, v: float
) -> None:
    body = body_of(shape, a, b, c)
    norm = math.hypot(*direction)
    d = world.scale(direction, 1 / norm)
    # Aim from 500 mm away at a point near the solid's centre, so most rays hit.
    target = world.to_world(body, (u * shape.size[0], v * shape.size[1], -shape.size[2] / 2))
    origin = world.sub(target, world.scale(d, 500.0))
    t = world.ray_hit(body, origin, d)
    if t is None:  # a miss: no point along the ray is inside
        assert not any(inside(body, world.add(origin, world.scale(d, s))) for s in range(0, 1000, 1))
        return
    entry = world.add(origin, world.scale(d, t))
    assert not inside(body, world.add(origin, world.scale(d, t - EPS)))
    assert not any(inside(body, world.add(origin, world.scale(d, s))) for s in range(0, int(t - 1)))
    g, _ = world.gap(body, entry)
    assert g == math.inf or abs(g) < 1e-6  # on the surface (or on an edge, which no face is squarely under)


@settings(max_examples=400, deadline=None)
@given(shapes, angles, angles, angles, st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(0.0, 1.0))
def test_inside_the_depth_and_normal_lead_to_the_nearest_face(
    shape: Shape, a: float, b: float, c: float, u: float, v: float, w: float
) -> None:
    body = body_of(shape, a, b, c)
    point = world.to_world(body, (u * shape.size[0], v * shape.size[1], -w * shape.size[2]))
    g, normal = world.gap(body, point)
    if g >= 0:
        return
    depth = -g
    assert abs(math.hypot(*normal) - 1) < 1e-9
    # Every point nearer than the depth is inside; just past the face along its normal is outside.
    if depth > 2 * EPS:
        assert inside(body, world.add(point, world.scale(normal, depth - EPS)))
    assert not inside(body, world.add(point, world.scale(normal, depth + EPS)))


def test_a_point_on_a_pockets_floor_is_on_the_surface() -> None:
    # Found by the property above: a ray entering through the opening meets the floor exactly at z = -depth,
    # where the gap must be 0 (the floor), not minus the distance to the bottom face below it.
    shape = Shape("box", (90.0, 90.0, 21.0), 2, Cavity("box", (60.0, 30.0, 18.0), (0, 0)))
    body = body_of(shape, 0.0, 0.0, 0.0)
    floor = world.to_world(body, (10.0, 0.0, -18.0))
    assert world.gap(body, floor)[0] == 0
    assert world.ray_hit(body, world.add(floor, (0.0, 0.0, 100.0)), (0.0, 0.0, -1.0)) == 100.0


@settings(max_examples=100, deadline=None)
@given(angles, angles, st.lists(st.tuples(angles, st.floats(150, 210), angles), min_size=1, max_size=6), angles)
def test_a_held_body_turned_back_lies_as_if_carried_there_at_once(
    a: float, b: float, turns: list[tuple[float, float, float]], regrip: float
) -> None:
    """carry keeps the rotations it made by the tool's: a tool back at an orientation finds the same bits as
    a body carried straight there; a new grasp (another hold) forgets them."""
    shape = Shape("box", (40.0, 1000.0, 40.0))
    grip = Pose(600.0, 0.0, 150.0, 0.0, 180.0, 0.0)

    def carried(body: world.Body, at: Pose, to: Pose) -> world.Body:
        body.grasp(at)
        world.carry(body, to)
        return body

    def state(body: world.Body) -> tuple[object, ...]:
        return body.position, body.rotation, body.yaw

    moved = body_of(shape, a, b, 0.0)
    moved.grasp(grip)
    for x, y, z in [*turns, turns[0]]:  # and back to the first
        tool = Pose(600.0, 0.0, 170.0, x, y, z)
        world.carry(moved, tool)
        assert state(moved) == state(carried(body_of(shape, a, b, 0.0), grip, tool))
    before = world.Body(moved.spec, moved.position, moved.rotation, moved.yaw)
    again, first = Pose(600.0, 0.0, 170.0, regrip, 180.0, 0.0), Pose(600.0, 0.0, 170.0, *turns[0])
    # held anew at another turn: what it was carried to before no longer holds
    assert state(carried(moved, again, first)) == state(carried(before, again, first))
