"""Tracing a run: every statement, pose, reading, motion and engine decision, as text or JSON lines.

``rp run --trace`` prints, for each executed statement, its file:line, its
text and the pose the robot stands at, then indented what happened: the
readings taken, the motions, the engine's decisions (signal, estimate, dead
band, clamp, secant step, hit, tuples added). ``--trace-file FILE`` writes
the same events as JSON lines, one object per event, for tools::

    {"event": "statement", "execution": 1, "file": "pickup_rod.rp", "line": 35, "text": "...", "pose": [...]}
    {"event": "reading", "execution": 1, "sensor": "Sensor1", "value": 183.0}
    {"event": "motion", "execution": 1, "kind": "PTP", "target": [...]}
    {"event": "guarded", "execution": 1, "kind": "LIN", "target": [...], "stop": [...], "stopped_early": true}
    {"event": "engine", "execution": 1, "mapping": "Distance", "decision": "estimate", ...}

The tracer sees the backend through :class:`TracingBackend`, the engine's
decisions through the ``trace`` callback the session gives
:class:`~rplang.calibrations.Calibrations`, and each statement through the
interpreter's ``on_statement`` hook (all passed at construction).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import IO, Any

from rplang.backends.base import ActionValue, Backend, DelegatingBackend
from rplang.errors import SourceLines
from rplang.geometry import Pose
from rplang.messages import counted

Event = dict[str, Any]


class Tracer:
    """Receives events; writes them as text (``text``) and/or JSON lines (``jsonl``)."""

    def __init__(
        self, text: IO[str] | None = None, jsonl: IO[str] | None = None, sources: dict[str, str] | None = None
    ) -> None:
        self.text, self.jsonl = text, jsonl
        self.execution = 0
        if jsonl is not None:  # json only where JSON lines are written (not on rp check's path, which imports this)
            import json

            self._dumps = json.dumps
        # Split as the error messages split (at "\n" only, as lark counts lines), so a form feed in a
        # program does not shift the line a statement is shown with.
        self._lines = {file: SourceLines(source) for file, source in (sources or {}).items()}

    def source_line(self, file: str, line: int) -> str:
        lines = self._lines.get(file)
        if lines is None:
            try:
                lines = self._lines[file] = SourceLines(Path(file).read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError):
                lines = self._lines[file] = SourceLines("")
        return without_comments(lines.line(line) or "").strip()

    def emit(self, event: Event) -> None:
        event = {"event": event.pop("event"), "execution": self.execution, **event}
        if self.jsonl is not None:
            self.jsonl.write(self._dumps(event, allow_nan=False, default=_plain) + "\n")
        if self.text is not None:
            self.text.write(format_event(event) + "\n")

    def statement(self, file: str, line: int, pose: Pose) -> None:
        text = self.source_line(file, line)
        self.emit({"event": "statement", "file": file, "line": line, "text": text, "pose": list(pose.values())})

    def start(self, execution: int) -> None:
        self.execution = execution
        self.emit({"event": "execution"})


def without_comments(line: str) -> str:
    """A source line without its ``//`` and ``/* */`` comments (strings kept whole): the trace shows code."""
    out, i, quoted = [], 0, False
    while i < len(line):
        if line[i] == '"':
            quoted = not quoted
        elif not quoted and line.startswith("//", i):
            break
        elif not quoted and line.startswith("/*", i):
            end = line.find("*/", i + 2)
            if end < 0:
                break
            i = end + 2
            continue
        out.append(line[i])
        i += 1
    return "".join(out)


class TracingBackend(DelegatingBackend):
    """The backend, with every reading, motion and action reported to the tracer."""

    def __init__(self, inner: Backend, tracer: Tracer) -> None:
        super().__init__(inner)
        self.tracer = tracer

    def read(self, sensor: str) -> float:
        value = self.inner.read(sensor)
        self.tracer.emit({"event": "reading", "sensor": sensor, "value": value, "time": self.inner.time()})
        return value

    def move(self, target: Pose, kind: str) -> None:
        self.inner.move(target, kind)
        self.tracer.emit({"event": "motion", "kind": kind, "target": list(target.values()), "time": self.inner.time()})

    def move_until(self, target: Pose, kind: str, until: Callable[[], bool]) -> bool:
        early = super().move_until(target, kind, until)
        stop = self.inner.pose()
        self.tracer.emit(
            {"event": "guarded", "kind": kind, "target": list(target.values()), "stop": list(stop.values()),
             "stopped_early": early, "time": self.inner.time()}
        )  # fmt: skip
        return early

    def act(self, action: str, args: Sequence[ActionValue]) -> ActionValue:
        result = self.inner.act(action, args)
        self.tracer.emit({"event": "action", "action": action, "result": result})
        return result


def _plain(value: object) -> object:
    return list(value.values()) if isinstance(value, Pose) else str(value)


def _pose(values: Sequence[float]) -> str:
    return str(Pose(*values))


def _vector(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{v + 0.0:.4g}" for v in values) + ")"  # + 0.0: no "-0"


#: How s_ref was obtained (calibrations.py), in the trace's words.
_REFERENCE_HOW = {"presented": "measured", "given": "given by REFERENCE", "read here": "read by reference()"}


def _number(value: object) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)


_ENGINE: dict[str, Callable[[Event], str]] = {
    "estimate": lambda e: (
        f"signal {_number(e['signal'])} → x_est {_number(e['x_est'])} {e['unit']} in the {e['frame']} frame"
        + (f" (world Δ {_vector(e['world_delta'])} mm)" if e["unit"] == "mm" else "")
        + (" (dead band: no change recognised)" if e["dead_band"] else "")
        + (" (clamped to RANGE)" if e["clamped"] else "")
    ),
    "update": lambda e: (
        f"update at {_number(e['x'])} {e['unit']} for signal {_number(e['signal'])}: "
        + ("hit (at the estimate's pose)" if e["hit"] else "search (away from the estimate's pose)")
        + f", {counted(e['tuples_added'], 'tuple')} added"
    ),
    "correction": lambda e: (
        f"signal {_number(e['signal'])}: at the reference, {counted(e['tuples_added'], 'tuple')} added"
        if e["done"]
        else f"signal {_number(e['signal'])}: step {_number(e['step'])} {e['unit']} in the {e['frame']} frame"
        + (f" (world Δ {_vector(e['world_delta'])} mm)" if e["unit"] == "mm" else "")
        + f" (motion {e['motion']})"
    ),
    "at_reference": lambda e: (
        f"signal {_number(e['signal'])}: {'at' if e['at'] else 'not at'} the reference"
        + (f", {counted(e['tuples_added'], 'tuple')} added" if e.get("tuples_added") else "")
    ),
    "reference": lambda e: (
        f"s_ref {_REFERENCE_HOW[e['how']]}: {_number(e['s_ref'])}; DIMENSION {e['kind']} {e['axis']} of the "
        f"{e['frame']} frame = world {_vector(e['world_direction'])}"
    ),
}


def _nd_decision(e: Event) -> str:
    """An n-D mapping's decision (rplang.ndcalibrations): its values, vectors in parentheses."""
    skip = ("event", "execution", "mapping", "decision", "unit")
    shown = (f"{k} {_vector(v) if isinstance(v, list) else _number(v)}" for k, v in e.items() if k not in skip)
    return f"{e['decision']}: " + ", ".join(shown) + f" ({', '.join(e['unit'])})"


_EVENTS: dict[str, Callable[[Event], str]] = {
    "execution": lambda e: f"── execution {e['execution']} ──",
    "statement": lambda e: f"{e['file']}:{e['line']}: {e['text']}    @ {_pose(e['pose'])}",
    "reading": lambda e: f"    read {e['sensor']} = {_number(e['value'])}",
    "motion": lambda e: f"    {e['kind']} to {_pose(e['target'])}  (t = {e['time']:.2f} s)",
    "action": lambda e: f"    {e['action']}()",
    "guarded": lambda e: (
        f"    {e['kind']} towards {_pose(e['target'])} UNTIL: "
        + (f"stopped early at {_pose(e['stop'])}" if e["stopped_early"] else "warning: reached it, condition unmet")
        + f"  (t = {e['time']:.2f} s)"
    ),
    "engine": lambda e: f"    {e['mapping']}: {_ENGINE.get(e['decision'], _nd_decision)(e)}",
}


def format_event(event: Event) -> str:
    """One event as the text trace shows it."""
    show = _EVENTS.get(event["event"])
    return show(event) if show is not None else f"    {event['event']}: {event}"
