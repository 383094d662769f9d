"""A loopback RTDE server: the controller's side of the protocol, for ur-rtde's real receive interface.

The RTDE protocol (Universal Robots' "Real-Time Data Exchange" guide, protocol
version 2) runs over TCP on port 30004. Every package is a header, ``uint16``
size (header included) and ``uint8`` type, then the payload, big-endian:

===== ============================= ====================================================
type  client sends                  controller answers
===== ============================= ====================================================
'V'   uint16 protocol version       uint8 accepted
'v'   (nothing)                     uint32 major, minor, bugfix, build
'O'   double Hz, "name,name,..."    uint8 recipe id, "TYPE,TYPE,..." (NOT_FOUND if unknown)
'I'   "name,name,..."               uint8 recipe id, "TYPE,..." (IN_USE / NOT_FOUND)
'S'   (nothing)                     uint8 accepted; then 'U' packages at the frequency
'P'   (nothing)                     uint8 accepted; the packages stop
'U'   —                             uint8 recipe id, the values in recipe order
'M'   —                             uint8 length, message, uint8 length, source, uint8 level
===== ============================= ====================================================

ur-rtde's ``RTDEReceiveInterface(host)`` connects to ``host:30004`` (its
Python binding takes no port), asks for protocol 2, the controller version
(twice), and an output recipe of 59 variables at 500 Hz for an e-Series
controller (major version > 3), then starts. It does not connect to the
dashboard server. So the server binds port 30004 on an address of its own in
127.0.0.0/8 (all of it is loopback on Linux), and tests run side by side.

ur-rtde's constructor holds the GIL while it waits for the handshake, so the
server cannot be a thread of the test's process: :func:`loopback` runs it
in a child process (this file as a script), which prints the address it
bound and then, one JSON line each, the packages the client sent.

``mode`` breaks the server on purpose: ``"silent"`` stops sending after
``after`` packages (the connection stays open), ``"malformed"`` then sends a
package whose size does not match its recipe, ``"close"`` closes the
connection.
"""

from __future__ import annotations

import contextlib
import json
import random
import select
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

RTDE_PORT = 30004
#: The types of the outputs ur-rtde asks for (RTDE guide), by name; output registers by prefix.
TYPES = {
    **dict.fromkeys(
        ["target_q", "target_qd", "target_qdd", "target_current", "target_moment", "actual_q", "actual_qd",
         "actual_current", "joint_control_output", "actual_TCP_pose", "actual_TCP_speed", "actual_TCP_force",
         "target_TCP_pose", "target_TCP_speed", "joint_temperatures", "actual_joint_voltage", "ft_raw_wrench",
         "payload_inertia"], "VECTOR6D"),
    **dict.fromkeys(["actual_tool_accelerometer", "payload_cog"], "VECTOR3D"),
    **dict.fromkeys(
        ["timestamp", "actual_execution_time", "speed_scaling", "target_speed_fraction", "actual_momentum",
         "actual_main_voltage", "actual_robot_voltage", "actual_robot_current", "standard_analog_input0",
         "standard_analog_input1", "standard_analog_output0", "standard_analog_output1", "payload"], "DOUBLE"),
    **dict.fromkeys(["actual_digital_input_bits", "actual_digital_output_bits"], "UINT64"),
    **dict.fromkeys(["robot_status_bits", "safety_status_bits", "runtime_state"], "UINT32"),
    **dict.fromkeys(["robot_mode", "safety_mode"], "INT32"),
    "joint_mode": "VECTOR6INT32",
}  # fmt: skip
FORMATS = {"DOUBLE": ">d", "UINT64": ">Q", "UINT32": ">I", "INT32": ">i", "VECTOR6D": ">6d", "VECTOR3D": ">3d",
           "VECTOR6INT32": ">6i", "UINT8": ">B", "BOOL": ">?"}  # fmt: skip
ZERO = {"VECTOR6D": [0.0] * 6, "VECTOR3D": [0.0] * 3, "VECTOR6INT32": [0] * 6}


def type_of(name: str) -> str:
    if name.startswith("output_double_register_"):
        return "DOUBLE"
    if name.startswith("output_int_register_"):
        return "INT32"
    return TYPES.get(name, "NOT_FOUND")


def package(kind: str, payload: bytes = b"") -> bytes:
    """One RTDE package: uint16 size (with the 3-byte header), uint8 type, payload."""
    return struct.pack(">HB", 3 + len(payload), ord(kind)) + payload


def text_message(message: str, source: str, level: int) -> bytes:
    """An 'M' package's payload: uint8 length + message, uint8 length + source, uint8 warning level."""
    m, src = message.encode(), source.encode()
    return struct.pack(">B", len(m)) + m + struct.pack(">B", len(src)) + src + struct.pack(">B", level)


def encode(types: list[str], values: list[Any]) -> bytes:
    """A data package's values in recipe order."""
    out = b""
    for t, v in zip(types, values, strict=True):
        out += struct.pack(FORMATS[t], *v) if isinstance(v, list) else struct.pack(FORMATS[t], v)
    return out


class LoopbackController:
    """An RTDE server on ``host``:30004 in a thread; ``values`` are what it reports.

    The timestamp is the server's clock since the stream began, as a controller's is: a package sent late
    (a loaded machine, this process not scheduled) carries the time it was sent, so a reader's lag stays the
    transport's. Counting packages times the period instead fell behind the host's clock on every late
    package and summed those delays into a stale-data fault within a second at load 8.
    """

    def __init__(self, mode: str = "ok", after: int = 50, frequency_limit: float = 125.0) -> None:
        self.mode, self.after = mode, after
        self.values: dict[str, Any] = {"robot_mode": 7, "safety_mode": 1, "runtime_state": 2,
                                       "safety_status_bits": 1, "robot_status_bits": 3}  # fmt: skip
        self.received: list[tuple[str, bytes]] = []  # every package the client sent: (type, payload)
        self.frequency = 0.0
        self.sent = 0
        self.started = threading.Event()
        self._stop = threading.Event()
        self._server = self._bind()
        self.host = self._server.getsockname()[0]
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._limit = frequency_limit

    @staticmethod
    def _bind() -> socket.socket:
        for _ in range(50):  # a free address in 127.0.0.0/8 with port 30004 open on it
            host = f"127.{random.randrange(1, 255)}.{random.randrange(0, 255)}.{random.randrange(1, 255)}"
            server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                server.bind((host, RTDE_PORT))
            except OSError:
                server.close()
                continue
            server.listen(1)
            server.settimeout(0.2)
            return server
        raise RuntimeError("no free loopback address for port 30004")

    def __enter__(self) -> LoopbackController:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(timeout=5)
        self._server.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                client, _ = self._server.accept()
            except TimeoutError:
                continue
            with client, contextlib.suppress(OSError):
                self._session(client)
            return

    def _read(self, client: socket.socket, buffer: bytearray, wait: float) -> tuple[str, bytes] | None:
        """One package from the client (waiting up to ``wait`` s for bytes), or None if none is complete yet."""
        if len(buffer) < 3 and select.select([client], [], [], wait)[0]:
            chunk = client.recv(4096)
            if not chunk:
                raise OSError("the client closed the connection")
            buffer.extend(chunk)
        if len(buffer) < 3:
            return None
        size, kind = struct.unpack(">HB", buffer[:3])
        if len(buffer) < size:
            return None
        payload = bytes(buffer[3:size])
        del buffer[:size]
        return chr(kind), payload

    def _session(self, client: socket.socket) -> None:
        buffer = bytearray()
        types: list[str] = []
        names: list[str] = []
        streaming = False
        began = next_at = time.monotonic()
        while not self._stop.is_set():
            got = self._read(client, buffer, max(0.0, min(0.05, next_at - time.monotonic())))
            if got is not None:
                kind, payload = got
                self.received.append((kind, payload))
                print(json.dumps([kind, payload.hex()]), flush=True)
                if kind == "V":
                    client.sendall(package("V", struct.pack(">B", struct.unpack(">H", payload)[0] == 2)))
                elif kind == "v":
                    client.sendall(package("v", struct.pack(">IIII", 5, 15, 0, 0)))
                elif kind == "O":
                    self.frequency = struct.unpack(">d", payload[:8])[0]
                    names = [n for n in payload[8:].decode().split(",") if n]
                    types = [type_of(n) for n in names]
                    client.sendall(package("O", b"\x01" + ",".join(types).encode()))
                elif kind == "I":
                    client.sendall(package("I", b"\x00" + b",".join(b"NOT_FOUND" for _ in payload.split(b","))))
                elif kind == "S":
                    client.sendall(package("S", b"\x01"))
                    streaming = True
                    began = time.monotonic()
                    self.started.set()
                    if self.mode == "message":  # a controller's text message between data packages
                        client.sendall(package("M", text_message("rp loopback: hello", "rtde_loopback", 1)))
                elif kind == "P":
                    client.sendall(package("P", b"\x01"))
                    streaming = False
            now = time.monotonic()
            if streaming and now >= next_at and "NOT_FOUND" not in types:
                period = 1.0 / min(self.frequency or 125.0, self._limit)
                next_at = now + period
                if self.sent >= self.after and self.mode in ("silent", "malformed", "close"):
                    if self.mode == "close":
                        return
                    if self.mode == "malformed":
                        client.sendall(package("U", b"\x01" + b"\x00" * 5))  # far shorter than the recipe
                        self.mode = "silent"
                    continue
                self.values["timestamp"] = now - began
                data = [self.values.get(n, ZERO.get(t, 0)) for n, t in zip(names, types, strict=True)]
                client.sendall(package("U", b"\x01" + encode(types, data)))
                self.sent += 1


@dataclass
class Loopback:
    """A loopback controller running in a child process."""

    host: str
    process: subprocess.Popen[str]
    packages: list[tuple[str, bytes]] = field(default_factory=list)

    def collect(self) -> list[tuple[str, bytes]]:
        """End the server and return every package the client sent, in order."""
        if self.process.poll() is None:
            self.process.terminate()
        out, _ = self.process.communicate(timeout=10)
        for line in out.splitlines():
            kind, data = json.loads(line)
            self.packages.append((kind, bytes.fromhex(data)))
        return self.packages


@contextlib.contextmanager
def loopback(mode: str = "ok", after: int = 50, values: dict[str, Any] | None = None) -> Iterator[Loopback]:
    """Run a :class:`LoopbackController` in a child process for the duration of the block."""
    args = [sys.executable, __file__, mode, str(after), json.dumps(values or {})]
    process = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    try:
        assert process.stdout is not None
        host = process.stdout.readline().strip()
        if not host:
            raise RuntimeError("the loopback controller did not start")
        yield Loopback(host, process)
    finally:
        if process.poll() is None:
            process.terminate()
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=10)
        if process.stdout is not None:
            process.stdout.close()


def _main() -> None:
    mode, after, values = sys.argv[1], int(sys.argv[2]), json.loads(sys.argv[3])
    server = LoopbackController(mode, after)
    server.values.update(values)
    print(server.host, flush=True)
    with server:
        server._thread.join(timeout=60)  # a test that forgot to end it: 60 s at most


if __name__ == "__main__":
    _main()
