"""What ``rp view`` draws, as plain data: solids as triangle meshes, rays to their first hit, frames, the path.

Built from the simulator's own geometry (:mod:`rplang.backends.sim.world`, :mod:`~rplang.backends.sim.sensing`),
so the picture shows exactly what the simulator computes: a beam drawn hitting a face is a reading the simulator
would take there. The drawing modules (:mod:`~rplang.view.png`, :mod:`~rplang.view.html`) only turn this into
pixels.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

from rplang.backends.sim import sensing, world
from rplang.backends.sim.model import Cell, DistanceSensor, ForceSensor, Shape
from rplang.backends.sim.world import Body, Vector
from rplang.geometry import Matrix, Pose
from rplang.records import record

Triangle = tuple[int, int, int]

#: Segments of a round solid's outline: enough to look round at a README's size.
_ROUND = 24


@record
class Mesh:
    """A solid in the world: its corners and triangles (indices into ``points``)."""

    name: str
    role: str  # "object", "support" or "cavity" (a pocket's walls, drawn darker)
    points: tuple[Vector, ...]
    triangles: tuple[Triangle, ...]


@record
class Ray:
    """One ray of a distance sensor: from ``origin`` to ``end``; ``hit`` False means it meets nothing within the
    sensor's range (drawn dashed to the range, in a warning colour); ``valid`` False a hit outside the valid range."""

    sensor: str
    origin: Vector
    end: Vector
    hit: bool
    valid: bool
    axis: bool  # the beam's axis (the sensor's label goes there)


@record
class Frame:
    """A pose as a small frame: origin and its x, y, z axes (unit vectors, world)."""

    name: str
    origin: Vector
    axes: tuple[Vector, Vector, Vector]
    role: str  # "taught", "position" (a mapping's reference), "home" or "force" (a force sensor at the tool)


@record
class Step:
    """A motion of the tool's path: ``kind`` PTP/LIN, ``mark`` "", "probe", "correction" or "grasp"."""

    number: int
    start: Vector
    end: Vector
    kind: str
    mark: str


@dataclass
class Scene:
    title: str
    workspace: tuple[tuple[float, float], tuple[float, float], tuple[float, float]]
    meshes: list[Mesh] = field(default_factory=list)
    rays: list[Ray] = field(default_factory=list)
    frames: list[Frame] = field(default_factory=list)
    path: list[Step] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def task_box(self, margin: float = 60.0) -> tuple[Vector, Vector]:
        """A box around the task: the objects, the rays, the poses and the path (not the supports, home or the
        workspace), grown by ``margin`` mm: what ``rp view --zoom`` frames."""
        points: list[Vector] = [p for m in self.meshes if m.role != "support" for p in m.points]
        points += [p for r in self.rays for p in (r.origin, r.end)]
        points += [f.origin for f in self.frames if f.role in ("taught", "position")]
        points += [p for s in self.path for p in (s.start, s.end)]
        low = tuple(min(p[i] for p in points) - margin for i in range(3))
        high = tuple(max(p[i] for p in points) + margin for i in range(3))
        return (low[0], low[1], low[2]), (high[0], high[1], high[2])

    def misses(self) -> list[str]:
        """The sensors none of whose rays meets a solid in range (a fault if read)."""
        seen = {r.sensor for r in self.rays if r.hit and r.valid}
        return sorted({r.sensor for r in self.rays} - seen)


def build(
    cell: Cell,
    bodies: Mapping[str, Body],
    supports: Mapping[str, Body],
    *,
    looks_from: Mapping[str, Pose] | None = None,
    frames: Mapping[str, tuple[Pose, str]] | None = None,
    title: str = "",
) -> Scene:
    """The scene of ``cell`` with its solids placed as ``bodies`` and ``supports`` say.

    ``looks_from`` is the tool pose each tool-mounted sensor is drawn at (default: home); ``frames`` the poses
    to draw as frames, by name, with their role.
    """
    ws = cell.workspace
    scene = Scene(title or cell.name, (ws.x, ws.y, ws.z))
    for role, group in (("support", supports), ("object", bodies)):
        for name, body in group.items():
            scene.meshes.extend(body_meshes(name, role, body))
    solids = [*bodies.values(), *supports.values()]
    for spec in cell.sensors.values():
        tool = (looks_from or {}).get(spec.name, cell.home)
        if isinstance(spec, DistanceSensor):
            scene.rays.extend(sensor_rays(spec, tool, solids))
        elif isinstance(spec, ForceSensor):
            scene.frames.append(pose_frame(f"{spec.name} ({spec.axis})", tool, "force"))
    scene.frames.append(pose_frame("home", cell.home, "home"))
    for name, (pose, role) in (frames or {}).items():
        scene.frames.append(pose_frame(name, pose, role))
    for name, taught in cell.poses.items():
        if not frames or name not in frames:
            for label, pose in _each_pose(name, taught):
                scene.frames.append(pose_frame(label, pose, "taught"))
    return scene


def sensor_rays(spec: DistanceSensor, tool: Pose, solids: Sequence[Body]) -> list[Ray]:
    """Each ray of the sensor to its first hit, or to its maximum range where it meets nothing."""
    origin, directions = sensing.rays(spec, tool)
    low, high = spec.characteristic.valid
    out = []
    for k, d in enumerate(directions):
        hits = [t for t in (world.ray_hit(b, origin, d) for b in solids) if t is not None]
        t = min(hits) if hits else None
        hit = t is not None and t <= high
        length = t if hit and t is not None else high
        out.append(
            Ray(spec.name, origin, world.add(origin, world.scale(d, length)), hit, low <= length <= high, k == 0)
        )
    return out


def pose_frame(name: str, pose: Pose, role: str) -> Frame:
    r = pose.rotation()
    axes = tuple((r[0][i], r[1][i], r[2][i]) for i in range(3))
    return Frame(name, (pose.x, pose.y, pose.z), (axes[0], axes[1], axes[2]), role)


def body_meshes(name: str, role: str, body: Body) -> list[Mesh]:
    """The body's outer solid, and its pocket or hole (if any) as a second, darker mesh."""
    shape = body.shape
    points, triangles = _solid(shape.kind, shape.size, shape.axis, (0.0, 0.0))
    meshes = [Mesh(name, role, _placed(body.position, body.rotation, points), triangles)]
    cavity = shape.cavity
    if cavity is not None:
        inner, tri = _solid(cavity.shape, cavity.size, 2, cavity.at)
        meshes.append(Mesh(f"{name} ({'hole' if cavity.size[2] >= shape.size[2] else 'pocket'})", "cavity",
                           _placed(body.position, body.rotation, inner), tri))  # fmt: skip
    return meshes


def _placed(position: Vector, rotation: Matrix, points: Sequence[Vector]) -> tuple[Vector, ...]:
    return tuple(world.add(position, world.apply(rotation, p)) for p in points)


def _solid(kind: str, size: Vector, axis: int, at: tuple[float, float]) -> tuple[list[Vector], tuple[Triangle, ...]]:
    """A box or a cylinder in a body's frame (top at z = 0, the solid below), as points and triangles."""
    w, length, h = size
    cx, cy = at
    if kind == "box":
        corners = [(cx + sx * w / 2, cy + sy * length / 2, z) for z in (-h, 0.0) for sy in (-1, 1) for sx in (-1, 1)]
        faces = ((0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5))
        return corners, tuple(t for f in faces for t in ((f[0], f[1], f[2]), (f[0], f[2], f[3])))
    return _cylinder(Shape("cylinder", size, axis), (cx, cy))


def _cylinder(shape: Shape, at: tuple[float, float]) -> tuple[list[Vector], tuple[Triangle, ...]]:
    """A prism of :data:`_ROUND` sides along the shape's axis, its two caps fanned from their centres."""
    axis = shape.axis
    lo, hi = _extent(shape, axis, at)
    across = [i for i in range(3) if i != axis]
    radius = min(_extent(shape, i, at)[1] - _extent(shape, i, at)[0] for i in across) / 2
    centre = [(_extent(shape, i, at)[0] + _extent(shape, i, at)[1]) / 2 for i in range(3)]
    points: list[Vector] = []
    for along in (lo, hi):
        cap = [*centre]
        cap[axis] = along
        points.append((cap[0], cap[1], cap[2]))
        for k in range(_ROUND):
            p = [*cap]
            p[across[0]] += radius * math.cos(2 * math.pi * k / _ROUND)
            p[across[1]] += radius * math.sin(2 * math.pi * k / _ROUND)
            points.append((p[0], p[1], p[2]))
    n = _ROUND + 1
    triangles: list[Triangle] = []
    for k in range(_ROUND):
        a, b = 1 + k, 1 + (k + 1) % _ROUND
        triangles += [(0, a, b), (n, n + a, n + b), (a, b, n + b), (a, n + b, n + a)]
    return points, tuple(triangles)


def _extent(shape: Shape, i: int, at: tuple[float, float]) -> tuple[float, float]:
    size = shape.size[i]
    if i == 2:
        return (-size, 0.0)
    return (at[i] - size / 2, at[i] + size / 2)


def _each_pose(name: str, taught: Pose | tuple[Pose, ...]) -> list[tuple[str, Pose]]:
    """A taught pose as itself; a table of them as ``name[1]``, ``name[2]``, … (as a program indexes it)."""
    if isinstance(taught, Pose):
        return [(name, taught)]
    return [(f"{name}[{i}]", pose) for i, pose in enumerate(taught, 1)]
