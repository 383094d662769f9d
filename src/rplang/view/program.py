"""The scene of a program (or of a bare cell file): its cell, its poses, and with ``execution`` its tool path.

The path comes from running the program K times in memory (no store is read or written, so ``rp view`` never
changes a calibration) with a tracer that keeps execution K's motions, actions and engine decisions; the solids
are drawn where that execution placed them (the placement depends only on the seed and K).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from rplang.backends.sim.backend import SimBackend
from rplang.backends.sim.cell import load_cell
from rplang.backends.sim.model import ForceSensor
from rplang.errors import RpError, UsageError
from rplang.geometry import Pose
from rplang.trace import Event, Tracer
from rplang.view.scene import Scene, Step, build

if TYPE_CHECKING:
    from rplang.api import Loaded
    from rplang.checker import Program


def program_scene(file: str, cell: str | None, execution: int | None, seed: int | None) -> Scene:
    """See :func:`rplang.view.scene_for`."""
    if file.endswith(".toml"):
        if execution is not None:
            raise UsageError("--execution needs a program (the path is the program's): give the .rp file")
        backend = SimBackend(load_cell(file), seed=seed)
        return _scene(backend, {}, {}, None, Path(file).name)
    from rplang.api import load
    from rplang.backends import for_program

    chosen = for_program(file, None, cell=cell, seed=seed)
    if not isinstance(chosen, SimBackend):
        raise UsageError("rp view draws the simulator's cell; this program's backend is not the simulator")
    return loaded_scene(load(file, backend=chosen), chosen, Path(file).name, execution)


def loaded_scene(loaded: Loaded, backend: SimBackend, title: str, execution: int | None = None) -> Scene:
    """The scene of a program loaded on ``backend`` (as :func:`program_scene`)."""
    frames = _program_frames(loaded)
    looks = {}
    for spec in loaded.program.mappings.values():  # a tool-mounted sensor drawn where its mapping reads it
        pose = frames.get(spec.position, (None, ""))[0]
        if pose is not None:
            looks.update(dict.fromkeys(spec.sensors.sensors, pose))
    if execution is None:
        return _scene(backend, frames, looks, None, title)
    events, failure = _trace(loaded, execution)
    scene = _scene(backend, frames, looks, (execution, events), f"{title}, execution {execution}")
    if failure:
        scene.notes.append(f"execution {execution} failed: {failure}")
    return scene


def mapping_sensors(file: str, cell: str | None) -> set[str]:
    """The sensors the program's mappings read."""
    from rplang.api import load
    from rplang.backends import for_program

    return program_sensors(load(file, backend=for_program(file, None, cell=cell)).program)


def program_sensors(program: Program) -> set[str]:
    """The sensors a checked program's mappings read."""
    return {name for spec in program.mappings.values() for name in spec.sensors.sensors}


def _scene(
    backend: SimBackend,
    frames: dict[str, tuple[Pose, str]],
    looks: dict[str, Pose],
    execution: tuple[int, list[Event]] | None,
    title: str,
) -> Scene:
    number = None if execution is None else execution[0]
    bodies, supports = backend.placed(number)
    scene = build(backend.cell, bodies, supports, looks_from=looks, frames=frames, title=title)
    if execution is not None:
        scene.path = path_steps(backend, execution[1])
    return scene


def _program_frames(loaded: Any) -> dict[str, tuple[Pose, str]]:
    """The program's POSE constants (evaluated as the run would), a mapping's POSITION marked as such."""
    from rplang.interpreter import Interpreter

    program = loaded.program
    interpreter = Interpreter(program, loaded.backend, loaded.builtins, out=lambda line: None)
    positions = {spec.position for spec in program.mappings.values()}
    frames: dict[str, tuple[Pose, str]] = {}
    values: dict[str, Any] = dict(program.taught_poses)
    for const in program.constants:
        try:
            values[const.name] = interpreter.eval(const.value, {})
        except (RpError, ArithmeticError, TypeError, KeyError):  # a constant that needs the run: not drawn
            continue
        interpreter.globals[const.name] = values[const.name]
    for name, value in values.items():
        if isinstance(value, Pose):
            frames[name] = (value, "position" if name in positions else "taught")
    return frames


def _trace(loaded: Any, execution: int) -> tuple[list[Event], str]:
    """Execution ``execution``'s events, from a run of that many executions in memory, and why it failed ("" if
    it did not: a failed execution is drawn up to its failure, the message above the picture)."""
    from rplang.api import run

    tracer = _Keep(execution)
    report = run(loaded, execution, tracer=tracer, out=lambda line: None)
    if not any(e["event"] == "execution" for e in tracer.events):
        raise UsageError(f"the run ended before execution {execution}")
    failed = [r.failure for r in report.failed if r.number == execution and r.failure is not None]
    return tracer.events, str(failed[0]) if failed else ""


class _Keep(Tracer):
    """A tracer that keeps one execution's events as dictionaries (nothing written)."""

    def __init__(self, execution: int) -> None:
        super().__init__()
        self.wanted = execution
        self.events: list[Event] = []

    def emit(self, event: Event) -> None:
        if self.execution == self.wanted:
            self.events.append({"execution": self.execution, **event})

    def statement(self, file: str, line: int, pose: Pose) -> None:
        if self.execution == self.wanted:
            self.emit({"event": "statement", "file": file, "line": line, "pose": list(pose.values())})


def path_steps(backend: SimBackend, events: list[Event]) -> list[Step]:
    """The tool's motions, numbered; a motion the engine ordered (a correction, the move to an estimate) is a
    "correction", one followed by a force reading before the next motion a "probe", the motion before a grip the
    "grasp"."""
    forces = {s.name for s in backend.cell.sensors.values() if isinstance(s, ForceSensor)}
    grips = {a.name for a in backend.cell.actions.values() if a.does == "grip"}
    here = backend.cell.home
    start = (here.x, here.y, here.z)
    steps: list[Step] = []
    ordered = False  # the engine has just produced a target (getCorrection): the next motion carries it out
    for event in events:
        kind = event["event"]
        if kind == "engine" and event.get("decision") in ("estimate", "correction") and not event.get("done"):
            ordered = True
        elif kind == "motion":
            end = tuple(event["target"][:3])
            mark = "correction" if ordered else ""
            steps.append(Step(len(steps) + 1, start, (end[0], end[1], end[2]), event["kind"], mark))
            start, ordered = steps[-1].end, False
        elif kind == "reading" and event["sensor"] in forces and steps and not steps[-1].mark:
            steps[-1] = _marked(steps[-1], "probe")
        elif kind == "action" and event["action"] in grips and steps:
            steps[-1] = _marked(steps[-1], "grasp")
    return steps


def _marked(step: Step, mark: str) -> Step:
    return Step(step.number, step.start, step.end, step.kind, mark)
