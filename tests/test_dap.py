"""rp debug --dap, driven as an editor drives it: a subprocess, Content-Length framed JSON on its stdio.

Every message either side sends is validated against the Debug Adapter Protocol's JSON schema (the copy
debugpy ships, a test dependency).
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

import pytest

jsonschema = pytest.importorskip("jsonschema")
debugpy = pytest.importorskip("debugpy")

ROOT = Path(__file__).resolve().parents[1]
PICKUP = ROOT / "programs" / "pickup_rod.rp"
SCHEMA_FILE = Path(debugpy.__file__).parent / "_vendored/pydevd/_pydevd_bundle/_debug_adapter/debugProtocol.json"
Message = dict[str, Any]


def _definitions() -> dict[str, Any]:
    definitions: dict[str, Any] = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))["definitions"]
    return definitions


DEFINITIONS = _definitions()


@functools.cache
def _validator(name: str) -> Any:
    assert name in DEFINITIONS, f"no schema for {name}"
    return jsonschema.Draft7Validator({"$ref": f"#/definitions/{name}", "definitions": DEFINITIONS})


def validate(message: Message) -> None:
    """The message against its definition: XRequest, XResponse (ErrorResponse on failure) or XEvent."""
    kind = message["type"]
    if kind == "response" and not message["success"]:
        name = "ErrorResponse"
    else:
        what = message["command" if kind != "event" else "event"]
        name = what[0].upper() + what[1:] + kind.capitalize()
    _validator(name).validate(message)


class Client:
    def __init__(self, cwd: Path = ROOT) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "rplang", "debug", "--dap"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, cwd=cwd,
        )  # fmt: skip
        self.seq = 0
        self.received: list[Message] = []
        self._taken: set[int] = set()

    @property
    def _out(self) -> IO[bytes]:
        assert self.process.stdout is not None
        return self.process.stdout

    def send(self, command: str, **arguments: Any) -> int:
        self.seq += 1
        message = {"seq": self.seq, "type": "request", "command": command, "arguments": arguments}
        validate(message)
        body = json.dumps(message).encode()
        assert self.process.stdin is not None
        self.process.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
        self.process.stdin.flush()
        return self.seq

    def read(self) -> Message:
        message = self._read()
        assert message is not None, "the adapter closed its output"
        return message

    def _read(self) -> Message | None:
        headers = {}
        while (line := self._out.readline()).strip() != b"":
            name, _, value = line.decode().partition(":")
            headers[name.lower()] = value.strip()
        if not headers and not line:
            return None
        message: Message = json.loads(self._out.read(int(headers["content-length"])))
        validate(message)
        self.received.append(message)
        return message

    def until(self, wanted: Callable[[Message], bool]) -> Message:
        while not wanted(message := self.read()):
            pass
        return message

    def request(self, command: str, **arguments: Any) -> Message:
        seq = self.send(command, **arguments)
        return self.until(lambda m: m["type"] == "response" and m["request_seq"] == seq)

    def event(self, name: str) -> Message:
        """The next event ``name`` not asked for yet, whether it came before a response or comes now."""
        for message in self.received:
            if message["type"] == "event" and message["event"] == name and id(message) not in self._taken:
                self._taken.add(id(message))
                return message
        found = self.until(lambda m: m["type"] == "event" and m["event"] == name)
        self._taken.add(id(found))
        return found

    def output(self) -> str:
        return "".join(m["body"]["output"] for m in self.received if m.get("event") == "output")

    def close(self) -> tuple[int, str]:
        """The adapter's exit code and standard error, once it has ended (what it still sent is read)."""
        while self._read() is not None:
            pass
        code = self.process.wait(timeout=60)
        assert self.process.stderr is not None
        return code, self.process.stderr.read().decode()

    def end(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        self.process.communicate()  # closes the pipes


@pytest.fixture
def client() -> Any:
    made = Client()
    yield made
    made.end()


def test_a_session_stops_at_the_breakpoint_shows_frames_scopes_variables_and_ends(client: Client) -> None:
    init = client.request("initialize", adapterID="rp", clientID="test", linesStartAt1=True)
    assert init["success"] and init["body"]["supportsConfigurationDoneRequest"]
    client.event("initialized")
    asked = client.request("setBreakpoints", source={"path": str(PICKUP)}, breakpoints=[{"line": 61}])
    assert asked["success"] and asked["body"]["breakpoints"][0]["line"] == 61
    assert client.request("launch", program=str(PICKUP), noStore=True, seed=1, executions=2)["success"]
    placed = client.event("breakpoint")["body"]["breakpoint"]
    assert placed["verified"] and placed["line"] == 61
    assert client.request("configurationDone")["success"]

    stopped = client.event("stopped")["body"]
    assert stopped["reason"] == "breakpoint" and stopped["threadId"] == 1
    assert client.request("threads")["body"]["threads"] == [{"id": 1, "name": "pickupRod"}]
    frames = client.request("stackTrace", threadId=1)["body"]["stackFrames"]
    assert [(f["name"], f["line"]) for f in frames] == [("searchRod", 61), ("pickupRod", 39)]
    assert frames[0]["source"]["path"] == str(PICKUP)

    scopes = client.request("scopes", frameId=frames[0]["id"])["body"]["scopes"]
    assert [s["name"] for s in scopes] == ["Locals", "Globals", "Poses", "Mappings"]

    def variables(reference: int) -> dict[str, Message]:
        found = client.request("variables", variablesReference=reference)["body"]["variables"]
        return {v["name"]: v for v in found}

    local = variables(scopes[0]["variablesReference"])
    assert list(local) == ["start"] and local["start"]["type"] == "pose"
    assert set(variables(local["start"]["variablesReference"])) == {"x", "y", "z", "a", "b", "c"}
    assert variables(scopes[1]["variablesReference"])["searchstep"]["value"] == "20"
    poses = variables(scopes[2]["variablesReference"])
    assert "HERE (world frame)" in poses and "p_pickup" in poses
    assert "TRANSLATION X = " in poses["in Distance's frame (p_pickup, tool axes)"]["value"]
    mappings = variables(scopes[3]["variablesReference"])
    distance = variables(mappings["Distance"]["variablesReference"])
    assert set(distance) == {"s_ref", "tuples", "last decision"}
    assert distance["last decision"]["value"].startswith("Distance: signal ")

    assert client.request("next", threadId=1)["success"]
    client.event("stopped")
    assert client.request("stackTrace", threadId=1)["body"]["stackFrames"][0]["line"] == 62
    evaluated = client.request("evaluate", expression="k * 10", frameId=1, context="repl")["body"]
    assert evaluated["result"] == "10" and evaluated["type"] == "number"
    refused = client.request("evaluate", expression="ForceZ()", frameId=1, context="repl")
    assert not refused["success"] and "the debugger only looks" in refused["message"]

    client.request("setBreakpoints", source={"path": str(PICKUP)}, breakpoints=[])  # none: run to the end
    assert client.request("continue", threadId=1)["body"]["allThreadsContinued"]
    assert client.event("exited")["body"]["exitCode"] == 0
    client.event("terminated")
    assert client.request("disconnect")["success"]
    code, err = client.close()
    assert code == 0 and "Traceback" not in err
    assert "pickup_rod.rp: 2 executions of pickupRod on the sim backend" in client.output()


def test_stop_on_entry_step_in_step_out_and_a_conditional_breakpoint(client: Client) -> None:
    client.request("initialize", adapterID="rp")
    client.request("launch", program=str(PICKUP), noStore=True, seed=1, stopOnEntry=True, executions=3)
    client.request("configurationDone")
    assert client.event("stopped")["body"]["reason"] == "entry"
    placed = client.request(
        "setBreakpoints", source={"path": str(PICKUP)},
        breakpoints=[{"line": 70, "condition": "k > 3"}, {"line": 100000}, {"line": 70, "condition": "k >"}],
    )["body"]["breakpoints"]  # fmt: skip
    assert [b["verified"] for b in placed] == [True, False, False]
    assert "no statement on line 100000" in placed[1]["message"]
    client.request("continue", threadId=1)
    assert client.event("stopped")["body"]["reason"] == "breakpoint"
    assert client.request("evaluate", expression="k", frameId=1)["body"]["result"] == "4"
    client.request("setBreakpoints", source={"path": str(PICKUP)}, breakpoints=[])  # else k = 5 stops there again
    client.request("stepOut", threadId=1)
    client.event("stopped")
    frames = client.request("stackTrace", threadId=1)["body"]["stackFrames"]
    assert [(f["name"], f["line"]) for f in frames] == [("pickupRod", 40)]
    client.request("stepIn", threadId=1)
    client.event("stopped")
    assert client.request("stackTrace", threadId=1)["body"]["stackFrames"][0]["line"] == 41
    stale = client.request("variables", variablesReference=999)
    assert not stale["success"]
    assert client.request("disconnect")["success"]  # mid-run: the robot stops, the run ends
    code, _ = client.close()
    assert code == 0
    assert "the debugger quit after 0 finished executions" in client.output()


def test_a_program_that_does_not_check_fails_the_launch_with_its_message(client: Client, tmp_path: Path) -> None:
    bad = tmp_path / "bad.rp"
    bad.write_text("PROGRAM p() {\n  x = Sensor9();\n}\n")
    client.request("initialize", adapterID="rp")
    launched = client.request("launch", program=str(bad), noStore=True)
    assert not launched["success"]
    assert f"{bad}:2:7: error: undefined procedure or function 'Sensor9'" in launched["message"]
    missing = client.request("launch")
    assert not missing["success"] and "launch needs 'program'" in missing["message"]
    wrong = client.request("launch", program=str(PICKUP), executions="many")
    assert not wrong["success"] and wrong["message"] == "launch: 'executions' must be a whole number, got \"many\""
    none = client.request("launch", program=str(PICKUP), executions=0)
    assert not none["success"] and none["message"] == "launch: 'executions' must be at least 1, got 0"
    assert not client.request("stepBack", threadId=1)["success"]  # not supported: said so, not a crash
    client.request("disconnect")
    assert client.close()[0] == 0


def test_a_failing_procedure_is_reported_with_its_call_chain(client: Client, tmp_path: Path) -> None:
    program = tmp_path / "far.rp"
    program.write_text("PROGRAM far() {\n  reach(5000);\n}\n\nPROCEDURE reach(d) {\n  MOVE HERE + {x: d};\n}\n")
    client.request("initialize", adapterID="rp")
    client.request("launch", program=str(program), noStore=True)
    client.request("configurationDone")
    assert client.event("exited")["body"]["exitCode"] == 70
    client.event("terminated")
    client.request("disconnect")
    client.close()
    output = client.output()
    assert f"{program}:6:3: error:" in output and f"called from {program}:2:3 in far" in output
