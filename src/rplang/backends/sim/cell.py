"""Cell files: a simulated robot cell described in TOML, validated key by key.

A cell file holds the workspace limits, motion speeds, the robot's home and
taught poses, the sensors (distance sensors as rays or beams, fixed in the
world or on the tool, with a characteristic curve, an ADC, noise, spikes, an
update period and unit-to-unit spread; force/torque axes), the actions (a
vacuum gripper), the supports and the objects (boxes, cylinders, pockets)
with the random offset of each degree of freedom. The paper's cell is
``programs/pickup_rod.cell.toml``, shipped in the wheel as the default.

Units: mm, degrees, seconds, volts, newtons — every key's unit, and whether
it is required, is in docs/cell.md (tests/test_docs.py holds the table to
this loader) and in the default cell beside the value.

Every mistake is one :class:`~rplang.errors.ConfigError` (exit 65) naming
the file, the key path and what was expected, at the place the file (or the
file it is based on) writes it — :class:`~rplang.backends.tomlfile.Reader`
finds it (:mod:`rplang.backends.tomlplaces`), only when a message is made::

    programs/pickup_rod.cell.toml:53:9: error: sensors.Sensor2.noise: expected a number in volts, got "high"

Unknown keys are errors, not ignored: a misspelt key would otherwise
silently fall back to a default.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Collection, Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

from rplang.backends.sim.characteristics import GP2D12_VALID_MM
from rplang.backends.sim.model import (
    Action,
    Beam,
    Cavity,
    Cell,
    Characteristic,
    DistanceSensor,
    Distribution,
    Drift,
    ForceSensor,
    Motion,
    Shape,
    Support,
    WorldObject,
)
from rplang.backends.sim.sight import check_sight
from rplang.backends.tomlfile import (
    WORKSPACE_EXAMPLE,
    Interval,
    Reader,
    Vector,
    Workspace,
    parse_toml,
    read_text,
    read_workspace,
)
from rplang.errors import named_file
from rplang.geometry import Pose
from rplang.resources import data_path

CHARACTERISTICS = ("gp2d12", "linear", "table")
DISTRIBUTIONS = ("uniform", "normal")
GRIPPER_ACTIONS = ("grip", "release")
SHAPES = ("box", "cylinder")
FRAMES = ("world", "tool")
BEAM_READINGS = ("nearest", "mean")
#: A force/torque sensor's axes in the tool frame: forces in N, torques in N·m.
FORCE_AXES = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")
#: Offsets an object or a support may draw per execution: every degree of freedom.
DEGREES_OF_FREEDOM = ("x", "y", "z", "a", "b", "c")

#: The GP2D12's beam (``beam = "gp2d12"``): its data sheet gives no opening angle, only the emitter's lens
#: (R3.75 in the outline drawing: 7.5 mm across). A beam no wider than that lens at the far end of the
#: range (80 cm) opens 2·atan(3.75 / 800) = 0.54°: a narrow beam, sampled by 7 rays. An assumption drawn
#: from the drawing, not a measured figure.
GP2D12_BEAM_DEG = 2.0 * math.degrees(math.atan(3.75 / 800.0))
GP2D12_BEAM_RAYS = 7


__all__ = [
    "Action",
    "Beam",
    "Cavity",
    "Cell",
    "Characteristic",
    "DistanceSensor",
    "Distribution",
    "Drift",
    "ForceSensor",
    "Motion",
    "Shape",
    "Support",
    "Workspace",
    "WorldObject",
    "default_cell_path",
    "load_cell",
    "parse_cell",
]


def default_cell_path() -> Path:
    """The paper's cell, as packaged (or in the checkout for an editable install)."""
    return data_path("cells/paper.cell.toml", "programs/pickup_rod.cell.toml")


# ---- reading ------------------------------------------------------------------------------


def load_cell(path: str | Path) -> Cell:
    """Read and validate a cell file (and the cell it is based on, if any)."""
    return cell_from_data(read_cell_data(path), str(path))


def read_cell_data(path: str | Path) -> dict[str, Any]:
    """A cell file's TOML tables, its ``cell.base`` merged in, not yet validated (a sweep sets keys in them)."""
    return _read_toml(named_file(path, "cell file"), [])


def cell_from_data(data: dict[str, Any], file: str, unplaced: Collection[str] = ()) -> Cell:
    """Validate cell tables as :func:`read_cell_data` returns them; ``file`` names them in messages, and a
    message points at the line of ``file`` (or of its base) that sets the key, but for keys under the paths
    ``unplaced`` (what a sweep wrote in: the file does not hold that value)."""
    return _validate(Reader(file, unplaced=unplaced), data)


def parse_cell(text: str, file: str = "<cell>") -> Cell:
    """Validate cell-file text (a ``cell.base`` is read relative to the current directory)."""
    return _validate(Reader(file, text), _with_base(parse_toml(text, file), Path(file), []))


def _read_toml(path: Path, seen: list[Path]) -> dict[str, Any]:
    return _with_base(parse_toml(read_text(path, "cell file"), str(path)), path, seen)


def _with_base(data: dict[str, Any], path: Path, seen: list[Path]) -> dict[str, Any]:
    """``cell.base = "other.cell.toml"``: that cell, with this file's tables merged over it."""
    meta = data.get("cell")
    if not isinstance(meta, dict) or "base" not in meta:
        return data
    base = meta.pop("base")
    if not isinstance(base, str):
        raise Reader(str(path)).fail("cell.base", "the path of a cell file", base)
    base_path = (path.parent / base).resolve()
    if base_path in seen or base_path == path.resolve():
        raise Reader(str(path)).error("cell.base", f"'{base}' is based on itself")
    if base_path.is_dir():
        raise Reader(str(path)).error("cell.base", f"'{base}' is a directory, not a cell file (looked for {base_path})")
    if not base_path.is_file():
        raise Reader(str(path)).error("cell.base", f"no such cell file '{base}' (looked for {base_path})")
    return _merge(_read_toml(base_path, [*seen, path.resolve()]), data)


#: Tables that describe one thing whole: an override replaces them rather than merging key by key.
_WHOLE = ("cavity", "beam")


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base)
    if "shape" in over:  # a new shape: the base's size keys belong to the old one
        merged = {k: v for k, v in merged.items() if k not in _SHAPE_KEYS}
    for key, value in over.items():
        # Tables merge key by key, except a choice ({uniform = ...}, {table = ...}) or a whole thing (a cavity,
        # a beam), which replaces.
        choice = isinstance(value, dict) and any(k in value for k in (*DISTRIBUTIONS, *CHARACTERISTICS))
        nested = isinstance(value, dict) and isinstance(merged.get(key), dict) and not choice and key not in _WHOLE
        merged[key] = _merge(merged[key], value) if nested else value
    return merged


#: What a message about a missing top-level table shows to add (the paper's cell, shortened: docs/cell.md).
EXAMPLES = {
    "workspace": WORKSPACE_EXAMPLE,
    "motion": "speed = 250            # mm/s\nrotation_speed = 60    # degrees/s",
    "robot": "home = { x = 400, y = 0, z = 600, a = 0, b = 180, c = 0 }   # mm, degrees",
    "sensors": (
        '[sensors.Sensor1]\nkind = "distance"\ncharacteristic = "gp2d12"\nmount = [220, 0, 140]   # mm\n'
        "direction = [1, 0, 0]\nnoise = 0.010          # V\nupdate_period = [38.3, 9.6]   # ms"
    ),
    "objects": (
        "[objects.rod]\nsize = [40, 1000, 40]   # mm\npose = { x = 600, y = 0, z = 150 }\n"
        "grasp_tolerance = [20, 100]   # mm"
    ),
}


def _validate(r: Reader, data: dict[str, Any]) -> Cell:
    file = r.file
    top = r.table(
        data,
        "",
        ("workspace", "motion", "robot", "sensors", "objects"),
        ("cell", "poses", "actions", "conveyor", "supports"),
        EXAMPLES,
    )
    meta = r.table(top.get("cell", {}), "cell", (), ("name", "notes", "base", "units"))
    robot = r.table(top["robot"], "robot", ("home",))
    conveyor = r.table(top["conveyor"], "conveyor", ("height",)) if "conveyor" in top else None
    supports = r.each(top.get("supports", {}), "supports", lambda n, v, p: _support(r, n, v, p))
    objects = r.each(top["objects"], "objects", lambda n, v, p: _object(r, n, v, p, supports))
    cell = Cell(
        file=file,
        name=r.string(meta.get("name", Path(file).stem), "cell.name"),
        workspace=read_workspace(r, top["workspace"]),
        motion=_motion(r, top["motion"]),
        home=r.pose(robot["home"], "robot.home"),
        poses=r.each(top.get("poses", {}), "poses", lambda _n, v, p: _taught(r, v, p)),
        sensors=r.each(top["sensors"], "sensors", lambda n, v, p: _sensor(r, n, v, p)),
        actions=r.each(top.get("actions", {}), "actions", lambda n, v, p: _action(r, n, v, p)),
        conveyor_height=r.number(conveyor["height"], "conveyor.height", "mm") if conveyor is not None else None,
        objects=objects,
        notes=r.each(meta.get("notes", {}), "cell.notes", lambda _n, v, p: r.string(v, p)),
        units=r.integer(meta.get("units", 0), "cell.units", 0, 2**31 - 1),
        supports=supports,
    )
    check_sight(cell, r)  # a distance sensor pointing nowhere
    return cell


def _motion(r: Reader, node: object) -> Motion:
    t = r.table(node, "motion", ("speed", "rotation_speed"), ("settle",))
    return Motion(
        r.number(t["speed"], "motion.speed", "mm/s", positive=True),
        r.number(t["rotation_speed"], "motion.rotation_speed", "degrees/s", positive=True),
        r.number(t.get("settle", 0.0), "motion.settle", "s", minimum=0.0),
    )


def _period(r: Reader, node: object, path: str) -> Interval:
    mean, spread = r.interval(node, path, "ms (mean, spread)", ordered=False)
    if mean <= 0 or not 0 <= spread < mean:
        raise r.fail(path, "[mean, spread] in ms with 0 <= spread < mean", node)
    return (mean / 1000.0, spread / 1000.0)


def _sensor(r: Reader, name: str, node: object, path: str) -> DistanceSensor | ForceSensor:
    if not isinstance(node, dict):
        raise r.fail(path, "a table", node)
    if "kind" not in node:  # say so, rather than "expected one of …, got None"
        raise r.missing(f"{path}.kind")
    kind = r.string(node.get("kind"), f"{path}.kind", ("distance", "force"))
    if kind == "force":
        return _force_sensor(r, name, node, path)
    required = ("kind", "mount", "direction", "characteristic", "noise", "update_period")
    optional = (
        "adc_bits", "adc_reference", "spike_rate", "spike_size", "gain_spread", "offset_spread", "drift",
        "frame", "beam",
    )  # fmt: skip
    t = r.table(node, path, required, optional)
    frame = r.string(t.get("frame", "world"), f"{path}.frame", FRAMES)
    direction = _direction(r, t["direction"], f"{path}.direction", frame)
    spike_rate = r.number(t.get("spike_rate", 0.0), f"{path}.spike_rate", "", minimum=0.0)
    if spike_rate > 1:
        raise r.fail(f"{path}.spike_rate", "a share of readings from 0 to 1", spike_rate)
    return DistanceSensor(
        name=name,
        mount=r.vector(t["mount"], f"{path}.mount", "mm"),
        direction=direction,
        characteristic=_characteristic(r, t["characteristic"], f"{path}.characteristic"),
        adc_bits=r.integer(t.get("adc_bits", 10), f"{path}.adc_bits", 4, 24),
        adc_reference=r.number(t.get("adc_reference", 5.0), f"{path}.adc_reference", "volts", positive=True),
        noise=r.number(t["noise"], f"{path}.noise", "volts", minimum=0.0),
        spike_rate=spike_rate,
        spike_size=r.interval(t.get("spike_size", [0.1, 0.2]), f"{path}.spike_size", "volts"),
        update_period=_period(r, t["update_period"], f"{path}.update_period"),
        gain_spread=r.number(t.get("gain_spread", 0.0), f"{path}.gain_spread", "", minimum=0.0),
        offset_spread=r.number(t.get("offset_spread", 0.0), f"{path}.offset_spread", "volts", minimum=0.0),
        drift=_drift(r, t["drift"], f"{path}.drift") if "drift" in t else None,
        frame=frame,
        beam=_beam(r, t["beam"], f"{path}.beam") if "beam" in t else None,
    )


#: A tool-mounted sensor looking within this angle of the tool's -z looks back into the robot's own flange.
_INTO_FLANGE_DEG = 60.0


def _direction(r: Reader, node: object, path: str, frame: str) -> Vector:
    """A unit vector; a tool-mounted one must not look back into the robot (the tool's -z)."""
    direction = r.vector(node, path, "any unit")
    norm = math.sqrt(sum(v * v for v in direction))
    if norm == 0:
        raise r.fail(path, "a non-zero vector (the direction the sensor looks in)", node)
    unit = (direction[0] / norm, direction[1] / norm, direction[2] / norm)
    if frame == "tool" and -unit[2] > math.cos(math.radians(_INTO_FLANGE_DEG)):
        raise r.fail(
            path,
            f"a direction in the tool frame that looks away from the robot (within {180 - _INTO_FLANGE_DEG:g}° "
            "of the tool's +z, its approach direction, or sideways): this one points back into the flange",
            node,
        )
    return unit


def _beam(r: Reader, node: object, path: str) -> Beam:
    if node == "gp2d12":
        return Beam(GP2D12_BEAM_DEG, GP2D12_BEAM_RAYS)
    if isinstance(node, str):
        raise r.fail(path, '"gp2d12" or a table {angle = degrees, rays = n}', node)
    t = r.table(node, path, ("angle",), ("rays", "reading"))
    angle = r.number(t["angle"], f"{path}.angle", "degrees")
    if not 0 < angle < 180:
        raise r.fail(f"{path}.angle", "the beam's full opening in degrees, more than 0 and less than 180", angle)
    rays = r.integer(t.get("rays", 7), f"{path}.rays", 2, 256)
    return Beam(angle, rays, r.string(t.get("reading", "nearest"), f"{path}.reading", BEAM_READINGS))


def _force_sensor(r: Reader, name: str, node: dict[str, Any], path: str) -> ForceSensor:
    t = r.table(node, path, ("kind",), ("contact", "stiffness", "axis", "mount", "noise", "update_period"))
    axis = r.string(t.get("axis", "Fz"), f"{path}.axis", FORCE_AXES)
    models = [k for k in ("contact", "stiffness") if k in t]
    if len(models) != 1:
        raise r.fail(
            path,
            "exactly one of contact (N, the paper's switch-like Fz) or stiffness (N/mm, a spring contact on any face)",
            show=False,
        )
    if "contact" in t and axis != "Fz":
        raise r.fail(f"{path}.contact", f"stiffness for a {axis} axis (contact models Fz only)", show=False)
    unit = "N·m" if axis.startswith("T") else "newtons"
    return ForceSensor(
        name,
        r.number(t["contact"], f"{path}.contact", "newtons", positive=True) if "contact" in t else None,
        r.number(t.get("noise", 0.0), f"{path}.noise", unit, minimum=0.0),
        _period(r, t.get("update_period", [1.0, 0.0]), f"{path}.update_period"),
        axis=axis,
        stiffness=r.number(t["stiffness"], f"{path}.stiffness", "N/mm", positive=True) if "stiffness" in t else None,
        mount=r.vector(t.get("mount", [0, 0, 0]), f"{path}.mount", "mm (tool frame)"),
    )


def _drift(r: Reader, node: object, path: str) -> Drift:
    t = r.table(node, path, ("tau",), ("offset", "gain"))
    return Drift(
        r.number(t.get("offset", 0.0), f"{path}.offset", "volts"),
        r.number(t.get("gain", 0.0), f"{path}.gain", "(a share, e.g. -0.05)"),
        r.number(t["tau"], f"{path}.tau", "s", positive=True),
    )


def _characteristic(r: Reader, node: object, path: str) -> Characteristic:
    if isinstance(node, str):
        if node != "gp2d12":
            raise r.fail(path, '"gp2d12", or a table {linear = ...} or {table = ...}', node)
        return Characteristic("gp2d12", GP2D12_VALID_MM)
    t = r.table(node, path, (), ("gp2d12", "linear", "table", "valid"))
    kinds = [k for k in CHARACTERISTICS if k in t]
    if len(kinds) != 1:
        raise r.fail(path, "exactly one of gp2d12, linear, table", show=False)
    kind = kinds[0]
    default_valid = list(GP2D12_VALID_MM) if kind == "gp2d12" else None
    if "valid" not in t and default_valid is None:
        raise r.missing(f"{path}.valid", f"required for a {kind} characteristic")
    valid = r.interval(t.get("valid", default_valid), f"{path}.valid", "mm")
    if kind == "linear":
        a, b = r.interval(t["linear"], f"{path}.linear", "[V at 0 mm, V per mm]", ordered=False)
        return Characteristic(kind, valid, linear=(a, b))
    if kind == "table":
        rows = t["table"]
        if not isinstance(rows, list) or len(rows) < 2:
            raise r.fail(f"{path}.table", "a list of at least two [mm, V] points", rows)
        points = tuple(r.interval(p, f"{path}.table[{i}]", "[mm, V]", ordered=False) for i, p in enumerate(rows))
        if any(b[0] <= a[0] for a, b in itertools.pairwise(points)):
            raise r.fail(f"{path}.table", "points by increasing distance", show=False)
        return Characteristic(kind, valid, points=points)
    if t["gp2d12"] is not True:
        raise r.fail(f"{path}.gp2d12", "true", t["gp2d12"])
    return Characteristic(kind, valid)


def _taught(r: Reader, node: object, path: str) -> Pose | tuple[Pose, ...]:
    """A taught pose, or a table of them (``pallet = [{x = 500}, {x = 550}]``), which programs read as a list."""
    if isinstance(node, list):
        if not node:
            raise r.fail(path, "a pose table, or a list of one or more of them", node)
        return tuple(r.pose(item, f"{path}[{i}]") for i, item in enumerate(node))
    return r.pose(node, path)


def _action(r: Reader, name: str, node: object, path: str) -> Action:
    t = r.table(node, path, ("does",), ("duration", "doc", "first_grasp_fails"))
    does = r.string(t["does"], f"{path}.does", GRIPPER_ACTIONS)
    fails = r.number(t.get("first_grasp_fails", 0.0), f"{path}.first_grasp_fails", "", minimum=0.0)
    if fails > 1:
        raise r.fail(f"{path}.first_grasp_fails", "a share from 0 to 1", fails)
    if fails and does != "grip":
        raise r.fail(f"{path}.first_grasp_fails", 'nothing: only a "grip" action grasps', fails)
    return Action(
        name,
        does,
        r.number(t.get("duration", 0.0), f"{path}.duration", "s", minimum=0.0),
        r.string(t.get("doc", ""), f"{path}.doc"),
        fails,
    )


_SHAPE_KEYS = ("shape", "size", "diameter", "length", "axis", "cavity")


def _object(r: Reader, name: str, node: object, path: str, supports: Mapping[str, Support]) -> WorldObject:
    t = r.table(node, path, ("pose", "grasp_tolerance"), (*_SHAPE_KEYS, "offsets", "on"))
    shape = _shape(r, t, path)
    on = r.string(t["on"], f"{path}.on") if "on" in t else None
    if on is not None and on not in supports:
        known = ", ".join(supports) or "none: add a [supports.NAME] table"
        raise r.fail(f"{path}.on", f"the name of a support (known: {known})", on)
    tolerance = r.interval(t["grasp_tolerance"], f"{path}.grasp_tolerance", "mm (across, along)", ordered=False)
    if min(tolerance) <= 0:
        raise r.fail(f"{path}.grasp_tolerance", "[across, along] in mm, both positive", t["grasp_tolerance"])
    pose = r.pose(t["pose"], f"{path}.pose")
    if on is not None and isinstance(t["pose"], dict) and "z" not in t["pose"]:
        pose = replace(pose, z=shape.size[2])  # on a support and no z: it rests on the support's top face
    return WorldObject(name, shape.size, pose, _offsets(r, t, path), tolerance, shape, on)


def _support(r: Reader, name: str, node: object, path: str) -> Support:
    t = r.table(node, path, ("pose",), (*_SHAPE_KEYS, "offsets"))
    return Support(name, r.pose(t["pose"], f"{path}.pose"), _offsets(r, t, path), _shape(r, t, path))


def _offsets(r: Reader, t: dict[str, Any], path: str) -> dict[str, Distribution]:
    offsets = r.table(t.get("offsets", {}), f"{path}.offsets", (), DEGREES_OF_FREEDOM)
    return {
        k: _distribution(r, v, f"{path}.offsets.{k}", "mm" if k in "xyz" else "degrees") for k, v in offsets.items()
    }


def _positive(r: Reader, node: object, path: str) -> float:
    return r.number(node, path, "mm", positive=True)


def _shape(r: Reader, t: dict[str, Any], path: str) -> Shape:
    """A box (``size``) or a cylinder (``diameter``, ``length``, ``axis``), with an optional ``cavity``."""
    kind = r.string(t.get("shape", "box"), f"{path}.shape", SHAPES)
    wrong = [k for k in (("diameter", "length", "axis") if kind == "box" else ("size",)) if k in t]
    if wrong:
        needs = "size = [width, length, height]" if kind == "box" else "diameter, length and axis"
        raise r.error(f"{path}.{wrong[0]}", f"not a key of a {kind} (a {kind} has {needs})", at="key")
    if kind == "box":
        if "size" not in t:
            raise r.missing(f"{path}.size", "required for a box")
        size = r.vector(t["size"], f"{path}.size", "mm")
        if min(size) <= 0:
            raise r.fail(f"{path}.size", "[width, length, height] in mm, all positive", t["size"])
        axis = 2
    else:
        for key in ("diameter", "length"):
            if key not in t:
                raise r.missing(f"{path}.{key}", "required for a cylinder")
        diameter = _positive(r, t["diameter"], f"{path}.diameter")
        length = _positive(r, t["length"], f"{path}.length")
        axis = "xyz".index(r.string(t.get("axis", "z"), f"{path}.axis", ("x", "y", "z")))
        size_list = [diameter, diameter, diameter]
        size_list[axis] = length
        size = (size_list[0], size_list[1], size_list[2])
    shape = Shape(kind, size, axis)
    if "cavity" not in t:
        return shape
    return replace(shape, cavity=_cavity(r, t["cavity"], f"{path}.cavity", shape))


def _cavity(r: Reader, node: object, path: str, outer: Shape) -> Cavity:
    t = r.table(node, path, (), ("size", "diameter", "depth", "at"))
    if outer.kind == "cylinder" and outer.axis != 2:
        raise r.fail(path, "a cavity in a box or a standing cylinder (axis z), not in a lying one", show=False)
    x, y = r.interval(t.get("at", [0, 0]), f"{path}.at", "mm (x, y in the top face)", ordered=False)
    w, length, h = outer.size
    if "size" in t and ("diameter" in t or "depth" in t):
        raise r.fail(path, "either size = [width, length, depth] or diameter and depth", show=False)
    if "size" in t:
        size = r.vector(t["size"], f"{path}.size", "mm")
        if min(size) <= 0:
            raise r.fail(f"{path}.size", "[width, length, depth] in mm, all positive", t["size"])
        cavity = Cavity("box", size, (x, y))
        reach = math.hypot(abs(x) + size[0] / 2, abs(y) + size[1] / 2)
        inside = abs(x) + size[0] / 2 < w / 2 and abs(y) + size[1] / 2 < length / 2
    else:
        for key in ("diameter", "depth"):
            if key not in t:
                raise r.missing(f"{path}.{key}", "a cavity has size, or diameter and depth")
        d = _positive(r, t["diameter"], f"{path}.diameter")
        cavity = Cavity("cylinder", (d, d, _positive(r, t["depth"], f"{path}.depth")), (x, y))
        reach = math.hypot(x, y) + d / 2
        inside = abs(x) + d / 2 < w / 2 and abs(y) + d / 2 < length / 2
    if outer.kind == "cylinder":
        inside = reach < w / 2
    if not inside:
        raise r.fail(path, "a cavity that lies within the top face, with a wall left around it", show=False)
    if cavity.size[2] > h:
        raise r.fail(path, f"a depth of at most the height ({h:g} mm: a through hole)", cavity.size[2])
    return cavity


def _distribution(r: Reader, node: object, path: str, unit: str) -> Distribution:
    t = r.table(node, path, (), DISTRIBUTIONS)
    if len(t) != 1:
        raise r.fail(path, "one of {uniform = [low, high]} or {normal = [mean, sigma]}", show=False)
    kind, value = next(iter(t.items()))
    if kind == "uniform":
        low, high = r.interval(value, f"{path}.uniform", unit)
        return Distribution(kind, low, high)
    mean, sigma = r.interval(value, f"{path}.normal", f"{unit} (mean, sigma)", ordered=False)
    if sigma < 0:
        raise r.fail(f"{path}.normal", "a sigma of at least 0", sigma)
    return Distribution(kind, mean, sigma)
