"""Can a distance sensor ever see anything? The cell's check, at load, of a sensor pointing nowhere.

A ray that no placement of a solid, and no object the robot might carry, can meet within the sensor's
valid range is a mistake in the cell (a sign, a swapped axis), not a fault to meet at the first reading:
:func:`check_sight` raises one :class:`~rplang.errors.ConfigError` (exit 65) that names the sensor and the
line of its ``direction`` in the cell file.

The check is conservative — it never refuses a sensor that might see something:

* every solid is bounded by an axis-aligned box holding every place its offsets may put it: its bounding
  sphere about its nominal centre, grown by its own and its support's translation offsets (a uniform
  offset's bounds, a normal one's mean ± 6 σ; an object's are along its support's axes, so they grow the
  box by their length along every axis); a support that may turn takes its objects round with it, so they
  are bounded by the sphere about the support's top centre that holds them;
* an object the gripper holds can be anywhere the tool can go: the workspace box, grown by the largest
  object's diameter;
* a ray is the stretch of it within the sensor's valid range (a nearer hit is a fault, not a reading),
  tested against those boxes (the slab test); a beam is every one of its rays.

A sensor on the tool always passes: wherever its rays point (but back into the flange, which the loader
refuses), they may meet what the tool carries, or a solid the tool is brought to.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from rplang.backends.sim import placement, world
from rplang.backends.sim.model import Cell, DistanceSensor, Distribution
from rplang.backends.tomlfile import Reader

Box = tuple[tuple[float, float], tuple[float, float], tuple[float, float]]

#: A normal offset is bounded here by its mean ± this many sigmas (one draw in 10⁹ lies beyond).
_SIGMAS = 6.0


def check_sight(cell: Cell, reader: Reader) -> None:
    """Raise a :class:`ConfigError` for the first distance sensor none of whose rays can meet a solid (at its
    direction in the file ``reader`` reads)."""
    boxes = reach_boxes(cell)
    for spec in cell.sensors.values():
        if isinstance(spec, DistanceSensor) and not _sees(spec, boxes):
            path = f"sensors.{spec.name}.direction"
            far = spec.characteristic.valid[1]
            raise reader.error(
                path,
                f"the sensor {spec.name} points nowhere: none of its rays meets a solid within its range "
                f"({far / 10:g} cm), wherever the cell's objects and supports may lie or the robot may carry one; "
                f"turn its direction towards them (see `rp view {cell.file}` for where it looks)",
            )


def reach_boxes(cell: Cell) -> list[Box]:
    """Boxes (world, mm) that hold every solid wherever it may lie, and every object the tool may carry."""
    objects, supports = placement.place(cell, None)
    boxes = []
    for name, body in supports.items():
        boxes.append(_grown(_around(body.centre(), body.reach), cell.supports[name].offsets))
    largest = 0.0
    for name, body in objects.items():
        spec = cell.objects[name]
        support = supports.get(spec.on) if spec.on is not None else None
        centre, radius = body.centre(), body.reach
        if support is not None and any(k in support.spec.offsets for k in "abc"):  # it turns them round
            centre, radius = support.position, math.dist(centre, support.position) + body.reach
        if support is None:
            boxes.append(_grown(_around(centre, radius), spec.offsets))
        else:  # its offsets are along the support's axes, which may be turned: as far along any world axis
            moves = [_bounds(spec.offsets[k]) for k in "xyz" if k in spec.offsets]
            shift = math.sqrt(sum(max(-low, high) ** 2 for low, high in moves))
            boxes.append(_grown(_around(centre, radius + shift), support.spec.offsets))
        largest = max(largest, 2.0 * body.reach)
    if objects:  # held: anywhere the tool goes
        boxes.append(_workspace(cell, largest))
    return boxes


def _sees(spec: DistanceSensor, boxes: list[Box]) -> bool:
    if spec.frame == "tool":
        return True
    near, far = spec.characteristic.valid
    return any(_meets(spec.mount, d, near, far, box) for d in _directions(spec) for box in boxes)


def _directions(spec: DistanceSensor) -> tuple[world.Vector, ...]:
    if spec.beam is None:
        return (spec.direction,)
    return world.beam_directions(spec.direction, spec.beam.angle, spec.beam.rays)


def _meets(origin: world.Vector, direction: world.Vector, near: float, far: float, box: Box) -> bool:
    """Does the segment origin + t·direction, near ≤ t ≤ far, meet the box?"""
    hit = world.slab(origin, direction, box)
    return hit is not None and hit[1] >= near and hit[0] <= far


def _around(centre: world.Vector, radius: float) -> Box:
    x, y, z = centre
    return ((x - radius, x + radius), (y - radius, y + radius), (z - radius, z + radius))


def _grown(box: Box, offsets: Mapping[str, Distribution]) -> Box:
    """The box moved by every translation the offsets may draw."""
    grown = []
    for (low, high), key in zip(box, "xyz", strict=True):
        least, most = _bounds(offsets[key]) if key in offsets else (0.0, 0.0)
        grown.append((low + least, high + most))
    return (grown[0], grown[1], grown[2])


def _bounds(dist: Distribution) -> tuple[float, float]:
    """The least and the most an offset may draw, with 0 (the nominal place) between them."""
    if dist.kind == "uniform":
        least, most = dist.a, dist.b
    else:
        least, most = dist.a - _SIGMAS * dist.b, dist.a + _SIGMAS * dist.b
    return min(least, 0.0), max(most, 0.0)


def _workspace(cell: Cell, margin: float) -> Box:
    ws = cell.workspace
    return (
        (ws.x[0] - margin, ws.x[1] + margin),
        (ws.y[0] - margin, ws.y[1] + margin),
        (ws.z[0] - margin, ws.z[1] + margin),
    )
