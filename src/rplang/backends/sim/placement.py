"""Where the solids lie in one execution: supports first, then the objects standing on them or in the world.

Every offset (x, y, z in mm; a, b, c in degrees) is drawn from one generator per execution, supports in the
cell's order and then objects, each in its own key order: a cell without supports draws exactly what it drew
before supports existed, so its executions stay the same bit for bit.

Every reset places the cell anew, so what does not depend on the draws — a solid's nominal place and
rotation, whether it tilts, which offsets it draws — is worked out once per cell (:class:`Placer`); a
placement then draws, adds and turns, the same operations in the same order as ever.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

from rplang.backends.sim.model import Cell, Support, WorldObject
from rplang.backends.sim.world import Body, Vector, add, apply
from rplang.geometry import Matrix, abc_rotation, matmul, rotation_z


class Draws(Protocol):
    """What a placement draws from: a :class:`numpy.random.Generator`, or :class:`~rplang.backends.sim.seeding.
    Doubles` for a cell whose offsets are all uniform."""

    def uniform(self, low: float, high: float) -> float: ...

    def normal(self, loc: float, scale: float) -> float: ...


_KEYS = ("x", "y", "z", "a", "b", "c")


def place(cell: Cell, rng: Draws | None) -> tuple[dict[str, Body], dict[str, Body]]:
    """The objects and the supports of one execution (``rng`` None: every offset zero, the reference)."""
    return Placer(cell).place(rng)


class Placer:
    """A cell's placements: :meth:`place` for each execution, the solids' constants worked out once.

    ``uniform`` says the offsets it draws are all uniform (then a :class:`~rplang.backends.sim.seeding.Doubles`
    may serve as ``rng``).
    """

    def __init__(self, cell: Cell) -> None:
        self.supports = [_Solid(name, spec, None) for name, spec in cell.supports.items()]
        supports_by_name = {solid.name: solid for solid in self.supports}
        self.objects = [
            _Solid(name, spec, supports_by_name[spec.on] if spec.on is not None else None)
            for name, spec in cell.objects.items()
        ]
        solids = [*self.supports, *self.objects]
        self.uniform = all(uniform for solid in solids for _, uniform, _, _ in solid.draws)

    def place(self, rng: Draws | None) -> tuple[dict[str, Body], dict[str, Body]]:
        """The objects and the supports of one execution (``rng`` None: every offset zero, the reference)."""
        supports = {solid.name: solid.body(rng, None) for solid in self.supports}
        objects = {
            solid.name: solid.body(rng, supports[solid.on] if solid.on is not None else None) for solid in self.objects
        }
        return objects, supports

    def place_again(self, objects: Mapping[str, Body], supports: Mapping[str, Body], rng: Draws) -> None:
        """The bodies :meth:`place` made, placed anew as it would place new ones (the next execution's), and
        let go of if held: a body's other state is its solid's, the same in every placement."""
        for solid in self.supports:
            solid.put(supports[solid.name], rng, None)
        for solid in self.objects:
            solid.put(objects[solid.name], rng, supports[solid.on] if solid.on is not None else None)


def _rotation(a: float, b: float, c: float) -> Matrix:
    # A yaw alone through rotation_z, as before b and c existed: the paper's rod turns bit for bit as it did.
    return rotation_z(a) if b == 0.0 and c == 0.0 else abc_rotation(a, b, c)


class _Solid:
    """One support or object of a cell: what its placements share."""

    nominal: Vector  # mm: its top centre with every offset zero (its own and its support's)
    nominal_rotation: Matrix
    nominal_yaw: float  # degrees

    def __init__(self, name: str, spec: WorldObject | Support, support: _Solid | None) -> None:
        self.name, self.spec = name, spec
        self.on = spec.on if isinstance(spec, WorldObject) else None
        #: (index in x … c, uniform?, its two numbers), in the offsets' own order: the order they are drawn in
        self.draws = [(_KEYS.index(k), d.kind == "uniform", d.a, d.b) for k, d in spec.offsets.items()]
        p = spec.pose
        # A yaw alone unless it turns about x or y (nominally or by an offset): b and c stay 0.0 + 0.0 = 0.0.
        self.turns_over = p.b != 0.0 or p.c != 0.0 or "b" in spec.offsets or "c" in spec.offsets
        self.tilted = self.turns_over
        nominal: Vector = (p.x, p.y, p.z)
        nominal_rotation, nominal_yaw = _rotation(p.a, p.b, p.c), p.a  # (once per cell: the Placer's)
        if support is not None:
            nominal = add(support.nominal, apply(support.nominal_rotation, nominal))
            nominal_rotation = matmul(support.nominal_rotation, nominal_rotation)
            nominal_yaw += support.nominal_yaw
            self.tilted = self.tilted or support.tilted
        self.nominal, self.nominal_rotation, self.nominal_yaw = nominal, nominal_rotation, nominal_yaw

    def body(self, rng: Draws | None, support: Body | None) -> Body:
        """The solid as ``rng``'s draws place it, on ``support`` (placed already) if it stands on one."""
        position, rotation, yaw = self.pose(rng, support)
        return Body(
            self.spec, position, rotation, yaw, None, self.nominal, self.tilted, self.nominal_rotation, self.nominal_yaw
        )

    def put(self, body: Body, rng: Draws, support: Body | None) -> None:
        """``body`` (this solid's) where ``rng``'s draws place it, as :meth:`body` would make it."""
        body.position, body.rotation, body.yaw = self.pose(rng, support)
        if body.held is not None:
            body.release()

    def pose(self, rng: Draws | None, support: Body | None) -> tuple[Vector, Matrix, float]:
        """Its top centre (mm), rotation and yaw (degrees) as ``rng``'s draws place it, on ``support``."""
        offset = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        if rng is not None:
            for i, uniform, a, b in self.draws:
                offset[i] = float(rng.uniform(a, b) if uniform else rng.normal(a, b))
        p = self.spec.pose
        ox, oy, oz, oa, ob, oc = offset
        position = (p.x + ox, p.y + oy, p.z + oz)
        if self.turns_over:
            rotation = _rotation(p.a + oa, p.b + ob, p.c + oc)
        else:  # b and c are 0.0 + 0.0: _rotation's yaw
            rotation = rotation_z(p.a + oa)
        yaw = oa
        if support is not None:
            position = add(support.position, apply(support.rotation, position))
            rotation = matmul(support.rotation, rotation)
            yaw += support.yaw
        return position, rotation, yaw
