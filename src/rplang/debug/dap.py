"""``rp debug --dap``: the debugger behind the Debug Adapter Protocol, on stdio, written over the spec.

Design: messages are JSON framed by a ``Content-Length`` header
(:class:`Channel`). A reader thread puts each incoming message on a queue;
the main thread answers them and runs the program. Before the run, the
adapter answers ``initialize`` (then sends ``initialized``), remembers
``setBreakpoints`` and, on ``launch``, loads the program (an error is the
launch's failure, with rp's own message); the run starts once both ``launch``
and ``configurationDone`` have arrived. During the run the adapter is the
engine's :class:`~rplang.debug.engine.Frontend`: stopped, it sends
``stopped`` and answers ``threads``, ``stackTrace``, ``scopes``,
``variables``, ``evaluate`` and ``setBreakpoints`` until ``continue``,
``next``, ``stepIn`` or ``stepOut`` goes on; running, it is polled between
statements (``pause``, new breakpoints, ``disconnect``). PRINT, warnings,
rp run's summary and a failed execution's error (with its call chain) are
``output`` events; the end is ``exited`` and ``terminated``.

Variable references are handed out per stop (each a function listing its
children) and forgotten when the run goes on, as the protocol allows.
Standard output belongs to the protocol: while serving, ``sys.stdout`` is
standard error, so nothing stray corrupts a frame.

Launch arguments (``editors/vscode/package.json`` declares them): ``program``
(required), ``executions``, ``seed``, ``cell``, ``backend``, ``entry``,
``store`` / ``noStore``, ``maxSteps``, ``stopOnEntry``.
"""

from __future__ import annotations

import json
import os
import queue
import sys
import threading
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

from rplang.debug.engine import DebugError, Debugger, Quit, format_value
from rplang.errors import RpError, format_error
from rplang.geometry import COMPONENTS, Pose
from rplang.messages import counted
from rplang.values import MappingValue, Value, type_name

if TYPE_CHECKING:
    from rplang.api import Loaded
    from rplang.store import Store

Message = dict[str, Any]
THREAD = 1  # an rp program runs one thread

#: The launch request's arguments and their JSON types (editors/vscode/package.json declares the same).
LAUNCH_ARGUMENTS: dict[str, type] = {
    "program": str, "executions": int, "seed": int, "cell": str, "backend": str, "entry": str, "store": str,
    "noStore": bool, "maxSteps": int, "stopOnEntry": bool,
}  # fmt: skip
_KINDS = {str: "a string", int: "a whole number", bool: "true or false"}


class ProtocolError(Exception):
    """A frame that is not a Content-Length header and a JSON object."""


class Channel:
    """Content-Length framed JSON messages over two binary streams."""

    def __init__(self, inp: IO[bytes], out: IO[bytes]) -> None:
        self.inp, self.out = inp, out
        self._lock = threading.Lock()

    def read(self) -> Message | None:
        """The next message; None at the end of the input."""
        length = None
        while True:
            line = self.inp.readline()
            if not line:
                return None
            line = line.strip()
            if not line:
                if length is not None:
                    break
                continue
            name, _, value = line.decode("ascii", "replace").partition(":")
            if name.strip().lower() == "content-length":
                try:
                    length = int(value.strip())
                except ValueError:
                    raise ProtocolError(f"bad Content-Length header: {line!r}") from None
        body = self.inp.read(length)
        try:
            message = json.loads(body)
        except (UnicodeDecodeError, json.JSONDecodeError) as error:
            raise ProtocolError(f"a frame that is not JSON: {error}") from None
        if not isinstance(message, dict):
            raise ProtocolError("a frame that is not a JSON object")
        return message

    def send(self, message: Message) -> None:
        body = json.dumps(message, allow_nan=False).encode("utf-8")
        with self._lock:
            self.out.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
            self.out.flush()


class Adapter:
    """One debug session over a :class:`Channel`; see the module docstring."""

    def __init__(self, channel: Channel) -> None:
        self.channel = channel
        self.inbox: queue.Queue[Message | None] = queue.Queue()
        self.seq = 0
        self.loaded: Loaded | None = None
        self.launch: dict[str, Any] | None = None
        self.configured = False
        self.debugger: Debugger | None = None
        self.pending: dict[str, list[dict[str, Any]]] = {}  # source path -> breakpoints asked before launch
        self._next_breakpoint = 1
        self._resumed = False
        self._quit = False
        self._refs: dict[int, Callable[[], list[Message]]] = {}
        self._running = False

    # ---- the wire
    def _reader(self) -> None:
        try:
            while (message := self.channel.read()) is not None:
                self.inbox.put(message)
        except (ProtocolError, OSError) as error:
            print(f"rp debug --dap: {error}", file=sys.stderr)
        self.inbox.put(None)

    def _send(self, message: Message) -> None:
        self.seq += 1
        self.channel.send({"seq": self.seq, **message})

    def event(self, name: str, body: dict[str, Any] | None = None) -> None:
        self._send({"type": "event", "event": name, **({"body": body} if body is not None else {})})

    def _respond(self, request: Message, body: dict[str, Any] | None = None, error: str | None = None) -> None:
        response: Message = {
            "type": "response", "request_seq": request.get("seq", 0), "success": error is None,
            "command": request.get("command", ""),
        }  # fmt: skip
        if error is not None:  # the schema wants a body; the message says it all
            response["message"], body = error, {}
        if body is not None:
            response["body"] = body
        self._send(response)

    def output(self, text: str, category: str = "console") -> None:
        self.event("output", {"category": category, "output": text + "\n"})

    # ---- the session
    def serve(self) -> int:
        threading.Thread(target=self._reader, name="dap-reader", daemon=True).start()
        while self.launch is None or not self.configured:
            message = self.inbox.get()
            if message is None:
                return 0
            self.handle(message)
            if self._quit:  # disconnected before the run
                return 0
        code = self._run()
        self.event("exited", {"exitCode": code})
        self.event("terminated")
        while not self._quit:
            message = self.inbox.get()
            if message is None:
                break
            self.handle(message)
        return 0

    def handle(self, message: Message) -> None:
        if message.get("type") != "request":
            return
        command = str(message.get("command", ""))
        handler = getattr(self, f"on_{command}", None)
        if handler is None:
            self._respond(message, error=f"rp debug does not support the request '{command}'")
            return
        try:
            body = handler(message.get("arguments") or {})
        except DebugError as error:
            self._respond(message, error=str(error))
            return
        if body is _QUIT:
            self._respond(message)
            self._quit = True
            if self._running:
                raise Quit
            return
        self._respond(message, body)
        if command == "initialize":  # ready for the configuration requests
            self.event("initialized")

    # ---- the engine's front end
    def stopped(self, debugger: Debugger, reason: str, detail: str) -> None:
        self._refs.clear()
        body: dict[str, Any] = {"reason": reason, "threadId": THREAD, "allThreadsStopped": True}
        if detail:
            body["description"] = detail
        if reason == "breakpoint":
            line = debugger.frames()[0].span.line
            body["hitBreakpointIds"] = [bp.id for bp in debugger.breakpoints.values() if bp.line == line]
        if reason == "execution":
            body["reason"], body["description"] = "step", f"the start of execution {debugger.execution}"
        self.event("stopped", body)
        self._resumed = False
        while not self._resumed:
            message = self.inbox.get()
            if message is None:
                raise Quit
            self.handle(message)
        self._refs.clear()

    def poll(self, debugger: Debugger) -> None:
        while not self.inbox.empty():
            message = self.inbox.get_nowait()
            if message is None:
                raise Quit
            self.handle(message)

    # ---- requests before the run
    def on_initialize(self, args: dict[str, Any]) -> dict[str, Any]:
        return {
            "supportsConfigurationDoneRequest": True, "supportsConditionalBreakpoints": True,
            "supportsEvaluateForHovers": True, "supportsTerminateRequest": True,
        }  # fmt: skip

    def on_launch(self, args: dict[str, Any]) -> dict[str, Any] | None:
        program = args.get("program")
        if not isinstance(program, str) or not program:
            raise DebugError("launch needs 'program': the .rp file to debug")
        _check_launch(args)
        if args.get("seed") is not None:
            from rplang.backends.base import valid_seed

            try:
                valid_seed(args["seed"])
            except ValueError as error:
                raise DebugError(f"launch: 'seed': {error}") from None
        from rplang import backends
        from rplang.api import load_source, read_source

        sources: dict[str, str] = {}
        try:
            sources[program] = read_source(program)
            backend = backends.for_program(program, args.get("backend"), cell=args.get("cell"), seed=args.get("seed"))
            self.loaded = load_source(sources[program], program, backend=backend, entry=args.get("entry"))
        except RpError as error:
            text = format_error(error, sources)
            self.output(text, "stderr")
            raise DebugError(text) from None
        self.debugger = Debugger(self, self.loaded.builtins, stop_on_entry=bool(args.get("stopOnEntry", False)))
        self.debugger.begin(self.loaded.program)
        self.launch = args
        for path, asked in self.pending.items():
            for bp in self._set_breakpoints(path, asked):
                self.event("breakpoint", {"reason": "changed", "breakpoint": bp})
        self.pending.clear()
        return None

    def on_setBreakpoints(self, args: dict[str, Any]) -> dict[str, Any]:
        path = str((args.get("source") or {}).get("path", ""))
        asked = list(args.get("breakpoints") or [{"line": line} for line in args.get("lines") or []])
        if self.debugger is None:  # before launch: numbered now, placed when the program is loaded
            for bp in asked:
                bp["id"] = self._new_breakpoint()
            self.pending[path] = asked
            return {"breakpoints": [{"id": bp["id"], "verified": False, "line": bp["line"]} for bp in asked]}
        return {"breakpoints": self._set_breakpoints(path, asked)}

    def _new_breakpoint(self) -> int:
        self._next_breakpoint += 1
        return self._next_breakpoint - 1

    def _set_breakpoints(self, path: str, asked: list[dict[str, Any]]) -> list[dict[str, Any]]:
        debugger, loaded = self.debugger, self.loaded
        assert debugger is not None and loaded is not None
        file = loaded.program.file
        same = Path(path).resolve() == Path(file).resolve()
        if same:  # the source's set is replaced (a program is one file)
            debugger.breakpoints.clear()
        placed = []
        for bp in asked:
            number, line = bp.get("id") or self._new_breakpoint(), int(bp.get("line", 0))
            if not same:
                placed.append({"id": number, "verified": False, "line": line, "message": f"not {file}, the program"})
                continue
            try:
                made = debugger.add_breakpoint(str(line), bp.get("condition") or None, number)
            except DebugError as error:
                placed.append({"id": number, "verified": False, "line": line, "message": str(error)})
                continue
            placed.append({"id": made.id, "verified": True, "line": made.line, "source": self._source(file)})
        return placed

    def on_configurationDone(self, args: dict[str, Any]) -> None:
        self.configured = True

    def on_threads(self, args: dict[str, Any]) -> dict[str, Any]:
        name = self.loaded.program.entry.name if self.loaded is not None else "rp"
        return {"threads": [{"id": THREAD, "name": name}]}

    def on_disconnect(self, args: dict[str, Any]) -> object:
        return _QUIT

    def on_terminate(self, args: dict[str, Any]) -> object:
        return _QUIT

    # ---- requests while stopped
    def _debugger(self) -> Debugger:
        if self.debugger is None or self.debugger.step is None or not self._running:
            raise DebugError("the program is not running")
        return self.debugger

    def _go(self, how: str) -> dict[str, Any]:
        self._debugger().resume(how)
        self._resumed = True
        return {"allThreadsContinued": True} if how == "continue" else {}

    def on_continue(self, args: dict[str, Any]) -> dict[str, Any]:
        return self._go("continue")

    def on_next(self, args: dict[str, Any]) -> dict[str, Any]:
        return self._go("next")

    def on_stepIn(self, args: dict[str, Any]) -> dict[str, Any]:
        return self._go("step")

    def on_stepOut(self, args: dict[str, Any]) -> dict[str, Any]:
        return self._go("finish")

    def on_pause(self, args: dict[str, Any]) -> None:
        if self.debugger is not None:
            self.debugger.pause_requested = True

    def on_stackTrace(self, args: dict[str, Any]) -> dict[str, Any]:
        frames = self._debugger().frames()
        shown = [
            {"id": f.id + 1, "name": f.routine, "source": self._source(f.span.file), "line": f.span.line,
             "column": f.span.column, "endLine": f.span.end_line, "endColumn": f.span.end_column}
            for f in frames
        ]  # fmt: skip
        start = int(args.get("startFrame", 0))
        levels = int(args.get("levels", 0)) or len(shown)
        return {"stackFrames": shown[start : start + levels], "totalFrames": len(shown)}

    def on_scopes(self, args: dict[str, Any]) -> dict[str, Any]:
        debugger = self._debugger()
        frames = debugger.frames()
        index = int(args.get("frameId", 1)) - 1
        if not 0 <= index < len(frames):
            raise DebugError(f"no frame {index + 1}")
        scope = frames[index].scope
        globals_ = debugger.globals()
        plain = {n: v for n, v in globals_.items() if not isinstance(v, Pose | MappingValue)}
        poses = {n: v for n, v in globals_.items() if isinstance(v, Pose)}
        mappings = [n for n, v in globals_.items() if isinstance(v, MappingValue)]
        scopes = [
            ("Locals", lambda: self._values(scope), len(scope)),
            ("Globals", lambda: self._values(plain), len(plain)),
            ("Poses", lambda: self._poses(debugger, poses), len(poses) + 1),
            ("Mappings", lambda: [self._mapping(debugger, n) for n in mappings], len(mappings)),
        ]
        return {
            "scopes": [
                {"name": name, "variablesReference": self._ref(children), "namedVariables": count, "expensive": False}
                for name, children, count in scopes
            ]
        }

    def on_variables(self, args: dict[str, Any]) -> dict[str, Any]:
        self._debugger()
        children = self._refs.get(int(args.get("variablesReference", 0)))
        if children is None:
            raise DebugError("no such variables (the program has gone on since)")
        return {"variables": children()}

    def on_evaluate(self, args: dict[str, Any]) -> dict[str, Any]:
        debugger = self._debugger()
        text = str(args.get("expression", "")).strip()
        if text == "pose":
            return {"result": "\n".join(debugger.pose_lines()), "variablesReference": 0}
        if text.startswith("calib "):
            return {"result": "\n".join(debugger.calib_lines(text[6:].strip())), "variablesReference": 0}
        frame = int(args.get("frameId", 1)) - 1
        value = debugger.evaluate(text, frame)
        return {"result": format_value(value), "type": type_name(value), "variablesReference": self._children(value)}

    # ---- variables
    def _ref(self, children: Callable[[], list[Message]]) -> int:
        number = len(self._refs) + 1
        self._refs[number] = children
        return number

    def _variable(self, name: str, value: Value) -> Message:
        return {"name": name, "value": format_value(value), "type": type_name(value),
                "variablesReference": self._children(value)}  # fmt: skip

    def _children(self, value: Value) -> int:
        if isinstance(value, Pose):
            pose = value
            return self._ref(lambda: [self._variable(c, pose.component(c)) for c in COMPONENTS])
        if isinstance(value, MappingValue) and self.debugger is not None:
            debugger, name = self.debugger, value.name
            return self._ref(lambda: self._mapping_children(debugger, name))
        return 0

    def _values(self, values: Mapping[str, Value]) -> list[Message]:
        return [self._variable(name, value) for name, value in values.items()]

    def _poses(self, debugger: Debugger, poses: dict[str, Pose]) -> list[Message]:
        found = []
        for label, pose, offset in debugger.here_frames():
            variable = self._variable(label, pose)
            if offset:
                variable["value"] += f"; {offset}"
            found.append(variable)
        return found + self._values(dict(poses))

    def _mapping(self, debugger: Debugger, name: str) -> Message:
        mapping, cal = debugger.mapping(name)
        spec = mapping.spec
        what = f"{spec.kind} {spec.axis} of {spec.position}" + (f", {counted(len(cal.tuples), 'tuple')}" if cal else "")
        children = self._ref(lambda: self._mapping_children(debugger, name))
        return {"name": name, "value": what, "type": "mapping", "variablesReference": children}

    def _mapping_children(self, debugger: Debugger, name: str) -> list[Message]:
        """s_ref, S (expandable, a line per tuple) and the engine's last decision."""
        _, cal = debugger.mapping(name)
        if cal is None:
            return [{"name": "state", "value": "not used yet in this run", "variablesReference": 0}]
        tuples = cal.tuples
        listed = lambda: [  # noqa: E731 - one line per tuple of S
            {"name": f"[{i}]", "value": f"x {t.x:.3f}, s {t.s:.3f} ({t.source}, execution {t.execution})",
             "variablesReference": 0}
            for i, t in enumerate(tuples)
        ]  # fmt: skip
        return [
            {"name": "s_ref", "value": format_value(cal.s_ref), "variablesReference": 0},
            {"name": "tuples", "value": counted(len(tuples), "tuple"), "variablesReference": self._ref(listed)},
            {"name": "last decision", "value": debugger.last_decision(name), "variablesReference": 0},
        ]

    def _source(self, file: str) -> dict[str, str]:
        return {"name": Path(file).name, "path": str(Path(file).resolve())}

    # ---- the run
    def _run(self) -> int:
        from rplang.api import run
        from rplang.errors import EX_OK, EX_SOFTWARE
        from rplang.interpreter import DEFAULT_MAX_STEPS
        from rplang.session import Interrupted
        from rplang.summary import format_summary

        loaded, args, debugger = self.loaded, self.launch, self.debugger
        assert loaded is not None and args is not None and debugger is not None
        sources = {loaded.program.file: loaded.source}
        self._running = True
        try:
            with self._store(args, loaded) as store:
                report = run(
                    loaded, int(args.get("executions", 1)), out=lambda line: self.output(line, "stdout"),
                    store=store, warn=lambda line: self.output(f"rp: warning: {line}", "stderr"),
                    listeners=[debugger], max_steps=int(args.get("maxSteps") or DEFAULT_MAX_STEPS),
                )  # fmt: skip
        except Interrupted as interrupted:
            report = interrupted.report
        except RpError as error:
            self.output(format_error(error, sources), "stderr")
            return error.exit_code
        finally:
            self._running = False
        for line in format_summary(report, Path(loaded.program.file).name, quit_debugger=report.interrupted):
            self.output(line)
        if report.interrupted:
            self.output(f"rp: the debugger quit after {counted(report.count, 'finished execution')}", "stderr")
            return EX_OK
        failure = report.failed[0].failure if report.failed else None
        if failure is not None:
            self.output(f"rp: execution {report.failed[0].number} of {report.count} failed:", "stderr")
            self.output(format_error(failure, sources), "stderr")
            return EX_SOFTWARE
        return EX_OK

    def _store(self, args: dict[str, Any], loaded: Loaded) -> Any:
        """The store rp run would use (``store``), none with ``noStore`` or for a program without a MAPPING."""
        import contextlib

        if args.get("noStore") or not loaded.program.mappings:
            return contextlib.nullcontext(None)
        from rplang.paths import store_path_for
        from rplang.store import Store

        store: Store = Store(args.get("store") or store_path_for(loaded.program.file))
        return store


_QUIT = object()


def _check_launch(args: dict[str, Any]) -> None:
    """Each known launch argument of its type (whole numbers of at least 1, a seed of at least 0)."""
    for name, kind in LAUNCH_ARGUMENTS.items():
        value = args.get(name)
        if value is None:
            continue
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise DebugError(f"launch: '{name}' must be {_KINDS[kind]}, got {json.dumps(value)}")
        least = 0 if name == "seed" else 1
        if isinstance(value, int) and value < least:
            raise DebugError(f"launch: '{name}' must be at least {least}, got {value}")


def serve(inp: IO[bytes] | None = None, out: IO[bytes] | None = None) -> int:
    """Serve one debug session on stdio (or the given streams); the exit code of ``rp debug --dap``."""
    if inp is None:  # the reader thread's own stream: at exit, sys.stdin is not left locked by it
        inp = open(os.dup(sys.stdin.fileno()), "rb")  # noqa: SIM115 - read until the process ends
    adapter = Adapter(Channel(inp, out or sys.stdout.buffer))
    real_stdout, sys.stdout = sys.stdout, sys.stderr  # stdout is the protocol's
    try:
        return adapter.serve()
    finally:
        sys.stdout = real_stdout
