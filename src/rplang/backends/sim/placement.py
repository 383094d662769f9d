"""Where the solids lie in one execution: supports first, then the objects standing on them or in the world.

Every offset (x, y, z in mm; a, b, c in degrees) is drawn from one generator per execution, supports in the
cell's order and then objects, each in its own key order: a cell without supports draws exactly what it drew
before supports existed, so its executions stay the same bit for bit.
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import lru_cache
from typing import Protocol

from rplang.backends.sim.model import Cell, Distribution, Support, WorldObject
from rplang.backends.sim.world import Body, add, apply
from rplang.geometry import Matrix, abc_rotation, matmul, rotation_z


class Draws(Protocol):
    """What a placement draws from: a :class:`numpy.random.Generator`, or :class:`~rplang.backends.sim.seeding.
    Doubles` for a cell whose offsets are all uniform."""

    def uniform(self, low: float, high: float) -> float: ...

    def normal(self, loc: float, scale: float) -> float: ...


_KEYS = ("x", "y", "z", "a", "b", "c")


def place(cell: Cell, rng: Draws | None) -> tuple[dict[str, Body], dict[str, Body]]:
    """The objects and the supports of one execution (``rng`` None: every offset zero, the reference)."""
    supports = {name: _body(spec, _draw(spec.offsets, rng), None) for name, spec in cell.supports.items()}
    objects = {
        name: _body(spec, _draw(spec.offsets, rng), supports[spec.on] if spec.on is not None else None)
        for name, spec in cell.objects.items()
    }
    return objects, supports


def _draw(offsets: Mapping[str, Distribution], rng: Draws | None) -> dict[str, float]:
    drawn = dict.fromkeys(_KEYS, 0.0)
    if rng is not None:
        for k, dist in offsets.items():
            drawn[k] = float(rng.uniform(dist.a, dist.b) if dist.kind == "uniform" else rng.normal(dist.a, dist.b))
    return drawn


def _rotation(a: float, b: float, c: float) -> Matrix:
    # A yaw alone through rotation_z, as before b and c existed: the paper's rod turns bit for bit as it did.
    return rotation_z(a) if b == 0.0 and c == 0.0 else abc_rotation(a, b, c)


#: A solid's rotation with every offset zero: made once per orientation of the cell, not at every placement
#: (keyed by the three angles: a Pose's own hash and equality are Python code).
_nominal_rotation = lru_cache(maxsize=64)(_rotation)


def _tilts(spec: WorldObject | Support) -> bool:
    return spec.pose.b != 0.0 or spec.pose.c != 0.0 or "b" in spec.offsets or "c" in spec.offsets


def _body(spec: WorldObject | Support, offset: dict[str, float], support: Body | None) -> Body:
    p = spec.pose
    position = (p.x + offset["x"], p.y + offset["y"], p.z + offset["z"])
    rotation = _rotation(p.a + offset["a"], p.b + offset["b"], p.c + offset["c"])
    nominal = (p.x, p.y, p.z)
    nominal_rotation = _nominal_rotation(p.a, p.b, p.c)
    yaw, tilted, nominal_yaw = offset["a"], _tilts(spec), p.a
    if support is not None:
        position = add(support.position, apply(support.rotation, position))
        rotation = matmul(support.rotation, rotation)
        nominal = add(support.nominal, apply(support.nominal_rotation, nominal))
        nominal_rotation = matmul(support.nominal_rotation, nominal_rotation)
        yaw += support.yaw
        tilted = tilted or support.tilted
        nominal_yaw += support.nominal_yaw
    return Body(spec, position, rotation, yaw, None, nominal, tilted, nominal_rotation, nominal_yaw)
