"""The simulator's fast paths change no bit: readings equal a straightforward computation of what the docs say.

The simulator seeds its generators from blocks of executions (sim/seeding.py), traces a sensor's rays again only
when the scene has moved, carries a held part's rotation over when the tool's is unchanged, and writes its
geometry out by hand. Here the paper's cell is computed the plain way — ``numpy.random.default_rng`` per stream,
the rod placed from its draws, the ray met by the slab method, the GP2D12 curve, the unit's gain and offset,
noise, spikes and the ADC, every sensor's update schedule — and must give the backend's readings and clock to
the bit. A second test runs a cell with beams, tool-mounted rays and a part the gripper holds with every trace
made afresh, and compares.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rplang.backends.base import BackendError
from rplang.backends.sim import SimBackend, load_cell, parse_cell, sensing, world
from rplang.backends.sim.backend import _ROUNDING
from rplang.backends.sim.cell import Cell, DistanceSensor, ForceSensor
from rplang.backends.sim.model import Drift
from rplang.geometry import Matrix, Pose, abc_rotation, matmul, rotation_z

ROOT = Path(__file__).resolve().parents[1]
DOWN = {"a": 0.0, "b": 180.0, "c": 0.0}


class Reference:
    """The paper's cell, one execution, computed without any of the simulator's shortcuts."""

    def __init__(self, backend: SimBackend, execution: int) -> None:
        cell = backend.cell
        self.sensors = list(cell.sensors.values())
        placement = np.random.default_rng([backend.seed, 0, execution, 0])
        rod = cell.objects["rod"]
        dx = float(placement.uniform(rod.offsets["x"].a, rod.offsets["x"].b))  # the offsets in the file's order
        yaw = float(placement.uniform(rod.offsets["a"].a, rod.offsets["a"].b))
        self.rod_at = (rod.pose.x + dx, rod.pose.y, rod.pose.z)
        c, s = math.cos(math.radians(yaw)), math.sin(math.radians(yaw))
        self.rod_turn = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
        self.rod_size = rod.size
        self.units = {}
        for i, spec in enumerate(self.sensors):
            if isinstance(spec, DistanceSensor):
                u = np.random.default_rng([backend.units, 2, i]).uniform(-1.0, 1.0, 2)
                self.units[spec.name] = (1.0 + spec.gain_spread * float(u[0]), spec.offset_spread * float(u[1]))
        self.stream = np.random.default_rng([backend.seed, 1, execution])  # noise and update times, every sensor
        self.normals: list[float] = []
        self.uniforms: list[float] = []
        self.next: dict[str, float] | None = None
        self.start = backend.time()

    def normal(self) -> float:  # blocks of 64, drawn when first needed, used from the end
        if not self.normals:
            self.normals = self.stream.standard_normal(64).tolist()
        return self.normals.pop()

    def uniform(self) -> float:
        if not self.uniforms:
            self.uniforms = self.stream.random(64).tolist()
        return self.uniforms.pop()

    def period(self, spec: DistanceSensor | ForceSensor) -> float:
        mean, spread = spec.update_period
        return mean + spread * (2.0 * self.uniform() - 1.0)

    def read(self, name: str, now: float) -> tuple[float | str, float]:
        """The reading (or the fault's start) and the clock after it."""
        if self.next is None:  # every sensor's first update, in the cell's order, at the first reading
            self.next = {}
            for spec in self.sensors:
                self.next[spec.name] = self.start + self.period(spec) * self.uniform()
        spec = next(s for s in self.sensors if s.name == name)
        at = self.next[name]
        if at <= now:
            at = now + self.period(spec) * self.uniform()
        self.next[name] = at + self.period(spec)
        if not isinstance(spec, DistanceSensor):
            return spec.noise * self.normal() + 0.0, at  # the tool far from the rod: no contact
        distance = self.ray(spec.mount, spec.direction)
        low, high = spec.characteristic.valid
        if distance is None or not low <= distance <= high:
            return f"{name}: a fault", at
        gain, offset = self.units[name]
        if spec.drift is not None:  # warming up from the run's start: the share of the way at this reading
            share = 1.0 - math.exp(-max(0.0, at) / spec.drift.tau)
            gain, offset = gain * (1.0 + spec.drift.gain * share), offset + spec.drift.offset * share
        volts = gain * (29.04 / (distance / 10.0 + 2.19) + 0.0716) + offset + spec.noise * self.normal()
        if self.uniform() < spec.spike_rate:
            size = spec.spike_size[0] + (spec.spike_size[1] - spec.spike_size[0]) * self.uniform()
            volts += size if self.uniform() < 0.5 else -size
        return float(round(volts / spec.adc_reference * (2**spec.adc_bits - 1))), at

    def ray(self, origin: tuple[float, float, float], direction: tuple[float, float, float]) -> float | None:
        """Where the ray enters the rod."""
        return box_ray(self.rod_turn, self.rod_at, self.rod_size, origin, direction)


Vector = tuple[float, float, float]


def box_ray(r: Matrix, p: Vector, size: Vector, origin: Vector, direction: Vector) -> float | None:
    """Where a ray enters a box (top centre ``p``, turned by ``r``): in its frame (the turn undone), the slab
    method on its bounds."""
    v = [origin[k] - p[k] for k in range(3)]
    o = [r[0][i] * v[0] + r[1][i] * v[1] + r[2][i] * v[2] for i in range(3)]
    d = [r[0][i] * direction[0] + r[1][i] * direction[1] + r[2][i] * direction[2] for i in range(3)]
    w, length, h = size
    inside = slab(o, d, ((-w / 2, w / 2), (-length / 2, length / 2), (-h, 0.0)))
    return None if inside is None or inside[1] < 0 else max(inside[0], 0.0)


def slab(o: Sequence[float], d: Sequence[float], bounds: Sequence[tuple[float, float]]) -> tuple[float, float] | None:
    near, far = -math.inf, math.inf
    for i in range(3):
        low, high = bounds[i]
        if abs(d[i]) < 1e-12:
            if not low <= o[i] <= high:
                return None
            continue
        t0, t1 = sorted(((low - o[i]) / d[i], (high - o[i]) / d[i]))
        near, far = max(near, t0), min(far, t1)
        if near > far:
            return None
    return near, far


def reading(backend: SimBackend, name: str) -> float | str:
    try:
        return backend.read(name)
    except BackendError as error:
        return str(error).split(":")[0] + ": a fault"


def drifting() -> Cell:
    """The paper's cell with sensors that warm up (a gain and an offset drifting over 30 s)."""
    cell = load_cell(ROOT / "programs" / "pickup_rod.cell.toml")
    warm = Drift(offset=0.08, gain=0.03, tau=30.0)
    sensors = {n: replace(s, drift=warm) if isinstance(s, DistanceSensor) else s for n, s in cell.sensors.items()}
    return replace(cell, sensors=sensors)


@pytest.mark.parametrize("execution", [1, 2, 1023, 1024, 70_001])
@pytest.mark.parametrize("seed", [1, 2**40 + 3])
@pytest.mark.parametrize("drift", [False, True])
def test_the_paper_cell_reads_what_a_plain_computation_gives(seed: int, execution: int, drift: bool) -> None:
    backend = SimBackend(drifting() if drift else None, seed=seed)
    backend.wait(3.0)  # a clock that does not start at zero
    backend.reset(execution)
    ref = Reference(backend, execution)
    script = ["Sensor1"] * 8 + ["Sensor2", "ForceZ", "move", "Sensor1", "Sensor2", "wait", "Sensor1"] * 3
    readings = []
    for step in script:
        if step == "move":  # the tool moves (the sensors are fixed in the world: the same rod)
            backend.move(Pose(400, 200, 500, **DOWN), "LIN")
        elif step == "wait":  # longer than an update period: the next update is drawn afresh
            backend.wait(0.5)
        else:
            expected, at = ref.read(step, backend.time())
            readings.append(reading(backend, step))
            assert readings[-1] == expected, step
            assert backend.time() == at, step
            spec = backend.cell.sensors[step]
            if isinstance(spec, DistanceSensor):  # the distance itself, not only its counts
                assert sensing.distance(spec, backend._pose, backend._all) == ref.ray(spec.mount, spec.direction)
    assert len({r for r in readings if isinstance(r, float)}) > 5


class Traced(SimBackend):
    """The simulator with every distance traced afresh at every reading."""

    def read(self, sensor: str) -> float:
        self._moved += 1  # a new version of the scene: nothing kept
        return super().read(sensor)


def script(backend: SimBackend, rnd: random.Random, read: Callable[[str], float] | None = None) -> list[object]:
    """Executions of random motions, readings (through ``read``, else the backend's), grips and releases on the
    workbench, every answer kept."""
    read = read if read is not None else backend.read
    out: list[object] = []
    sensors, actions = list(backend.cell.sensors), list(backend.cell.actions)
    targets = [Pose(0, 300, 80, **DOWN), Pose(15, 0, 138, **DOWN), Pose(-10, 0, 300, **DOWN), Pose(0, 300, 77, **DOWN)]
    for execution in range(1, 12):
        backend.reset(execution)
        for _ in range(40):
            roll = rnd.random()
            try:
                if roll < 0.3:
                    jog = Pose(rnd.uniform(-20, 20), rnd.uniform(-20, 20), rnd.uniform(-5, 30), rnd.uniform(-5, 5))
                    backend.move(rnd.choice(targets) + jog, "LIN")
                    out.append(backend.pose())
                elif roll < 0.85:
                    out.append(read(rnd.choice(sensors)))
                elif roll < 0.95:
                    out.append(backend.act(rnd.choice(actions), []))
                else:
                    out.append(backend.measure_reference(["Laser", "Spot"], 2))
            except BackendError as error:
                out.append(str(error))
            out.append(backend.time())
    return out


def test_a_trace_kept_between_motions_reads_as_one_made_afresh() -> None:
    cell = load_cell(ROOT / "tests" / "cells" / "workbench.cell.toml")
    kept, fresh = script(SimBackend(cell, seed=5), random.Random(3)), script(Traced(cell, seed=5), random.Random(3))
    assert kept == fresh
    assert sum(isinstance(x, float) for x in kept) > 300  # readings and clocks, not only faults
    assert any("grasp" not in str(x) and "fault" in str(x) for x in kept)  # faults are compared too


def test_readers_handed_out_once_read_as_read_does() -> None:
    """A sensor's reader asked for once, before any execution (what the binding and the interpreter hold all run
    long), reads what ``read`` reads at every call: across executions, motions, faults and reference
    measurements; an unknown sensor's faults at the reading, as ``read``'s."""
    cell = load_cell(ROOT / "tests" / "cells" / "workbench.cell.toml")
    handed = SimBackend(cell, seed=5)
    readers = {name: handed.reader(name) for name in cell.sensors}
    assert all(handed.reader(name) is readers[name] for name in cell.sensors)  # one function a sensor
    plain = script(SimBackend(cell, seed=5), random.Random(3))
    assert script(handed, random.Random(3), lambda name: readers[name]()) == plain
    assert any("grasp" not in str(x) and "fault" in str(x) for x in plain)  # faults are compared too
    unknown = handed.reader("Nope")  # no fault yet: at the reading, as read's
    for read in (unknown, lambda: handed.read("Nope")):
        with pytest.raises(BackendError, match="no sensor named 'Nope'"):
            read()


def test_a_reader_handed_out_reads_the_reference_stream_inside_presented() -> None:
    """Inside :meth:`SimBackend.presented` (the reference's noise stream, which the UR fake controller reads in)
    a reader handed out before reads what ``read`` reads there, and the execution's stream after it is untouched."""
    twins = SimBackend(seed=3), SimBackend(seed=3)
    readers = {name: twins[1].reader(name) for name in ("Sensor1", "Sensor2", "ForceZ")}
    answers: list[list[float]] = [[], []]
    for backend, out, read in zip(twins, answers, (twins[0].read, lambda name: readers[name]()), strict=True):
        backend.reset(2)
        out.append(read("Sensor1"))
        with backend.presented():
            out.extend(read(name) for name in ("Sensor1", "Sensor2", "ForceZ", "Sensor1"))
        out.extend(read(name) for name in ("Sensor1", "ForceZ", "Sensor2"))
        out.append(backend.time())
    assert answers[0] == answers[1]
    assert len(set(answers[0])) > 4


coordinate = st.floats(-600.0, 600.0, allow_nan=False)
#: Directions along an axis, or nearly, take the slab method's other branch: drawn often.
component = st.one_of(st.sampled_from([0.0, 1.0, -1.0, 1e-13, -1e-13]), st.floats(-1.0, 1.0, allow_nan=False))
angle = st.one_of(st.sampled_from([0.0, 90.0, 180.0]), st.floats(-180.0, 180.0, allow_nan=False))


@settings(max_examples=400, deadline=None)
@given(st.tuples(angle, angle, angle), st.tuples(coordinate, coordinate, coordinate),
       st.tuples(coordinate, coordinate, coordinate), st.tuples(component, component, component))  # fmt: skip
def test_a_plain_box_ray_is_the_slab_method_written_plainly(
    turn: Vector, at: Vector, origin: Vector, direction: Vector
) -> None:
    """The rod's fast ray (written out) and the general one (shape, cavity) give a plain computation's bits."""
    cell = load_cell(ROOT / "programs" / "pickup_rod.cell.toml")
    rod = cell.objects["rod"]
    body = world.Body(rod, at, abc_rotation(*turn), 0.0)
    assert body.plain
    expected = box_ray(body.rotation, at, rod.size, origin, direction)
    assert world.ray_hit(body, origin, direction) == expected
    assert world._solid_ray(body, origin, direction) == expected


bound = st.one_of(st.just(math.inf), st.just(-math.inf), coordinate)


@settings(max_examples=400, deadline=None)
@given(st.tuples(coordinate, coordinate, coordinate), st.tuples(component, component, component),
       st.tuples(coordinate, coordinate).map(sorted), st.tuples(coordinate, coordinate).map(sorted),
       st.floats(0.0, 600.0))  # fmt: skip
def test_the_slab_method_written_out_is_the_loop(
    o: Vector, d: Vector, xs: list[float], ys: list[float], depth: float
) -> None:
    """Also with a cavity's open top (an infinite bound)."""
    for top in (0.0, math.inf):
        bounds = ((xs[0], xs[1]), (ys[0], ys[1]), (-depth, top))
        assert world.slab(o, d, bounds) == slab(o, d, bounds)


@settings(max_examples=1000, deadline=None)
@given(st.one_of(st.floats(0.5, 2.0**24, exclude_min=True), st.integers(1, 2**24).map(lambda k: k - 0.5)))
def test_an_adc_level_rounds_as_round_does(counts: float) -> None:
    """The reader's two additions are round()'s answer (ties to even) for any level an ADC of 24 bits reads."""
    assert (counts + _ROUNDING) - _ROUNDING == float(round(counts))


def plain_placement(cell: Cell, rng: np.random.Generator | None) -> dict[str, tuple[Any, ...]]:
    """Every solid as its offsets place it, the plain way: supports first, then objects, each offset drawn in
    its own order; a yaw alone through the yaw's matrix, else R = Rz(a) Ry(b) Rx(c); on a support, in its frame."""
    placed: dict[str, tuple[Any, ...]] = {}
    for name, spec in [*cell.supports.items(), *cell.objects.items()]:
        drawn = {k: 0.0 for k in "xyzabc"}
        for k, d in spec.offsets.items():
            if rng is not None:
                drawn[k] = float(rng.uniform(d.a, d.b) if d.kind == "uniform" else rng.normal(d.a, d.b))
        p = spec.pose
        a, b, c = p.a + drawn["a"], p.b + drawn["b"], p.c + drawn["c"]
        turn = rotation_z(a) if b == 0.0 and c == 0.0 else abc_rotation(a, b, c)
        nominal_turn = rotation_z(p.a) if p.b == 0.0 and p.c == 0.0 else abc_rotation(p.a, p.b, p.c)
        at, nominal = (p.x + drawn["x"], p.y + drawn["y"], p.z + drawn["z"]), (p.x, p.y, p.z)
        tilted = p.b != 0.0 or p.c != 0.0 or "b" in spec.offsets or "c" in spec.offsets
        yaw, nominal_yaw = drawn["a"], p.a
        on = getattr(spec, "on", None)
        if on is not None:
            s_at, s_turn, s_yaw, s_nominal, s_tilted, s_nominal_turn, s_nominal_yaw = placed[on]
            at = world.add(s_at, world.apply(s_turn, at))
            turn = matmul(s_turn, turn)
            nominal = world.add(s_nominal, world.apply(s_nominal_turn, nominal))
            nominal_turn = matmul(s_nominal_turn, nominal_turn)
            yaw, nominal_yaw = yaw + s_yaw, nominal_yaw + s_nominal_yaw
            tilted = tilted or bool(s_tilted)
        placed[name] = (at, turn, yaw, nominal, tilted, nominal_turn, nominal_yaw)
    return placed


@pytest.mark.parametrize(
    "edit",
    [
        None,
        ("offsets.z = { normal = [0, 0] }", "offsets.z = { normal = [0, 3] }\noffsets.b = { uniform = [-4, 4] }"),
        (
            'pose = { x = 0, y = 0 }\non = "lift"',
            'pose = { x = 0, y = 0, c = 7 }\non = "lift"\noffsets.a = { uniform = [-9, 9] }',
        ),
    ],
)
@pytest.mark.parametrize("execution", [1, 1024, 70_001])
def test_a_placement_is_the_plain_computation(edit: tuple[str, str] | None, execution: int) -> None:
    """The placer's constants worked out once and the paper's doubles (:class:`seeding.Doubles`) place every
    solid where the plain computation does, to the bit: the workbench's supports (a lift turned about y, a
    crate tilted on it), normal offsets, the paper's rod."""
    paper = SimBackend(seed=5)
    text = (ROOT / "tests" / "cells" / "workbench.cell.toml").read_text(encoding="utf-8")
    bench = SimBackend(parse_cell(text if edit is None else text.replace(*edit), "bench.cell.toml"), seed=5)
    for backend in (paper, bench):
        backend.reset(execution)
        for drawn, rng in ((backend.placed(execution), np.random.default_rng([5, 0, execution, 0])),
                           (backend.placed(None), None)):  # fmt: skip
            expected = plain_placement(backend.cell, rng)
            bodies = {**drawn[1], **drawn[0]}
            assert set(bodies) == set(expected)
            for name, body in bodies.items():
                got = (body.position, body.rotation, body.yaw, body.nominal, body.tilted)
                assert (*got, body.nominal_rotation, body.nominal_yaw) == expected[name], name
        objects, supports = backend.placed(execution)  # re-placed by reset: each body whole, supports too
        assert {n: vars(b) for n, b in backend._bodies.items()} == {n: vars(b) for n, b in objects.items()}
        assert {n: vars(b) for n, b in backend._supports.items()} == {n: vars(b) for n, b in supports.items()}


def test_a_reset_places_the_bodies_again_as_new_ones_and_lets_go_of_a_held_one() -> None:
    """Reset places the bodies it placed before anew: as a fresh backend places them, held or not before."""
    backend = SimBackend(seed=9)
    backend.reset(4)
    rod = backend._bodies["rod"]
    backend.move(Pose(rod.position[0], 0, 150, **DOWN), "LIN")
    backend.act("vacuumOn", [])
    backend.move(Pose(rod.position[0], 0, 200, a=5.0, b=180.0, c=0.0), "LIN")
    assert rod.held is not None and rod.turns
    backend.reset(5)
    fresh = SimBackend(seed=9)
    fresh.reset(5)
    assert backend._bodies["rod"] is rod and rod.held is None and rod.turned_by is None and not rod.turns
    assert vars(rod) == vars(fresh._bodies["rod"])
    assert backend.read("Sensor1") == fresh.read("Sensor1")
