"""The simulated world's geometry: solids (boxes, cylinders, pockets), rays, beams, contact and carrying.

Pure Python on tuples and 3x3 matrices (no numpy): these run on every
reading and every motion. Positions in mm, angles in degrees; a body's
frame has its origin at the centre of its top, z up, the solid below it
(z from -height to 0).

Two questions are asked of a solid, both in its own frame:

* where a ray first enters it (:func:`ray_hit`): the interval of the ray
  inside the outer shape, less the interval inside the cavity (a pocket is
  open at the top, so a ray entering through the opening meets the pocket's
  floor or wall, or nothing for a through hole);
* how far a point is from its surface (:func:`gap`): negative inside (the
  depth to the nearest face, with that face's outward normal), the distance
  to a face the point lies squarely over, or infinity beside an edge or a
  corner. The paper's contact rule ("within 1 mm above the top face") is
  ``gap <= CONTACT_MM`` over an upward face, and pressing into any face of
  any shape is a negative gap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

from rplang.backends.sim.model import Cavity, Shape, Support, WorldObject
from rplang.geometry import Matrix, Pose, matmul, transpose

Vector = tuple[float, float, float]

#: Above a face by at most this, the tool touches it (mm).
CONTACT_MM = 1.0
#: Deeper than this into an object is a collision (mm).
COLLISION_MM = 5.0

_UP: Vector = (0.0, 0.0, 1.0)
_OUTSIDE = (math.inf, _UP)


@dataclass
class Body:
    """A solid's state: top centre (mm) and rotation; ``held`` is its pose in the tool frame.

    ``nominal`` is where its top centre lies with every offset zero (its own and its support's): the truth
    a mapping's offset is measured from. ``tilted`` says it has turned about more than the world's z.
    """

    spec: WorldObject | Support
    position: Vector
    rotation: Matrix
    yaw: float  # degrees about world z, from its nominal
    held: tuple[Vector, Matrix] | None = None
    nominal: Vector = (0.0, 0.0, 0.0)
    tilted: bool = False
    nominal_rotation: Matrix = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    nominal_yaw: float = 0.0  # degrees: its yaw with every offset zero
    turned_by: Matrix | None = None  # held: the tool's rotation that ``rotation`` and ``yaw`` were carried to

    def __post_init__(self) -> None:
        self.shape: Shape = self.spec.shape
        self.bounds, self.plain, self.reach = self.shape.frame  # its bounding box, a plain box?, sphere radius
        # held: the rotations and yaws it was carried to, by the tool's rotation (its id, the matrix kept with
        # it): a tool turned back to an orientation it had (the paper's drop-off after the corrections) finds
        # them again. Emptied at every grasp and release, as they hold for one grasp only.
        self.turns: dict[int, tuple[Matrix, Matrix, float]] = {}

    def centre(self) -> Vector:
        """The centre of its bounding box, in the world (the bounding sphere's centre)."""
        return add(self.position, apply(self.rotation, (0.0, 0.0, -self.shape.size[2] / 2)))

    def grasp(self, tool: Pose) -> None:
        """The tool at ``tool`` holds the body from now on, rigidly, as it lies relative to the tool."""
        inverse = transpose(tool.rotation())
        relative = apply(inverse, sub(self.position, (tool.x, tool.y, tool.z)))
        self.held = (relative, matmul(inverse, self.rotation))
        self.turned_by = None
        self.turns = {}

    def release(self) -> None:
        self.held = None
        self.turned_by = None
        self.turns = {}


def sub(p: Vector, q: Vector) -> Vector:
    return (p[0] - q[0], p[1] - q[1], p[2] - q[2])


def add(p: Vector, q: Vector) -> Vector:
    return (p[0] + q[0], p[1] + q[1], p[2] + q[2])


def scale(v: Vector, k: float) -> Vector:
    return (v[0] * k, v[1] * k, v[2] * k)


def cross(p: Vector, q: Vector) -> Vector:
    return (p[1] * q[2] - p[2] * q[1], p[2] * q[0] - p[0] * q[2], p[0] * q[1] - p[1] * q[0])


def apply(r: Matrix, v: Vector) -> Vector:
    """``r`` times ``v`` (unpacked first: fewer steps than indexing, and every motion and reading asks)."""
    (r0, r1, r2), (r3, r4, r5), (r6, r7, r8) = r
    x, y, z = v
    return (r0 * x + r1 * y + r2 * z, r3 * x + r4 * y + r5 * z, r6 * x + r7 * y + r8 * z)


def angle_between(p: Matrix, q: Matrix) -> float:
    """The angle (degrees) of the rotation taking p to q (written out: every motion asks)."""
    (p0, p1, p2), (p3, p4, p5), (p6, p7, p8) = p
    (q0, q1, q2), (q3, q4, q5), (q6, q7, q8) = q
    trace = sum((p0 * q0, p3 * q3, p6 * q6, p1 * q1, p4 * q4, p7 * q7, p2 * q2, p5 * q5, p8 * q8))  # column by column
    return math.degrees(math.acos(max(-1.0, min(1.0, (trace - 1.0) / 2.0))))


def rotation_vector(r: Matrix) -> Vector:
    """The rotation ``r`` as axis times angle (degrees): for small turns, the turns about x, y and z."""
    angle = math.acos(max(-1.0, min(1.0, (r[0][0] + r[1][1] + r[2][2] - 1.0) / 2.0)))
    axis = (r[2][1] - r[1][2], r[0][2] - r[2][0], r[1][0] - r[0][1])
    norm = math.sqrt(axis[0] ** 2 + axis[1] ** 2 + axis[2] ** 2)
    if norm < 1e-12:
        return (0.0, 0.0, 0.0)
    return scale(axis, math.degrees(angle) / norm)


def in_body_frame(body: Body, point: Vector) -> Vector:
    """``point`` in the body's frame: origin at its top centre, z up from the top.

    The transposed rotation applied to ``point - position``, written out: every motion and reading asks.
    """
    (r0, r1, r2), (r3, r4, r5), (r6, r7, r8) = body.rotation
    px, py, pz = point
    bx, by, bz = body.position
    x, y, z = px - bx, py - by, pz - bz
    return (r0 * x + r3 * y + r6 * z, r1 * x + r4 * y + r7 * z, r2 * x + r5 * y + r8 * z)


def to_world(body: Body, local: Vector) -> Vector:
    return add(body.position, apply(body.rotation, local))


def carry(body: Body, tool: Pose, r: Matrix | None = None) -> None:
    """A held body where the tool at ``tool`` (rotation ``r``, if the caller has it) has it. Its rotation is
    made again only when the tool's is another matrix than last time and than any it was carried to before
    (``body.turns``): a pose's rotation is one cached matrix per orientation, and most motions of a held part
    keep the orientation or return to one."""
    assert body.held is not None
    rel, rot = body.held
    if r is None:
        r = tool.rotation()
    (r0, r1, r2), (r3, r4, r5), (r6, r7, r8) = r
    x, y, z = rel
    # the tool's point plus apply(r, rel), written out (every motion of a held part)
    body.position = (
        tool.x + (r0 * x + r1 * y + r2 * z),
        tool.y + (r3 * x + r4 * y + r5 * z),
        tool.z + (r6 * x + r7 * y + r8 * z),
    )
    if r is not body.turned_by:
        kept = body.turns.get(id(r))
        if kept is not None and kept[0] is r:
            body.rotation, body.yaw = kept[1], kept[2]
        else:
            body.rotation = rotation = matmul(r, rot)
            body.yaw = yaw = math.degrees(math.atan2(rotation[1][0], rotation[0][0])) - body.nominal_yaw
            body.turns[id(r)] = (r, rotation, yaw)
        body.turned_by = r


# ---- rays -----------------------------------------------------------------------------------


def slab(o: Vector, d: Vector, bounds: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
    """The interval of the ray o + t·d inside an axis-aligned box (the slab method), or None: :func:`box_interval`
    on vectors (the world's own rays call it directly, a call fewer)."""
    return box_interval(*o, *d, bounds)


def box_interval(
    ox: float, oy: float, oz: float, dx: float, dy: float, dz: float, bounds: Sequence[tuple[float, float]]
) -> tuple[float, float] | None:
    """:func:`slab` of the ray (ox, oy, oz) + t·(dx, dy, dz), its coordinates passed one by one.

    Every reading that traces a ray asks (:func:`ray_hit` passes its frame change's sums straight in), so the
    first axis is written out (the interval is its own there) and max/min are comparisons (they pick the same:
    the first of equals).
    """
    (x0, x1), (y0, y1), (z0, z1) = bounds
    near, far = -math.inf, math.inf
    if -1e-12 < dx < 1e-12:  # along the slab
        if not x0 <= ox <= x1:
            return None
    else:
        near, far = (x0 - ox) / dx, (x1 - ox) / dx
        if near > far:
            near, far = far, near
    for oi, di, low, high in ((oy, dy, y0, y1), (oz, dz, z0, z1)):
        if -1e-12 < di < 1e-12:
            if not low <= oi <= high:
                return None
            continue
        t0, t1 = (low - oi) / di, (high - oi) / di
        if t0 > t1:
            t0, t1 = t1, t0
        if t0 > near:
            near = t0
        if t1 < far:
            far = t1
        if near > far:
            return None
    return near, far


def _tube(o: Vector, d: Vector, axis: int, centre: tuple[float, float], radius: float) -> tuple[float, float] | None:
    """The interval of the ray inside an infinite round tube along ``axis`` through ``centre`` (the other two
    coordinates, in order), or None."""
    i, j = [k for k in range(3) if k != axis]
    ox, oy = o[i] - centre[0], o[j] - centre[1]
    a = d[i] * d[i] + d[j] * d[j]
    c = ox * ox + oy * oy - radius * radius
    if a < 1e-24:  # along the axis
        return (-math.inf, math.inf) if c <= 0 else None
    b = ox * d[i] + oy * d[j]
    disc = b * b - a * c
    if disc < 0:
        return None
    root = math.sqrt(disc)
    return (-b - root) / a, (-b + root) / a


def _intersect(p: tuple[float, float] | None, q: tuple[float, float] | None) -> tuple[float, float] | None:
    if p is None or q is None:
        return None
    near, far = max(p[0], q[0]), min(p[1], q[1])
    return (near, far) if near <= far else None


def _outer_interval(body: Body, o: Vector, d: Vector) -> tuple[float, float] | None:
    shape = body.shape
    if shape.kind == "box":
        return box_interval(*o, *d, body.bounds)
    return _intersect(box_interval(*o, *d, body.bounds), _tube(o, d, shape.axis, _tube_centre(shape), _radius(shape)))


def _radius(shape: Shape) -> float:
    return shape.size[0 if shape.axis != 0 else 1] / 2


def _tube_centre(shape: Shape) -> tuple[float, float]:
    """A cylinder's axis line, in the two coordinates across it: a standing one through (0, 0), a lying one
    at mid height."""
    if shape.axis == 2:
        return (0.0, 0.0)
    return (0.0, -shape.size[2] / 2)


def _cavity_bounds(cavity: Cavity) -> tuple[tuple[float, float], ...]:
    """The cavity as a column from its floor up, without a top: open at the top face and above."""
    (x, y), (w, length, depth) = cavity.at, cavity.size
    return ((x - w / 2, x + w / 2), (y - length / 2, y + length / 2), (-depth, math.inf))


def _cavity_interval(cavity: Cavity, o: Vector, d: Vector) -> tuple[float, float] | None:
    column = box_interval(*o, *d, _cavity_bounds(cavity))
    if cavity.shape == "box":
        return column
    return _intersect(column, _tube(o, d, 2, cavity.at, cavity.size[0] / 2))


def _far_from(body: Body, origin: Vector, direction: Vector) -> bool:
    """The ray passes outside the body's bounding sphere (or it lies behind): it cannot hit. A cheap test
    first, as a beam's rays miss most solids."""
    c = body.centre()
    oc = sub(c, origin)
    t = oc[0] * direction[0] + oc[1] * direction[1] + oc[2] * direction[2]
    if t < -body.reach:
        return True
    return oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - t * t > body.reach * body.reach


def ray_hit(body: Body, origin: Vector, direction: Vector) -> float | None:
    """Distance along the ray to where it first enters the body's solid, or None if it misses.

    A plain box (the paper's rod: every reading it traces) is :func:`_solid_ray` written out here: the ray in
    the body's frame and the slab method on its bounds, the same operations in the same order (the same bits).
    """
    if not body.plain:
        return None if _far_from(body, origin, direction) else _solid_ray(body, origin, direction)
    (r0, r1, r2), (r3, r4, r5), (r6, r7, r8) = body.rotation
    px, py, pz = origin
    bx, by, bz = body.position
    x, y, z = px - bx, py - by, pz - bz
    u, v, w = direction
    inside = box_interval(
        r0 * x + r3 * y + r6 * z,
        r1 * x + r4 * y + r7 * z,
        r2 * x + r5 * y + r8 * z,
        r0 * u + r3 * v + r6 * w,
        r1 * u + r4 * v + r7 * w,
        r2 * u + r5 * v + r8 * w,
        body.bounds,
    )
    if inside is None or inside[1] < 0:
        return None
    near = inside[0]
    return 0.0 if near < 0.0 else near  # max(near, 0.0), the same pick among zeros


def _solid_ray(body: Body, origin: Vector, direction: Vector) -> float | None:
    """:func:`ray_hit` for any solid: its outer shape's interval, less its cavity's."""
    o = in_body_frame(body, origin)
    d = apply(transpose(body.rotation), direction)
    outer = _outer_interval(body, o, d)
    if outer is None:
        return None
    near, far = outer
    if far < 0:
        return None
    enter = max(near, 0.0)
    cavity = body.shape.cavity
    if cavity is not None:
        hollow = _cavity_interval(cavity, o, d)
        if hollow is not None and hollow[0] <= enter < hollow[1]:  # in through the opening: on to its floor
            enter = hollow[1]
            if enter >= far:
                return None  # out through a through hole, or back out of the opening
    return enter


@lru_cache(maxsize=64)
def beam_directions(direction: Vector, angle: float, rays: int) -> tuple[Vector, ...]:
    """``rays`` unit vectors filling a cone of full opening ``angle`` (degrees) about ``direction``.

    The axis first, the rest on a sunflower spiral out to the cone's edge: evenly spread over the spot for
    any count, and the same every time (no random draw).
    """
    u = (1.0, 0.0, 0.0) if abs(direction[0]) < 0.9 else (0.0, 1.0, 0.0)
    e1 = cross(direction, u)
    norm = math.sqrt(sum(v * v for v in e1))
    e1 = scale(e1, 1.0 / norm)
    e2 = cross(direction, e1)
    half = math.radians(angle) / 2
    golden = math.pi * (3.0 - math.sqrt(5.0))
    out = [direction]
    for i in range(1, rays):
        theta = half * math.sqrt(i / (rays - 1))
        phi = i * golden
        side = add(scale(e1, math.cos(phi)), scale(e2, math.sin(phi)))
        out.append(add(scale(direction, math.cos(theta)), scale(side, math.sin(theta))))
    return tuple(out)


# ---- points: contact, collision ----------------------------------------------------------------


def gap(body: Body, point: Vector) -> tuple[float, Vector]:
    """How far ``point`` is from the body's surface, and the outward normal there (world frame).

    Negative inside (minus the depth to the nearest face); positive over a face (the point lies squarely
    above, below or beside it); infinity beside an edge or a corner, where nothing is touched.
    """
    local = in_body_frame(body, point)
    g, normal = _box_gap(local, body.bounds) if body.plain else _local_gap(body.shape, local)
    return g, apply(body.rotation, normal)


def clearance(body: Body, point: Vector) -> float:
    """:func:`gap` without the normal (the contact and collision tests ask only how far)."""
    local = in_body_frame(body, point)
    return (_box_gap(local, body.bounds) if body.plain else _local_gap(body.shape, local))[0]


def _local_gap(shape: Shape, p: Vector) -> tuple[float, Vector]:
    cavity = shape.cavity
    if cavity is not None and _in_column(cavity, p) and p[2] > -cavity.size[2]:
        return _in_cavity(shape, cavity, p)
    g, normal = _outer_gap(shape, p)
    if cavity is not None and g < 0:  # in the solid: a cavity's wall or floor may be nearer than the outside
        wall = _cavity_wall(cavity, p)
        if g < wall[0] <= 0:  # the wall (or floor) is nearer than the outer face; on it, the gap is 0
            return wall
    return g, normal


def _outer_gap(shape: Shape, p: Vector) -> tuple[float, Vector]:
    w, length, h = shape.size
    if shape.kind == "box":
        return _box_gap(p, ((-w / 2, w / 2), (-length / 2, length / 2), (-h, 0.0)))
    return _cylinder_gap(shape, p)


def _box_gap(p: Vector, bounds: Sequence[tuple[float, float]]) -> tuple[float, Vector]:
    """A point's gap to an axis-aligned box: inside, the nearest face; outside, the face it lies over.

    A point on the top plane beside a side face (z = 0) is not over that side: the top edge is not touched
    from beside (the paper's search probes at the rod's top height next to it). Written out: it runs on
    every motion and every force reading.
    """
    (x0, x1), (y0, y1), (z0, _) = bounds
    x, y, z = p
    in_x, in_y = x0 <= x <= x1, y0 <= y <= y1
    if in_x and in_y:
        if z >= 0:
            return z, _UP
        if z < z0:
            return z0 - z, (0.0, 0.0, -1.0)
        faces = (
            (x1 - x, (1.0, 0.0, 0.0)),
            (x - x0, (-1.0, 0.0, 0.0)),
            (y1 - y, (0.0, 1.0, 0.0)),
            (y - y0, (0.0, -1.0, 0.0)),
            (-z, _UP),
            (z - z0, (0.0, 0.0, -1.0)),
        )
        depth, normal = min(faces, key=lambda face: face[0])
        return -depth, normal
    if not z0 < z < 0:
        return _OUTSIDE
    if in_y:
        return (x - x1, (1.0, 0.0, 0.0)) if x > x1 else (x0 - x, (-1.0, 0.0, 0.0))
    if in_x:
        return (y - y1, (0.0, 1.0, 0.0)) if y > y1 else (y0 - y, (0.0, -1.0, 0.0))
    return _OUTSIDE


def _axis(i: int, sign: float) -> Vector:
    return (sign if i == 0 else 0.0, sign if i == 1 else 0.0, sign if i == 2 else 0.0)


def _cylinder_gap(shape: Shape, p: Vector) -> tuple[float, Vector]:
    k = shape.axis
    i, j = [n for n in range(3) if n != k]
    cx, cy = _tube_centre(shape)
    radius = _radius(shape)
    rx, ry = p[i] - cx, p[j] - cy
    r = math.hypot(rx, ry)
    low, high = (-shape.size[2], 0.0) if k == 2 else (-shape.size[k] / 2, shape.size[k] / 2)
    radial = _radial(i, j, rx, ry, r)
    along = low <= p[k] <= high if k != 2 else low <= p[k] < high
    if r <= radius and along:
        depth_side, depth_top, depth_bottom = radius - r, high - p[k], p[k] - low
        best = min(depth_side, depth_top, depth_bottom)
        if best == depth_side:
            return -best, radial
        return -best, _axis(k, 1.0 if best == depth_top else -1.0)
    if r <= radius:
        return (p[k] - high, _axis(k, 1.0)) if p[k] >= high else (low - p[k], _axis(k, -1.0))
    if low < p[k] < high:
        return r - radius, radial
    return _OUTSIDE


def _radial(i: int, j: int, rx: float, ry: float, r: float) -> Vector:
    v = [0.0, 0.0, 0.0]
    if r > 0:
        v[i], v[j] = rx / r, ry / r
    else:
        v[i] = 1.0
    return (v[0], v[1], v[2])


def _in_column(cavity: Cavity, p: Vector) -> bool:
    (x, y), (w, length, _) = cavity.at, cavity.size
    if cavity.shape == "box":
        return abs(p[0] - x) <= w / 2 and abs(p[1] - y) <= length / 2
    return math.hypot(p[0] - x, p[1] - y) <= w / 2


def _in_cavity(shape: Shape, cavity: Cavity, p: Vector) -> tuple[float, Vector]:
    """A point in the cavity's column (above its floor): the gap to the floor or, below the top, a wall."""
    depth = cavity.size[2]
    floor = (p[2] + depth, _UP) if depth < shape.size[2] else _OUTSIDE
    if p[2] >= 0:
        return floor
    (x, y), (w, length, _) = cavity.at, cavity.size
    if cavity.shape == "box":
        walls = [
            (x + w / 2 - p[0], (-1.0, 0.0, 0.0)),
            (p[0] - (x - w / 2), (1.0, 0.0, 0.0)),
            (y + length / 2 - p[1], (0.0, -1.0, 0.0)),
            (p[1] - (y - length / 2), (0.0, 1.0, 0.0)),
        ]
    else:
        r = math.hypot(p[0] - x, p[1] - y)
        inward = _radial(0, 1, p[0] - x, p[1] - y, r)
        walls = [(w / 2 - r, scale(inward, -1.0))]
    return min([floor, *walls], key=lambda gn: gn[0])


def _cavity_wall(cavity: Cavity, p: Vector) -> tuple[float, Vector]:
    """For a point in the solid: minus the distance to the cavity's wall or floor, with its normal."""
    depth = cavity.size[2]
    if _in_column(cavity, p):  # below the floor
        return -(-depth - p[2]), _UP
    if p[2] <= -depth:
        return _OUTSIDE
    (x, y), (w, length, _) = cavity.at, cavity.size
    if cavity.shape == "box":
        dx, dy = abs(p[0] - x) - w / 2, abs(p[1] - y) - length / 2
        if dx > 0 and dy > 0:
            return _OUTSIDE
        if dx > dy:
            return -dx, (-1.0 if p[0] > x else 1.0, 0.0, 0.0)
        return -dy, (0.0, -1.0 if p[1] > y else 1.0, 0.0)
    r = math.hypot(p[0] - x, p[1] - y)
    return -(r - w / 2), scale(_radial(0, 1, p[0] - x, p[1] - y, r), -1.0)


@lru_cache(maxsize=64)
def surface_points(shape: Shape) -> tuple[Vector, ...]:
    """Points on a shape's surface (its frame) that stand for it in contact with others: a held part's
    corners, edges and faces (a box: a 3 x 3 x 3 grid less its centre; a cylinder: rims and a mid ring)."""
    w, length, h = shape.size
    if shape.kind == "box":
        grid = [
            (x * w / 2, y * length / 2, -h / 2 + z * h / 2)
            for x in (-1, 0, 1)
            for y in (-1, 0, 1)
            for z in (-1, 0, 1)
            if (x, y, z) != (0, 0, 0)
        ]
        return tuple((float(a), float(b), float(c)) for a, b, c in grid)
    k = shape.axis
    i, j = [n for n in range(3) if n != k]
    cx, cy = _tube_centre(shape)
    radius = _radius(shape)
    low, high = (-h, 0.0) if k == 2 else (-shape.size[k] / 2, shape.size[k] / 2)
    points: list[Vector] = []
    for along in (low, (low + high) / 2, high):
        if along != (low + high) / 2:
            points.append(_point(k, i, j, along, cx, cy))  # the cap's centre
        for n in range(8):
            phi = n * math.pi / 4
            points.append(_point(k, i, j, along, cx + radius * math.cos(phi), cy + radius * math.sin(phi)))
    return tuple(points)


def _point(k: int, i: int, j: int, along: float, a: float, b: float) -> Vector:
    v = [0.0, 0.0, 0.0]
    v[k], v[i], v[j] = along, a, b
    return (v[0], v[1], v[2])


def contacts(body: Body, points: Sequence[Vector]) -> list[tuple[Vector, float, Vector]]:
    """The points (world) that lie inside ``body``: each with its depth (mm) and the outward normal."""
    found = []
    c, reach2 = body.centre(), body.reach * body.reach
    for point in points:
        if (point[0] - c[0]) ** 2 + (point[1] - c[1]) ** 2 + (point[2] - c[2]) ** 2 > reach2:
            continue  # outside its bounding sphere

        g, normal = gap(body, point)
        if g < 0:
            found.append((point, -g, normal))
    return found


def held_points(body: Body) -> list[Vector]:
    """A held body's surface points, in the world."""
    return [to_world(body, p) for p in surface_points(body.shape)]


def over_top(shape: Shape, local: Vector) -> bool:
    """The point (body frame) lies over the shape's top: within its footprint seen from above."""
    w, length, _ = shape.size
    if shape.kind == "cylinder" and shape.axis == 2:
        return math.hypot(local[0], local[1]) <= w / 2
    return abs(local[0]) <= w / 2 and abs(local[1]) <= length / 2


def over_cavity(shape: Shape, local: Vector) -> bool:
    """The point (body frame) lies over the shape's cavity opening."""
    return shape.cavity is not None and _in_column(shape.cavity, local)
