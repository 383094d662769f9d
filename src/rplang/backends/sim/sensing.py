"""What the simulated sensors see: a distance along a ray or a beam, a force or torque from contact.

Both work on the world as it is at the reading: the tool's pose and the bodies (objects held or free,
and supports). A tool-mounted sensor's mount and direction are in the tool frame, so every motion moves
it; a world-mounted one stays where the cell put it.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from rplang.backends.base import SensorInfo
from rplang.backends.sim import world
from rplang.backends.sim.model import Characteristic, DistanceSensor, ForceSensor
from rplang.backends.sim.world import Body, Vector
from rplang.geometry import Pose, transpose


def rays(spec: DistanceSensor, tool: Pose) -> tuple[Vector, tuple[Vector, ...]]:
    """The sensor's origin and its rays' directions, in the world."""
    directions = (
        (spec.direction,)
        if spec.beam is None
        else world.beam_directions(spec.direction, spec.beam.angle, spec.beam.rays)
    )
    if spec.frame == "world":
        return spec.mount, directions
    r = tool.rotation()
    origin = world.add((tool.x, tool.y, tool.z), world.apply(r, spec.mount))
    return origin, tuple(world.apply(r, d) for d in directions)


def distance(spec: DistanceSensor, tool: Pose, bodies: Sequence[Body]) -> float | None:
    """The distance (mm) the sensor sees, or None if none of its rays meets a solid.

    One ray: the distance to the first solid on it. A beam: the nearest of its rays' hits, or (``reading =
    "mean"``) their mean, the centroid of the spot a triangulation sensor's detector sees.
    """
    if spec.beam is None and spec.frame == "world":  # the paper's sensors: one fixed ray
        return first_hit(bodies, spec.mount, spec.direction)
    origin, directions = rays(spec, tool)
    hits = [t for t in (first_hit(bodies, origin, d) for d in directions) if t is not None]
    if not hits:
        return None
    if spec.beam is not None and spec.beam.reading == "mean":
        return sum(hits) / len(hits)
    return min(hits)


def first_hit(bodies: Sequence[Body], origin: Vector, direction: Vector) -> float | None:
    """The distance along one ray to the nearest solid it enters, or None."""
    nearest: float | None = None
    for body in bodies:
        t = world.ray_hit(body, origin, direction)
        if t is not None and (nearest is None or t < nearest):
            nearest = t
    return nearest


#: A face whose outward normal is within 60° of straight up: the tool can rest on it.
_UPWARD = 0.5


def touching(tool: Pose, bodies: Iterable[Body]) -> bool:
    """The paper's contact: the tool point pressing into any face of a free body, resting on an upward face
    (within 1 mm above it, the paper's top face), or holding one.

    Beside a side face the tool touches nothing until it presses into it: a probe going down next to an
    object's wall is not in contact with it.
    """
    point = (tool.x, tool.y, tool.z)
    for body in bodies:
        if body.held is not None:
            return True
        g, normal = world.gap(body, point)
        if g < 0 or (g <= world.CONTACT_MM and normal[2] > _UPWARD):
            return True
    return False


def wrench(spec: ForceSensor, tool: Pose, bodies: Iterable[Body]) -> tuple[Vector, Vector]:
    """The force (N) and torque (N·m) the tool, and what it holds, exert on the free bodies, in the tool frame.

    A spring contact: every probe point (the tool point, and the surface points of a held body) that lies
    inside a free body pushes on it with ``stiffness`` × depth along that face's normal. Torques are taken
    about the sensor's ``mount`` (tool frame). Pressing down with the tool pointing down reads +Fz.
    """
    assert spec.stiffness is not None
    solids = list(bodies)
    probes: list[Vector] = [(tool.x, tool.y, tool.z)]
    for body in solids:
        if body.held is not None:
            probes.extend(world.held_points(body))
    r = tool.rotation()
    centre = world.add((tool.x, tool.y, tool.z), world.apply(r, spec.mount))
    force: Vector = (0.0, 0.0, 0.0)
    torque: Vector = (0.0, 0.0, 0.0)
    for body in solids:
        if body.held is not None:
            continue
        for point, depth, normal in world.contacts(body, probes):
            push = world.scale(normal, -spec.stiffness * depth)  # what the tool exerts: into the face
            force = world.add(force, push)
            torque = world.add(torque, world.cross(world.sub(point, centre), push))
    inverse = transpose(r)
    return world.apply(inverse, force), world.scale(world.apply(inverse, torque), 0.001)


def force_reading(spec: ForceSensor, tool: Pose, bodies: Iterable[Body]) -> float:
    """The noise-free reading of one axis: the paper's switch-like contact, or the spring wrench's axis."""
    if spec.contact is not None:
        return spec.contact if touching(tool, bodies) else 0.0
    force, torque = wrench(spec, tool, bodies)
    i = "xyz".index(spec.axis[1])
    return force[i] if spec.axis[0] == "F" else torque[i]


def describe_sensor(spec: DistanceSensor | ForceSensor, units: int = 0) -> SensorInfo:
    """The sensor as the store keeps it with a mapping: what changes its signal, in plain words and numbers.

    Not its noise, spikes, update period or drift (they change how well it is read, not what it reads). A
    distance sensor whose units differ (a gain or offset spread) is told apart by ``units``, the cell's
    ``units`` number its gain and offset are drawn from: its serial.
    """
    if isinstance(spec, ForceSensor):
        model = f"contact {spec.contact:g} N" if spec.contact is not None else f"spring {spec.stiffness:g} N/mm"
        unit = "N·m" if spec.axis.startswith("T") else "N"
        mount = f"tool {_vector(spec.mount)}, axis {spec.axis}"
        return SensorInfo(spec.name, unit, f"{spec.axis} of a force/torque sensor", "force", model, mount)
    curve = _characteristic(spec.characteristic)
    if spec.beam is not None:
        curve += f"; beam {spec.beam.angle:g} deg x {spec.beam.rays} rays ({spec.beam.reading})"
    curve += f"; {spec.adc_bits}-bit ADC at {spec.adc_reference:g} V"
    mount = f"{spec.frame} {_vector(spec.mount)} looking {_vector(spec.direction)}"
    serial = f"cell.units {units}" if spec.gain_spread or spec.offset_spread else ""  # all units alike: no serial
    return SensorInfo(spec.name, "counts", "distance sensor", "distance", curve, mount, serial)


def _characteristic(ch: Characteristic) -> str:
    valid = f"valid {ch.valid[0]:g}-{ch.valid[1]:g} mm"
    if ch.kind == "gp2d12":
        return f"gp2d12, {valid}"
    if ch.kind == "linear":
        return f"linear {ch.linear[0]:g} V {ch.linear[1]:+g} V/mm, {valid}"
    return "table " + " ".join(f"{d:g}:{v:g}" for d, v in ch.points) + f" (mm:V), {valid}"


def _vector(v: Vector) -> str:
    return "[" + ", ".join(f"{c:.6g}" for c in v) + "]"
