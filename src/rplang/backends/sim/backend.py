"""The simulated cell: a kinematic world behind the backend protocol.

No physics is integrated; the world is geometry and a clock.

* **Objects** are solids — boxes, cylinders, either with a pocket or hole —
  standing in the world or on supports (a belt, a table, a lift, a
  fixture), placed anew by :meth:`reset` for every execution with the
  cell's random offsets (:mod:`~rplang.backends.sim.placement`). A grasped
  object moves rigidly with the tool, so turning the tool turns the object
  — which is why the paper's rotation is Case 2 (the motion alters the
  signal) and its translation Case 1 (the robot's search does not move the
  rod).
* **Distance sensors** are rays or beams from their mounts, fixed in the
  world or carried by the tool (:mod:`~rplang.backends.sim.sensing`): the
  reading is the characteristic's voltage at the distance to the first
  face hit, with the unit's own gain and offset (drawn once per run within
  the data sheet's spread), additive Gaussian noise, rare spikes, and an
  ADC. A distance outside the valid range, or no object in view, is a fault
  (:class:`~rplang.backends.base.BackendError`), never a reading.
* **Force/torque sensors** read one axis in the tool frame: the paper's
  switch-like contact, or a spring contact on any face of a solid.
* **The vacuum gripper** holds an object only when the tool is on its top
  within the grasp tolerance and not over its cavity; otherwise the grasp
  fails with a clear error at the call. A grip action's
  ``first_grasp_fails`` share of executions (drawn from (seed, execution),
  a stream of its own) also fail their first grip, placed right or not: a
  seal that a second attempt makes (what a program's TRY … RETRY is for).
* **Time**: a motion takes its length over the speed (or its angle over the
  rotation speed, whichever is longer) plus the settling time; a sensor read
  waits for the sensor's next update; actions take their duration. Every
  commanded pose is checked against the workspace (and against driving the
  tool into an object) before the motion: a violation raises and the robot
  does not move.

Reproducible: every random stream is a :class:`numpy.random.Generator`
seeded from (seed, purpose, index, execution). The rod's placement, the
noise and the sensor phases of execution k depend only on (seed, k), so
two runs that read their sensors differently still meet the same rods. The
units' gain and offset depend on the cell's ``units`` number only: the
same sensors in every run. Noise is drawn in blocks for speed.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, ClassVar

from rplang.backends.base import ActionInfo, ActionValue, BackendError, Description, SensorInfo, valid_seed
from rplang.backends.sim import placement, sensing, world
from rplang.backends.sim.cell import (
    Cell,
    DistanceSensor,
    Distribution,
    ForceSensor,
    WorldObject,
    load_cell,
)
from rplang.backends.sim.characteristics import curve
from rplang.backends.sim.sensing import describe_sensor
from rplang.backends.tomlfile import key_span
from rplang.geometry import AXIS_INDEX, Matrix, Pose, abc_rotation, matmul, transpose

# numpy is imported when the first random number is drawn, not to check a program: the first draw imports
# seeding (and so numpy) through _Seeding, which keeps its two makers.
if TYPE_CHECKING:
    import numpy as np

    from rplang.backends.sim.seeding import Doubles

_BLOCK = 64  # an execution reads a sensor a few dozen times at most

#: 1.5 * 2**52: a positive double below 2**51 plus this, minus this, is that double rounded to a whole number,
#: ties to even (the sum's spacing is 1, and IEEE 754 rounds to nearest, ties to even), which is round()'s
#: answer: two additions instead of round() and float() (an ADC's reading, a sixth of its cost).
_ROUNDING = 6755399441055744.0


def _first_generator(key: Sequence[int], vary: int) -> np.random.Generator:
    _Seeding.load()
    return _Seeding.generator(key, vary)


def _first_doubles(key: Sequence[int], vary: int) -> Doubles | np.random.Generator:
    _Seeding.load()
    return _Seeding.doubles(key, vary)


class _Seeding:
    """:mod:`~rplang.backends.sim.seeding`'s two makers, kept here once imported (with numpy) at the first draw:
    a function's ``import`` statement costs ~1,000 instructions every time, and every execution makes a
    placement's stream and a noise stream. Until then each is a stand-in that loads them and passes its call on."""

    generator: ClassVar[Callable[[Sequence[int], int], np.random.Generator]] = _first_generator
    doubles: ClassVar[Callable[[Sequence[int], int], Doubles | np.random.Generator]] = _first_doubles

    @classmethod
    def load(cls) -> None:
        import rplang.backends.sim.seeding as seeding

        cls.generator, cls.doubles = seeding.generator, seeding.doubles


# Random streams, by purpose.
_PLACEMENT, _NOISE, _SPREAD, _REFERENCE, _GRASP = range(5)


class _Stream:
    """Standard normals and uniforms in blocks from a generator made on first use (seeding one costs ~15 µs,
    and a stream is keyed anew for every execution: :meth:`restart`).

    Each block is used from its end; the two lists are refilled in place and live as long as the stream, so
    that a reader may hold them and pop a number itself (``normals.pop() if normals else stream.normal()``):
    the same numbers in the same order as calling :meth:`normal` and :meth:`uniform`.
    """

    def __init__(self) -> None:
        self.key: Sequence[int] = ()
        self._rng: np.random.Generator | None = None
        self._out: tuple[np.ndarray, np.ndarray] | None = None  # the normals' and uniforms' block, drawn into
        self.normals: list[float] = []
        self.uniforms: list[float] = []

    def restart(self, key: Sequence[int]) -> None:
        """From now on the numbers of ``default_rng(key)``, from their first."""
        self.key, self._rng = key, None
        self.normals.clear()
        self.uniforms.clear()

    def _generator(self) -> np.random.Generator:
        if self._rng is None:
            self._rng = _Seeding.generator(self.key, 2)  # default_rng(key); the execution is key[2]
            if self._out is None:  # once a stream: numpy is loaded by now
                import numpy as np

                self._out = np.empty(_BLOCK), np.empty(_BLOCK)
        return self._rng

    # A block is drawn into the stream's own array (``out=``), then listed: the same draws as a new array of
    # _BLOCK, without numpy making one (~1,000 instructions a block, two blocks an execution).
    def normal(self) -> float:
        if not self.normals:
            generator = self._generator()
            assert self._out is not None
            self.normals.extend(generator.standard_normal(out=self._out[0]).tolist())
        return self.normals.pop()

    def uniform(self) -> float:
        if not self.uniforms:
            generator = self._generator()
            assert self._out is not None
            self.uniforms.extend(generator.random(out=self._out[1]).tolist())
        return self.uniforms.pop()


class _Clocked:
    """A sensor's update schedule: readings are taken at update instants.

    The first update's phase is drawn on the first reading, for every sensor
    sharing the stream at once and in their order, so that nothing is drawn
    (and numpy not even imported) to merely check a program.

    A period (the time to the next update, s) is the mean spread uniformly over ± its half-width,
    ``mean + spread * (2u - 1)``: written out where it is drawn (:meth:`_phased`, :meth:`wait`, a distance
    sensor's reader), as a call there cost more than the draw. The stream's uniforms are popped directly.
    """

    def __init__(self, period: tuple[float, float], timing: _Stream, peers: list[_Clocked]) -> None:
        self.mean, self.spread = period
        self.timing = timing
        self.uniforms = timing.uniforms
        self.start = 0.0
        self.next: float | None = None
        self.peers = peers  # the clocks sharing the stream, in sensor order (this one among them)
        peers.append(self)

    def _phased(self, start: float) -> float:
        """An update drawn afresh after ``start``: a period's uniform share after it."""
        uniforms = self.uniforms
        u = uniforms.pop() if uniforms else self.timing.uniform()
        period = self.mean + self.spread * (2.0 * u - 1.0)
        return start + period * (uniforms.pop() if uniforms else self.timing.uniform())

    def wait(self, now: float) -> float:
        """The time of the first update after ``now``."""
        at = self.next
        if at is None:
            for clock in self.peers:  # the first update of each, after the start
                clock.next = clock._phased(clock.start)
            at = self.next
            assert at is not None
        uniforms, timing = self.uniforms, self.timing
        if at <= now:  # a phase after a long pause: as the first update's, from now
            at = self._phased(now)
        u = uniforms.pop() if uniforms else timing.uniform()
        self.next = at + (self.mean + self.spread * (2.0 * u - 1.0))  # a period later
        return at


class _Channels:
    """One purpose's stream (an execution's noise, or a reference's), the sensors' update schedules on it, and
    the sensors' readers that hold them (made at a sensor's first reading, or when handed out): made once,
    restarted for every execution."""

    def __init__(self, sensors: Iterable[DistanceSensor | ForceSensor]) -> None:
        self.stream = _Stream()
        peers: list[_Clocked] = []
        self.clocks = {s.name: _Clocked(s.update_period, self.stream, peers) for s in sensors}
        self.readers: dict[str, Callable[[], float]] = {}

    def restart(self, key: Sequence[int], now: float) -> None:
        """The stream keyed ``key``, every schedule's first update yet to be drawn, from ``now`` on."""
        self.stream.restart(key)
        for clock in self.clocks.values():
            clock.start, clock.next = now, None


class SimBackend:
    """A simulated robot cell described by a :class:`~rplang.backends.sim.cell.Cell`.

    ``cell`` is a loaded :class:`Cell` or the path of a cell file (loaded here: a bad file raises
    :class:`~rplang.errors.ConfigError`); ``None`` is the paper's cell. ``seed`` is a whole number
    from 0 to 2**63 - 1 (default 0).
    """

    name = "sim"

    def __init__(
        self, cell: Cell | str | Path | None = None, *, seed: int | None = None, units: int | None = None
    ) -> None:
        self.cell = load_cell(cell if cell is not None else _default_cell()) if not isinstance(cell, Cell) else cell
        self.seed = 0 if seed is None else valid_seed(seed)
        # The sensors are physical units of the cell, the same in every run: their gain and offset come from
        # the cell's `units` number, not from the run's seed (a study may pass `units` to vary them).
        self.units = self.cell.units if units is None else units
        self._clock = 0.0
        self._pose = self.cell.home
        self._execution = 0
        self._gripped = False  # has this execution tried a grip yet?
        self.stopped = False
        self._path: tuple[Pose, Pose, float, float] | None = None  # a guarded motion's (start, target, t0, s)
        self._channels: dict[int, _Channels] = {}  # by purpose: _NOISE, _REFERENCE
        self._live = self._channels[_NOISE] = _Channels(self.cell.sensors.values())
        self._readers = self._live.readers
        self._streams()
        self._bodies: dict[str, world.Body] = {}
        self._supports: dict[str, world.Body] = {}
        self._all: list[world.Body] = []
        # The scene's version: one more whenever the tool or a solid may have moved (_put_tool, _set_world and
        # reset, the only places that change them); a distance sensor's reader keeps what it saw at which version.
        self._moved = 0
        self._units: dict[str, tuple[float, float]] | None = None  # each distance sensor's (gain, offset V)
        self._looks: dict[str, str] = {}  # _look's text per sensor: the cell file is scanned once, not per fault
        self._kept: tuple[object, float] = (None, 0.0)  # a rotation and the angle between it and itself
        # _put_tool's pose and rotation; where reset puts the tool (as _put_tool keeps it)
        self._turned: tuple[Pose | None, Matrix] = (self._pose, self._pose.rotation())
        self._home = self._turned
        self._placer = placement.Placer(self.cell)
        self._set_world(*self._placer.place(None))

    def _rng(self, purpose: int, index: int, execution: int = 0) -> np.random.Generator:
        """``numpy.random.default_rng([seed, purpose, index, execution])``, made from blocks of executions
        (:mod:`~rplang.backends.sim.seeding`): the execution runs on in ``index`` (placement) or ``execution``."""
        return _Seeding.generator((self.seed, purpose, index, execution), 3 if execution else 2)

    def _draw_units(self) -> dict[str, tuple[float, float]]:
        """Each distance sensor's own gain and offset (V), drawn from the cell's ``units`` (at the first reading:
        a plain attribute from then on, not a property, as every reading looks it up)."""
        import numpy as np

        self._units = {}
        for i, s in enumerate(self.cell.sensors.values()):
            if isinstance(s, DistanceSensor):
                u = np.random.default_rng([self.units, _SPREAD, i]).uniform(-1.0, 1.0, 2)
                self._units[s.name] = (1.0 + s.gain_spread * float(u[0]), s.offset_spread * float(u[1]))
        return self._units

    def _streams(self, purpose: int = _NOISE, keep: _Channels | None = None) -> None:
        """Noise and update phases drawn afresh from (seed, execution): an execution depends on nothing before
        it but S, so 50 + 50 executions in two runs are the same as 100 in one. One stream serves every sensor
        of the execution (seeding a generator costs more than an execution's draws). The purpose's channels
        are restarted, unless they are ``keep`` (to be restored afterwards): then new ones."""
        channels = self._channels.get(purpose)
        if channels is None or channels is keep:
            channels = _Channels(self.cell.sensors.values())
            self._channels.setdefault(purpose, channels)
        channels.restart((self.seed, purpose, self._execution), self._clock)
        self._live, self._readers = channels, channels.readers

    # ---- declarations
    def sensors(self) -> Mapping[str, SensorInfo]:
        return {s.name: describe_sensor(s, self.units) for s in self.cell.sensors.values()}

    def actions(self) -> Mapping[str, ActionInfo]:
        return {a.name: ActionInfo(a.name, 0, "none", a.doc) for a in self.cell.actions.values()}

    def poses(self) -> Mapping[str, Pose | tuple[Pose, ...]]:
        return self.cell.poses

    # ---- the world
    def reset(self, execution: int) -> None:
        """Execution ``execution``: a new rod (its offsets drawn from (seed, execution)), the robot at home."""
        self._execution = execution
        self._gripped = False
        self._pose = self.cell.home
        self._turned = self._home
        self._streams()
        # the solids placed anew (the bodies the last placement made: reset is never inside nominal()), a new
        # version of the scene
        self._placer.place_again(self._bodies, self._supports, self._placement(execution))
        self._moved += 1

    def _placement(self, execution: int) -> placement.Draws:
        """The placement's stream of execution ``execution``: ``_rng(_PLACEMENT, execution)``, or its doubles
        drawn in plain Python (:class:`seeding.Doubles`) when the cell's offsets are all uniform (the paper's)."""
        if not self._placer.uniform:
            return self._rng(_PLACEMENT, execution)
        return _Seeding.doubles((self.seed, _PLACEMENT, execution, 0), 2)

    def _set_world(self, bodies: dict[str, world.Body], supports: dict[str, world.Body]) -> None:
        """The objects and supports from now on (a placement, or the saved one back)."""
        self._bodies, self._supports = bodies, supports
        self._all = [*bodies.values(), *supports.values()]
        self._moved += 1

    def placed(self, execution: int | None) -> tuple[dict[str, world.Body], dict[str, world.Body]]:
        """The objects and supports as execution ``execution`` places them (None: the reference), for rp view."""
        return self._placer.place(None if execution is None else self._placement(execution))

    def describe(self) -> Description:
        return Description(self.seed, self.cell.file)

    def truth(self, frame: Pose, kind: str, axis: str) -> float | None:
        """The (first) object's true offset from ``frame`` along a mapping's dimension, for reports."""
        body = next(iter(self._bodies.values()), None)
        if body is None:
            return None
        r = frame.rotation()
        k = AXIS_INDEX[axis]
        if kind == "TRANSLATION":  # the offset from the nominal place along the axis: world.sub written out
            (x, y, z), (nx, ny, nz) = body.position, body.nominal
            return sum((r[0][k] * (x - nx), r[1][k] * (y - ny), r[2][k] * (z - nz)))
        if body.tilted:  # turned about more than z: the turn's rotation vector along the frame's axis
            turn = world.rotation_vector(matmul(body.rotation, transpose(body.nominal_rotation)))
            return sum(r[i][k] * turn[i] for i in range(3))
        return body.yaw * r[2][k]  # a yaw about world z

    def true_curve(
        self,
        frame: Pose,
        kind: str,
        axis: str,
        terms: Sequence[tuple[str, float]],
        span: tuple[float, float],
        points: int = 49,
        position: Pose | None = None,
    ) -> list[tuple[float, float]]:
        """The change function of this cell's sensors, noise-free: (offset, s - s_ref) over ``span``.

        For plots and oracles. The first object is placed at each offset of the
        mapping's dimension (a translation along the world axis nearest the
        frame's, or a yaw); offsets where a sensor faults are left out. Sensors
        that all ride on the tool see the tool moved by the offset instead: from
        ``position`` (the mapping's POSITION, default ``frame``), oriented as
        the tool is there, along ``frame``'s axis — for FRAME WORLD ``frame``
        has the world's axes, not the tool's orientation.
        """
        tool = frame if position is None else position
        r = frame.rotation()
        k = "XYZ".index(axis)
        nearest = max(range(3), key=lambda i: abs(r[i][k]))  # the world axis nearest the frame's
        key, sign = ("cba" if kind == "ROTATION" else "xyz")[nearest], r[nearest][k]
        quiet = replace(
            self.cell,
            sensors={n: replace(s, noise=0.0, spike_rate=0.0) if isinstance(s, DistanceSensor) else s
                     for n, s in self.cell.sensors.items()},
            supports={n: replace(s, offsets={}) for n, s in self.cell.supports.items()},
        )  # fmt: skip
        name, body = next(iter(quiet.objects.items()))
        others = {n: replace(o, offsets={}) for n, o in quiet.objects.items()}
        # Sensors that all ride on the tool see the tool's offset, not the object's: the change function a
        # Case 2 correction learns with them is the signal over the tool's offset from the centred pose.
        on_tool = all(_on_tool(quiet.sensors.get(n)) for n, _ in terms)

        def signal(offset: float) -> float | None:
            placed = body if on_tool else replace(body, offsets={key: Distribution("normal", offset * sign, 0.0)})
            twin = SimBackend(replace(quiet, objects={**others, name: placed}), seed=self.seed, units=self.units)
            twin.reset(1)
            # a tool-mounted sensor looks from the mapping's POSITION, or from the tool at the offset
            twin._put_tool(tool.moved(frame, kind, axis, offset) if on_tool else tool)  # it holds nothing
            try:
                return sum(c * twin.read(n) for n, c in terms)
            except BackendError:
                return None

        reference = signal(0.0)
        if reference is None:
            return []
        low, high = span
        curve = []
        for i in range(points):
            x = low + (high - low) * i / (points - 1)
            s = signal(x)
            if s is not None:
                curve.append((x, s - reference))
        return curve

    # ---- the robot
    def pose(self) -> Pose:
        return self._pose

    def move(self, target: Pose, kind: str) -> None:
        workspace = self.cell.workspace
        if not workspace.holds(target):  # every motion asks: refuse only says why
            workspace.refuse(target, kind, "the robot has stopped")
        why = self._collision(target)
        if why:
            raise BackendError(f"{kind} motion refused: {why}; the robot has stopped")
        rotation = abc_rotation(target.a, target.b, target.c)  # target.rotation(), without its call
        self._clock += self._duration(target, rotation) + self.cell.motion.settle
        self._put_tool(target, rotation)

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        """A guarded motion: the tool travels the straight path to ``target`` (LIN and PTP alike: no joint
        space here), and ``until`` is checked before it starts and at every sensor reading it takes, each
        taken with the tool where it is at that instant; a condition that reads no sensor is checked every
        shortest update period. The tool stops where the condition first held: within one update period's
        travel of where it became true. A path that would drive the tool into an object before then stops
        there with an error."""
        self.cell.workspace.refuse(target, kind, "the robot has stopped")
        start, started = self._pose, self._clock
        duration = self._duration(target, target.rotation())
        step = min((s.update_period[0] for s in self.cell.sensors.values()), default=0.01)
        self._path = (start, target, started, duration)
        try:
            while True:
                before = self._clock
                if until():
                    met = True
                    break
                if self._clock == before:  # the condition read no sensor: the clock moves on by itself
                    self._clock += step
                    self._follow_path()
                if self._path_share() >= 1.0:
                    met = False
                    break
                why = self._collision(self._pose)
                if why:
                    raise BackendError(f"guarded {kind} motion stopped: {why} before UNTIL held")
        finally:
            self._path = None
        self._clock += self.cell.motion.settle
        return met

    def _duration(self, target: Pose, rotation: Matrix) -> float:
        """Seconds of travel from the tool's pose to ``target`` (whose rotation is ``rotation``): the length over
        the speed or the turn over the rotation speed, the longer.

        Most motions keep the orientation: a pose's rotation is then the same cached matrix at both ends, and
        its angle (a rounding's worth, not always 0) is kept from the last such motion. The tool's rotation
        is the one :meth:`_put_tool` was given with its pose."""
        motion, start = self.cell.motion, self._pose
        placed, turn = self._turned
        if placed is not start:
            turn = start.rotation()
        if turn is rotation and self._kept[0] is turn:
            angle = self._kept[1]
        else:
            angle = world.angle_between(turn, rotation)
            if turn is rotation:
                self._kept = (turn, angle)
        # start.distance_to(target): math.dist is math.hypot of the differences (one C routine: the same bits)
        length = math.hypot(start.x - target.x, start.y - target.y, start.z - target.z)
        travel, turning = length / motion.speed, angle / motion.rotation_speed
        return turning if turning > travel else travel  # max(travel, turning): the same pick, without a call

    def _put_tool(self, pose: Pose, rotation: Matrix | None = None) -> None:
        """The tool at ``pose`` (whose rotation is ``rotation``, if the caller has it), and what it holds with it."""
        self._pose = pose
        r = pose.rotation() if rotation is None else rotation
        self._turned = (pose, r)
        for body in self._bodies.values():
            if body.held is not None:
                world.carry(body, pose, r)
        self._moved += 1

    def _path_share(self) -> float:
        """How far along the guarded motion's path the clock is (0 … 1)."""
        assert self._path is not None
        _, _, started, duration = self._path
        return 1.0 if duration <= 0 else min(1.0, (self._clock - started) / duration)

    def _follow_path(self) -> None:
        """During a guarded motion, the tool where the path has it at the clock's time (angles the short way)."""
        if self._path is not None:
            start, target, _, _ = self._path
            share = self._path_share()
            self._put_tool(target if share >= 1.0 else start + (target - start).scaled(share))

    def _collision(self, target: Pose) -> str | None:
        """Why the tool, or what it holds, would be more than 5 mm deep in a free solid at ``target``."""
        tool = (target.x, target.y, target.z)
        free = 0  # the free solids counted, not listed (every motion asks; the rest only for a held body)
        for body in self._all:
            if body.held is None:
                free += 1
                depth = -world.clearance(body, tool)
                if depth > world.COLLISION_MM:
                    return f"the tool would drive {depth:.0f} mm into the {body.spec.name}"
        if not free or free == len(self._all):  # nothing to meet, or nothing held
            return None
        probes = []
        for held in self._bodies.values():
            if held.held is not None:
                moved = replace(held)
                world.carry(moved, target)
                probes.append((f"the {held.spec.name} it holds", world.held_points(moved)))
        for body in self._all:
            if body.held is not None:
                continue
            for who, points in probes:
                depth = max((d for _, d, _ in world.contacts(body, points)), default=0.0)
                if depth > world.COLLISION_MM:
                    return f"{who} would drive {depth:.0f} mm into the {body.spec.name}"
        return None

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        spec = self.cell.actions.get(action)
        if spec is None:
            raise BackendError(f"no action named '{action}'")
        self._clock += spec.duration
        if spec.does == "release":
            for held in self._bodies.values():
                held.release()
            return None
        first, self._gripped = not self._gripped, True
        if first and spec.first_grasp_fails and self._rng(_GRASP, 0, self._execution).random() < spec.first_grasp_fails:
            raise BackendError(f"{action}: the grasp failed: the cup did not seal (the cell's first_grasp_fails)")
        body, why = self._graspable()
        if body is None:
            raise BackendError(f"{action}: the grasp failed: {why}")
        body.grasp(self._pose)
        return None

    def _graspable(self) -> tuple[world.Body | None, str]:
        why = "no object under the gripper"
        for body in self._bodies.values():
            if not isinstance(body.spec, WorldObject):
                continue
            local = world.in_body_frame(body, (self._pose.x, self._pose.y, self._pose.z))
            across, along = body.spec.grasp_tolerance
            gap = local[2]
            if not world.over_top(body.shape, local):
                continue
            name = body.spec.name
            if world.over_cavity(body.shape, local):
                why = f"the cup is over the {name}'s cavity: nothing to hold on to"
            elif gap > world.CONTACT_MM:
                why = f"the cup is {gap:.1f} mm above the {name}"
            elif abs(local[0]) > across:
                why = f"the cup is {abs(local[0]):.1f} mm across the {name}'s centreline (tolerance {across:g})"
            elif abs(local[1]) > along:
                why = f"the cup is {abs(local[1]):.1f} mm along the {name} (tolerance {along:g})"
            else:
                return body, ""
        return None, why

    # ---- sensors
    def read(self, sensor: str) -> float:
        try:
            reader = self._readers[sensor]
        except KeyError:
            reader = self._reader(sensor, self._live)
        return reader()

    def reader(self, sensor: str) -> Callable[[], float]:
        """``read(sensor)`` as one call (:class:`~rplang.backends.base.HandsReaders`): the sensor's reader on the
        executions' noise stream, the same function all run long (its stream and clock are restarted for every
        execution, not replaced), which inside :meth:`presented` reads as ``read`` does there; an unknown
        sensor's ``read``, which faults at the reading. A subclass that overrides ``read`` is read through it:
        its reader would skip the override."""
        if sensor not in self.cell.sensors or type(self).read is not SimBackend.read:
            return partial(self.read, sensor)
        noise = self._channels[_NOISE]
        made = noise.readers.get(sensor)
        return made if made is not None else self._reader(sensor, noise)

    def _reader(self, sensor: str, channels: _Channels) -> Callable[[], float]:
        """The sensor's reading on ``channels`` (its stream and clock bound: the noise streams change inside
        :meth:`presented`), made at its first reading there, or when handed out (:meth:`reader`, on the noise
        channel)."""
        spec = self.cell.sensors.get(sensor)
        if spec is None:
            raise BackendError(f"no sensor named '{sensor}'")
        if isinstance(spec, ForceSensor):
            reader = self._force_reader(spec, channels)
        else:
            reader = self._distance_reader(spec, channels)
        channels.readers[sensor] = reader
        return reader

    def _force_reader(self, spec: ForceSensor, channels: _Channels) -> Callable[[], float]:
        """A force sensor's reading: at its next update, the noise-free reading plus noise. Called while other
        channels are live (a reader handed out, inside :meth:`presented`), it reads as :meth:`read` does."""
        name, clock, stream, noise = spec.name, channels.clocks[spec.name], channels.stream, spec.noise
        normals, readers = stream.normals, channels.readers

        def read() -> float:
            if self._readers is not readers:
                return self.read(name)
            self._clock = clock.wait(self._clock)
            if self._path is not None:
                self._follow_path()
            z = normals.pop() if normals else stream.normal()
            return sensing.force_reading(spec, self._pose, self._all) + noise * z

        return read

    def _distance_reader(self, spec: DistanceSensor, channels: _Channels) -> Callable[[], float]:
        """A distance sensor's reading, its constants bound once (every reading of the floor runs it): at its
        next update (:meth:`_Clocked.wait`), the trace kept from the last reading or a new one
        (:func:`sensing.distance`), the unit's gain and offset (drifting while the sensor warms up), noise, a rare
        spike, and the ADC. The stream's lists are popped here directly: the same draws in the same order as its
        methods.

        A trace is kept with the scene's version (``_moved``) and, without drift, with the unit's signal at
        it (``gain * clean + offset``: the sum's first terms, the same bits). Called while other channels are
        live (a reader handed out, inside :meth:`presented`), it reads as :meth:`read` does."""
        name, clock, stream = spec.name, channels.clocks[spec.name], channels.stream
        normals, uniforms, readers = stream.normals, stream.uniforms, channels.readers
        unit_gain, unit_offset = (self._units if self._units is not None else self._draw_units())[name]
        noise, rate, drift, (low_v, high_v) = spec.noise, spec.spike_rate, spec.drift, spec.spike_size
        reference, top = spec.adc_reference, 2**spec.adc_bits - 1
        below_top = top - 0.5  # counts below it round to top - 1 at most (24 bits at most: far below 2**51)
        mean, spread = clock.mean, clock.spread  # a period as _Clocked draws it
        (low, high), volts_at = spec.characteristic.valid, curve(spec.characteristic)
        fixed, mount, direction = spec.beam is None and spec.frame == "world", spec.mount, spec.direction
        ray_hit = world.ray_hit
        version, distance, clean, signal = -1, None, None, 0.0

        def read() -> float:
            nonlocal version, distance, clean, signal
            if self._readers is not readers:
                return self.read(name)
            at, now = clock.next, self._clock
            if at is None:  # the execution's first reading: every sensor's first update drawn at once
                at = clock.wait(now)
            else:  # _Clocked.wait written out (two calls a reading after a motion): the same draws, the same
                # float operations
                if at <= now:  # a phase after a pause: as the first update's, from now (_Clocked._phased)
                    u = uniforms.pop() if uniforms else stream.uniform()
                    period = mean + spread * (2.0 * u - 1.0)
                    at = now + period * (uniforms.pop() if uniforms else stream.uniform())
                u = uniforms.pop() if uniforms else stream.uniform()  # the update after it, a period later
                clock.next = at + (mean + spread * (2.0 * u - 1.0))
            self._clock = at
            if self._path is not None:
                self._follow_path()
            if version != self._moved:  # sensing.distance, its cases chosen once
                if fixed:  # the paper's sensors: one ray fixed in the world (sensing.first_hit written out)
                    distance = None
                    for body in self._all:
                        t = ray_hit(body, mount, direction)
                        if t is not None and (distance is None or t < distance):
                            distance = t
                else:
                    distance = sensing.distance(spec, self._pose, self._all)
                version = self._moved
                clean = None
                if distance is not None and low <= distance <= high:
                    clean = volts_at(distance)
                    signal = unit_gain * clean + unit_offset
            if clean is None:
                raise self._out_of_range(spec, distance)
            if drift is None:
                volts = signal + noise * (normals.pop() if normals else stream.normal())
            else:  # warming up since the run started
                share = drift.share(self._clock)
                gain = unit_gain * (1.0 + drift.gain * share)
                volts = gain * clean + (unit_offset + drift.offset * share) + noise * stream.normal()
            if rate and (uniforms.pop() if uniforms else stream.uniform()) < rate:
                size = low_v + (high_v - low_v) * stream.uniform()
                volts += size if stream.uniform() < 0.5 else -size
            counts: float = volts / reference * top
            if 0.5 < counts < below_top:  # round(counts) is 1 … top - 1, a measurement: the nearest whole
                return (counts + _ROUNDING) - _ROUNDING  # number, ties to even, as round() gives it, as a float
            level = round(counts)
            if not 0 < level < top:  # clipped: the signal is somewhere beyond the rail, its value unknown
                rail = 0 if level <= 0 else top
                raise BackendError(
                    f"{name}: a fault: the reading is at the ADC's rail ({rail} counts): saturated, not a measurement"
                )
            return float(level)

        return read

    def _out_of_range(self, spec: DistanceSensor, distance: float | None) -> BackendError:
        """The fault of a sensor that sees nothing, or something outside its valid range."""
        low, high = spec.characteristic.valid
        if distance is None:
            return BackendError(f"{spec.name}: a fault: no object in view within {high / 10:g} cm{self._look(spec)}")
        return BackendError(
            f"{spec.name}: a fault: the object is {distance / 10:.1f} cm away, outside the sensor's valid range "
            f"{low / 10:g}-{high / 10:g} cm{self._look(spec)}"
        )

    def _look(self, spec: DistanceSensor) -> str:
        """Where a sensor's fault sends the user: the picture of its rays in the cell, and the line that aims it."""
        look = self._looks.get(spec.name)
        if look is None:  # a program that catches its faults meets them often: the file is read for the first
            aimed = key_span(self.cell.file, f"sensors.{spec.name}", "direction")
            line = f"; its direction is set at {aimed}" if aimed is not None else ""
            look = self._looks[spec.name] = f" (see `rp view {self.cell.file}` for where {spec.name} looks{line})"
        return look

    def measure_reference(self, sensors: Sequence[str], samples: int, position: Pose | None = None) -> dict[str, float]:
        """Present the objects at their nominal poses (:meth:`nominal`), average ``samples`` readings per
        sensor, put things back.

        The robot stays where it is. The readings take their time on the cell's clock, as on a real cell,
        but draw on a noise stream of their own: the execution they happen in meets the same noise as
        without them.
        """
        with self.presented(position):
            return {name: sum(self.read(name) for _ in range(samples)) / samples for name in sensors}

    @contextlib.contextmanager
    def presented(self, position: Pose | None = None) -> Iterator[None]:
        """The reference's presentation: :meth:`nominal`, read on a noise stream of its own (what
        :meth:`measure_reference` reads in; a driver over the simulator, such as the UR fake controller,
        presents the reference with it too, so that both make the same decisions). The clock runs on."""
        saved = self._live
        with self.nominal(position):
            self._streams(_REFERENCE, keep=saved)
            try:
                yield
            finally:
                self._live, self._readers = saved, saved.readers

    @contextlib.contextmanager
    def nominal(self, position: Pose | None = None) -> Iterator[None]:
        """Inside the block the objects and supports lie at their nominal poses (the reference); then as
        they were. An object the gripper holds stays in it, presented as if it had been grasped at its
        nominal place with the tool at ``position`` (a mapping's POSITION; default: where the tool is), then
        carried to the tool's pose now: in the gripper, not on the belt, so a sensor that sees it only there
        can measure s_ref."""
        saved = self._bodies, self._supports
        held = {name for name, body in self._bodies.items() if body.held is not None}
        bodies, supports = self._placer.place(None)
        for name in held:
            body = bodies[name]
            body.grasp(position if position is not None else self._pose)
            world.carry(body, self._pose)
        self._set_world(bodies, supports)
        try:
            yield
        finally:
            self._set_world(*saved)

    # ---- the clock
    def wait(self, seconds: float) -> None:
        clock = self._clock + max(0.0, seconds)
        if not math.isfinite(clock):  # WAIT 1e308 twice: the clock would read infinity from now on
            raise BackendError(f"waiting {seconds:g} s would run the cell's clock past the range of numbers")
        self._clock = clock

    def time(self) -> float:
        return self._clock

    def resume_clock(self, seconds: float) -> bool:
        """Continue a stored calibration's clock: from now on the cell's clock reads on from ``seconds``.

        Setting the clock (rather than adding an offset to every reading of it) makes a run that continues a
        store add up its times exactly as one long run does, bit for bit. The clock never goes back.
        """
        self._clock = max(self._clock, seconds)
        return True

    def stop(self) -> None:
        self.stopped = True


def _on_tool(sensor: DistanceSensor | ForceSensor | None) -> bool:
    """Is ``sensor`` a distance sensor the tool carries?"""
    return isinstance(sensor, DistanceSensor) and sensor.frame == "tool"


def _default_cell() -> Path:
    from rplang.backends.sim.cell import default_cell_path

    return default_cell_path()
