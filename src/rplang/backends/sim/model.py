"""The validated cell: what a cell file describes, as frozen dataclasses the simulator reads.

:mod:`~rplang.backends.sim.cell` builds a :class:`Cell` from a file, key by key; everything here is
already checked (units in the field comments: mm, degrees, seconds, volts, newtons).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import field
from functools import cached_property

from rplang.backends.tomlfile import Interval, Vector, Workspace
from rplang.geometry import Pose
from rplang.records import record


@record
class Motion:
    speed: float  # mm/s
    rotation_speed: float  # deg/s
    settle: float  # s after every motion


@record
class Characteristic:
    """Output voltage over distance. ``points`` are (mm, V) for ``table``; ``linear`` is (V at 0, V per mm)."""

    kind: str
    valid: Interval  # mm: a distance outside is a fault
    points: tuple[tuple[float, float], ...] = ()
    linear: tuple[float, float] = (0.0, 0.0)


@record
class Drift:
    """Warm-up: the gain and offset move from their start towards start + change with time constant ``tau``."""

    offset: float  # V added once warm
    gain: float  # relative change of the gain once warm
    tau: float  # s, from the start of the run (power-on)

    def share(self, t: float) -> float:
        """How far the drift has gone at time ``t`` (0 … 1)."""
        return 1.0 - math.exp(-max(0.0, t) / self.tau)


@record
class Beam:
    """A distance sensor's beam: a cone of full opening ``angle`` (degrees, 0 < angle < 180) sampled by
    ``rays`` rays (the axis among them); the reading is the nearest hit."""

    angle: float
    rays: int
    reading: str = "nearest"  # or "mean": the mean distance of the rays that hit (the spot's centroid)


@record
class DistanceSensor:
    """A ray (or a beam) from ``mount`` along ``direction``: in the world frame, or in the tool frame when
    ``frame`` is ``"tool"`` (then the sensor moves with every motion)."""

    name: str
    mount: Vector  # mm, in ``frame``
    direction: Vector  # unit vector, in ``frame``
    characteristic: Characteristic
    adc_bits: int
    adc_reference: float  # V
    noise: float  # V, σ of additive noise
    spike_rate: float  # share of readings with a spike
    spike_size: Interval  # V
    update_period: Interval  # s: mean and half-width of a uniform spread
    gain_spread: float  # ± relative
    offset_spread: float  # ± V
    drift: Drift | None = None
    kind: str = "distance"
    frame: str = "world"
    beam: Beam | None = None


@record
class ForceSensor:
    """One axis of a force/torque sensor in the tool frame (``axis``: Fx … Tz).

    Either ``contact`` (N, Fz only: the paper's switch-like reading while the tool presses into a face, rests
    on an upward one or carries an object) or ``stiffness`` (N/mm: a spring contact, the force growing with how
    deep the tool, or what it holds, presses into an object, on any face; torques about ``mount``, a point in
    the tool frame).
    """

    name: str
    contact: float | None  # N read while the tool presses onto an object (the paper's model)
    noise: float  # N, or N·m for a torque axis
    update_period: Interval  # s
    kind: str = "force"
    axis: str = "Fz"
    stiffness: float | None = None  # N/mm
    mount: Vector = (0.0, 0.0, 0.0)  # mm, tool frame: the point torques are taken about


@record
class Action:
    name: str
    does: str  # "grip" or "release"
    duration: float  # s
    doc: str = ""
    first_grasp_fails: float = 0.0  # share of executions whose first grip fails although the cup is placed right


@record
class Distribution:
    kind: str  # "uniform" [low, high] or "normal" [mean, sigma]
    a: float
    b: float


@record
class Cavity:
    """A pocket or hole open at the top face: a box (``size`` = width, length, depth) or a round hole
    (``size`` = diameter, diameter, depth), centred at ``at`` (mm, x and y in the object's top face).
    A depth equal to the object's height is a through hole."""

    shape: str  # "box" or "cylinder"
    size: Vector
    at: tuple[float, float]


@record
class Shape:
    """A solid in its own frame: origin at the centre of its top, z up, the solid below (z from -height to 0).

    ``size`` is the bounding box (width x, length y, height z). A cylinder's ``axis`` (0, 1, 2: x, y, z) is
    its length: a standing peg along z, a lying rod along x or y.
    """

    kind: str = "box"
    size: Vector = (1.0, 1.0, 1.0)
    axis: int = 2
    cavity: Cavity | None = None

    @cached_property
    def frame(self) -> tuple[tuple[Interval, Interval, Interval], bool, float]:
        """Its bounding box (own frame); whether it is a plain box (the paper's rod: the simulator's fast
        paths); its bounding sphere's radius. Made once per shape, not at every placement of a body."""
        w, length, h = self.size
        bounds = ((-w / 2, w / 2), (-length / 2, length / 2), (-h, 0.0))
        reach = math.sqrt(w * w + length * length + h * h) / 2 * (1 + 1e-9) + 1e-9
        return bounds, self.kind == "box" and self.cavity is None, reach


@record
class WorldObject:
    """An object of the task. ``pose`` is the nominal centre of its top face (the grasp point) and its
    orientation, in the world or, with ``on``, in the frame of a support's top face; ``offsets`` draw any of
    x, y, z (mm) and a, b, c (degrees) anew for every execution."""

    name: str
    size: Vector  # mm: width (x), length (y), height (z) in the object's frame (the shape's bounding box)
    pose: Pose
    offsets: Mapping[str, Distribution]
    grasp_tolerance: tuple[float, float]  # mm: across (x) and along (y) the object from its centre
    shape: Shape = field(default_factory=Shape)
    on: str | None = None  # the support it stands on


@record
class Support:
    """What objects stand on (a belt, a table, a lift, a fixture): a solid that is never grasped, with its
    own offsets per execution, which move everything standing on it."""

    name: str
    pose: Pose  # the centre of its top face, in the world
    offsets: Mapping[str, Distribution]
    shape: Shape


@record
class Cell:
    file: str
    name: str
    workspace: Workspace
    motion: Motion
    home: Pose
    poses: Mapping[str, Pose | tuple[Pose, ...]]  # a list of poses: a table (a pallet), a list in programs
    sensors: Mapping[str, DistanceSensor | ForceSensor]
    actions: Mapping[str, Action]
    conveyor_height: float | None  # mm: z of the belt's surface (documentation only; a support is a solid)
    objects: Mapping[str, WorldObject]
    notes: Mapping[str, str] = field(default_factory=dict)
    units: int = 0  # which physical units the cell's sensors are: their gain and offset are drawn from it
    supports: Mapping[str, Support] = field(default_factory=dict)
