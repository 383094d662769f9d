"""Poses: a position in mm and a KUKA-style orientation (A, B, C) in degrees.

A about Z, B about Y, C about X, applied as R = Rz(A) Ry(B) Rx(C). Pure
Python (no numpy) because poses are built on every MOVE and a start-up
without numpy keeps ``rp check`` fast.

A pose holds its angles normalised to (-180, 180], done once, where it is
made (:func:`normal_angle`): the workspace check, the rotation matrix and the
motion all read the same three numbers, so what is checked is what is
executed. An angle beyond ±:data:`MAX_ANGLE_DEG` is refused there.

Two kinds of arithmetic, kept apart on purpose:

* ``pose + offset`` and ``pose - pose`` are component-wise, the way a robot
  programmer reads ``p_pickup + {z: 50}``.
* :meth:`Pose.moved` and :meth:`Pose.offset_along` move along one axis of a
  *task frame* (the mapping's POSITION), which is what corrections need.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import ClassVar

from rplang.records import record

Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

COMPONENTS = ("x", "y", "z", "a", "b", "c")
#: Tolerances for pose equality: 0.01 mm and 0.01 degrees.
POSITION_TOLERANCE_MM = 0.01
ANGLE_TOLERANCE_DEG = 0.01
#: A frame axis's index by its name in a mapping's DIMENSION.
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}
#: The largest angle (degrees, either sign) a pose may be given: 2,777 turns. Beyond it an angle is no
#: orientation a program means, and a double holds it ever more coarsely (at 1e16° not even to the degree).
MAX_ANGLE_DEG = 1e6


class AngleError(ValueError):
    """An angle that is not finite or lies beyond ±MAX_ANGLE_DEG; ``component`` names it in a pose ("" if none)."""

    def __init__(self, message: str, component: str = "") -> None:
        super().__init__(message)
        self.component = component


def wrap_deg(angle: float) -> float:
    """An angle in degrees wrapped to (-180, 180]."""
    wrapped = math.fmod(angle, 360.0)
    if wrapped <= -180.0:
        wrapped += 360.0
    elif wrapped > 180.0:
        wrapped -= 360.0
    return wrapped


def normal_angle(angle: float) -> float:
    """``angle`` (degrees) normalised to (-180, 180]; :class:`AngleError` if not finite or beyond ±MAX_ANGLE_DEG.

    ``math.fmod`` is exact, so the normalised angle is the given one's true remainder however large it is;
    ``math.radians`` of a huge angle is not (its rounding error alone spans many turns).
    """
    if not abs(angle) <= MAX_ANGLE_DEG:  # also NaN
        raise AngleError(f"{angle:g}° is beyond the ±{MAX_ANGLE_DEG:,.0f}° an angle may have")
    return wrap_deg(angle)


def rotation_z(deg: float) -> Matrix:
    """The rotation by ``deg`` degrees about z."""
    return _rot(2, deg)


def _rot(axis: int, deg: float) -> Matrix:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    if axis == 0:
        return ((1.0, 0.0, 0.0), (0.0, c, -s), (0.0, s, c))
    if axis == 1:
        return ((c, 0.0, s), (0.0, 1.0, 0.0), (-s, 0.0, c))
    return ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))


def matmul(p: Matrix, q: Matrix) -> Matrix:
    """The product of two 3x3 matrices (written out: this runs on every motion and reading)."""
    (p0, p1, p2), (p3, p4, p5), (p6, p7, p8) = p
    (q0, q1, q2), (q3, q4, q5), (q6, q7, q8) = q
    return (
        (p0 * q0 + p1 * q3 + p2 * q6, p0 * q1 + p1 * q4 + p2 * q7, p0 * q2 + p1 * q5 + p2 * q8),
        (p3 * q0 + p4 * q3 + p5 * q6, p3 * q1 + p4 * q4 + p5 * q7, p3 * q2 + p4 * q5 + p5 * q8),
        (p6 * q0 + p7 * q3 + p8 * q6, p6 * q1 + p7 * q4 + p8 * q7, p6 * q2 + p7 * q5 + p8 * q8),
    )


def transpose(p: Matrix) -> Matrix:
    """The transpose (for a rotation: its inverse)."""
    (p0, p1, p2), (p3, p4, p5), (p6, p7, p8) = p
    return ((p0, p3, p6), (p1, p4, p7), (p2, p5, p8))


@lru_cache(maxsize=256)
def abc_rotation(a: float, b: float, c: float) -> Matrix:
    """R = Rz(a) Ry(b) Rx(c) for KUKA's A, B, C in degrees, in closed form (and cached: poses repeat)."""
    ra, rb, rc = math.radians(a), math.radians(b), math.radians(c)
    ca, sa, cb, sb, cc, sc = math.cos(ra), math.sin(ra), math.cos(rb), math.sin(rb), math.cos(rc), math.sin(rc)
    return (
        (ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc),
        (sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc),
        (-sb, cb * sc, cb * cc),
    )


@record(slots=True)
class Pose:
    """A Cartesian pose: x, y, z in mm; a, b, c in degrees, held normalised to (-180, 180].

    Raises :class:`AngleError` for an angle beyond ±:data:`MAX_ANGLE_DEG` (or not finite).
    """

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    a: float = 0.0
    b: float = 0.0
    c: float = 0.0

    ZERO: ClassVar[Pose]

    def __init__(
        self, x: float = 0.0, y: float = 0.0, z: float = 0.0, a: float = 0.0, b: float = 0.0, c: float = 0.0
    ) -> None:
        # Written out, not the dataclass's: each field is set through its slot's descriptor, not
        # ``object.__setattr__`` (a pose is made on every motion and correction: 6.9 k instead of 11.4 k
        # instructions). The one place angles are normalised; the comparisons are the fast path.
        _SET_X(self, x)
        _SET_Y(self, y)
        _SET_Z(self, z)
        _SET_A(self, a if -180.0 < a <= 180.0 else _normalised("a", a))
        _SET_B(self, b if -180.0 < b <= 180.0 else _normalised("b", b))
        _SET_C(self, c if -180.0 < c <= 180.0 else _normalised("c", c))

    # ``==`` and ``hash`` written out as a dataclass writes them: a record's shared ones loop over the fields, and
    # poses are compared (Case 2's shared reading, the simulator's caches) on the hot path.
    def __eq__(self, other: object) -> bool:
        if other.__class__ is self.__class__:  # as a dataclass's: no isinstance first (187 -> 174 ns)
            p, q = self, other
            return (p.x, p.y, p.z, p.a, p.b, p.c) == (q.x, q.y, q.z, q.a, q.b, q.c)
        return NotImplemented

    def __hash__(self) -> int:
        return hash((self.x, self.y, self.z, self.a, self.b, self.c))

    def component(self, name: str) -> float:
        value: float = getattr(self, name)
        return value

    def __add__(self, other: Pose) -> Pose:
        return Pose(
            self.x + other.x, self.y + other.y, self.z + other.z, self.a + other.a, self.b + other.b, self.c + other.c
        )

    def __sub__(self, other: Pose) -> Pose:
        return Pose(
            self.x - other.x, self.y - other.y, self.z - other.z, self.a - other.a, self.b - other.b, self.c - other.c
        )

    def __neg__(self) -> Pose:
        return Pose.ZERO - self

    def scaled(self, factor: float) -> Pose:
        """Every component times ``factor`` (a share of an offset ``p - q``; the angles normalised again)."""
        return Pose(*(factor * v for v in self.values()))

    def values(self) -> tuple[float, float, float, float, float, float]:
        return (self.x, self.y, self.z, self.a, self.b, self.c)

    def close_to(self, other: Pose) -> bool:
        """Equal within 0.01 mm per axis and 0.01 degrees per angle."""
        d = self - other
        return (
            max(abs(d.x), abs(d.y), abs(d.z)) <= POSITION_TOLERANCE_MM
            and max(abs(d.a), abs(d.b), abs(d.c)) <= ANGLE_TOLERANCE_DEG
        )

    def distance_to(self, other: Pose) -> float:
        """Straight-line distance between the positions, in mm."""
        return math.dist((self.x, self.y, self.z), (other.x, other.y, other.z))

    def rotation(self) -> Matrix:
        return abc_rotation(self.a, self.b, self.c)

    @staticmethod
    def from_rotation(x: float, y: float, z: float, r: Matrix, near: Pose | None = None) -> Pose:
        """The pose with position (x, y, z) and rotation matrix ``r``.

        Every orientation has two A, B, C triples, (a, b, c) and
        (a + 180, 180 - b, c + 180); the one nearer ``near`` (if given) is
        chosen, so turning a tool that points down keeps B near 180.
        """
        b = math.degrees(math.asin(max(-1.0, min(1.0, -r[2][0]))))
        if abs(r[2][0]) < 1.0 - 1e-12:
            a = math.degrees(math.atan2(r[1][0], r[0][0]))
            c = math.degrees(math.atan2(r[2][1], r[2][2]))
        else:  # gimbal lock: B = ±90°, put everything into A
            a = math.degrees(math.atan2(-r[0][1], r[1][1]))
            c = 0.0
        if near is not None:  # compared as the poses would hold the angles (wrap_deg: normal_angle here)
            # Both triples normalised once and handed to the pose as they are (its own normalisation is
            # wrap_deg too, and keeps a normal angle): every Rotation correction makes a pose here, and
            # each wrap_deg here or in the pose's making is a call. a and c lie in [-180, 180], b in
            # [-90, 90]: wrap_deg keeps all but -180 as they are.
            turned = wrap_deg(a + 180.0), wrap_deg(180.0 - b), wrap_deg(c + 180.0)
            a = a if a > -180.0 else wrap_deg(a)  # NaN too: wrap_deg keeps it, the pose refuses it
            c = c if c > -180.0 else wrap_deg(c)
            if _angular_distance(*turned, near) < _angular_distance(a, b, c, near):
                a, b, c = turned
        return Pose(x, y, z, a, b, c)

    def moved(self, frame: Pose, kind: str, axis: str, amount: float) -> Pose:
        """This pose moved by ``amount`` (mm or deg) along/about an axis of ``frame``.

        ``kind`` is ``"TRANSLATION"`` or ``"ROTATION"``, ``axis`` ``"X"``, ``"Y"``
        or ``"Z"``. A rotation turns the orientation about the frame's axis and
        keeps the position (the tool point turns in place).
        """
        k = AXIS_INDEX[axis]
        rf = frame.rotation()
        if kind == "TRANSLATION":
            return Pose(
                self.x + rf[0][k] * amount,
                self.y + rf[1][k] * amount,
                self.z + rf[2][k] * amount,
                self.a,
                self.b,
                self.c,
            )
        turn = matmul(matmul(rf, _rot(k, amount)), transpose(rf))
        return Pose.from_rotation(self.x, self.y, self.z, matmul(turn, self.rotation()), near=self)

    def offset_along(self, frame: Pose, kind: str, axis: str, origin: Pose | None = None) -> float:
        """How far this pose lies from ``origin`` along/about an axis of ``frame`` (mm or deg).

        ``origin`` defaults to ``frame`` (the tool frame of a POSITION); a mapping whose DIMENSION is meant in
        the world passes the world's axes through its POSITION as ``frame`` and the POSITION as ``origin``:
        a rotation is then the turn from the POSITION's orientation to this one, about the world axis.
        """
        k = AXIS_INDEX[axis]
        rf = frame.rotation()
        if kind == "TRANSLATION":
            return sum((rf[0][k] * (self.x - frame.x), rf[1][k] * (self.y - frame.y), rf[2][k] * (self.z - frame.z)))
        if origin is None:
            relative = matmul(transpose(rf), self.rotation())
        else:  # the turn origin -> self, in world axes, seen in the frame's axes
            turn = matmul(self.rotation(), transpose(origin.rotation()))
            relative = matmul(matmul(transpose(rf), turn), rf)
        i, j = [n for n in range(3) if n != k]
        # For a rotation about axis k, R[j][i] = sin θ and R[i][i] = cos θ (X: y,z; Y: z,x; Z: x,y).
        if k == 1:
            i, j = j, i
        return math.degrees(math.atan2(relative[j][i], relative[i][i]))

    def world_axes(self) -> Pose:
        """A frame at this pose's position with the world's axes (a mapping's FRAME WORLD)."""
        return Pose(self.x, self.y, self.z, 0.0, 0.0, 0.0)

    def __str__(self) -> str:
        return "{" + ", ".join(f"{n}: {_fmt(v)}" for n, v in zip(COMPONENTS, self.values(), strict=True)) + "}"


def _angular_distance(a: float, b: float, c: float, q: Pose) -> float:
    """The turn, summed over the angles (deg), from normalised angles ``a, b, c`` to pose ``q``'s."""
    da, db, dc = a - q.a, b - q.b, c - q.c  # wrap_deg keeps an angle within (-180, 180] as it is: only the others
    return sum(
        (
            abs(da if -180.0 < da <= 180.0 else wrap_deg(da)),
            abs(db if -180.0 < db <= 180.0 else wrap_deg(db)),
            abs(dc if -180.0 < dc <= 180.0 else wrap_deg(dc)),
        )
    )


def _fmt(value: float) -> str:
    text = f"{value:.3f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def _normalised(name: str, angle: float) -> float:
    """Component ``name``'s ``angle`` normalised (:func:`normal_angle`); the AngleError names the component."""
    try:
        return normal_angle(angle)
    except AngleError as error:
        raise AngleError(f"{name} = {error}", name) from None


_SET_X, _SET_Y, _SET_Z, _SET_A, _SET_B, _SET_C = (Pose.__dict__[name].__set__ for name in COMPONENTS)
Pose.ZERO = Pose()
