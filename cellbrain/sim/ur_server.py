"""A UR controller on loopback for ur_rtde's own clients: RTDE, the dashboard and the script port.

``URServer`` runs in its own (spawned) process (ur_rtde's constructors hold Python's GIL
while they wait for a controller's answers, so a server thread in the client's process would
never get to answer) and serves, on one host address:

- **RTDE** (port 30004, protocol version 2 as UR documents it: a 3-byte header of big-endian
  uint16 size and uint8 type; ``V``, ``v``, ``O``, ``I``, ``S``, ``P`` requests, ``U`` data
  packages both ways) to ``RTDEReceiveInterface`` (the state in ``RobotState``),
  ``RTDEIOInterface`` (speed slider, tool digital outputs) and ``RTDEControlInterface``;
- **the dashboard** (29999): the few queries ur_rtde makes (version, serial number, running);
- **the script port** (30003, and 30002): it takes the control script ur_rtde uploads and
  then answers the command registers as that script does (ready 1 / done 2 in output integer
  register 0, results in register 1, asynchronous progress in register 2 with the script's
  bit layout) for the commands ``cellbrain.ur.URArm`` sends: ``moveJ_IK`` (2), ``stopJ`` (34),
  ``getInverseKinematicsHasSolution`` (60, solved here on the DH model), ``setWatchdog`` (35),
  and the watchdog's kicks (any data package). Other commands are acknowledged and ignored.

Moves and stops are handed to the process that owns the simulated arm through ``commands()``;
it reports back with ``publish()`` (the robot's state, and the last asynchronous operation
that finished). ``drop()`` ends the receive streams, ``freeze()`` stops sending;
a watchdog that was not kicked in time halts the "script" and is reported by ``tripped()``.
"""

from __future__ import annotations

import contextlib
import math
import os
import queue
import socket
import struct
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..logs import get_logger

log = get_logger("cellbrain.sim.ur_server")
RTDE_PORT, DASHBOARD_PORT, SCRIPT_PORTS = 30004, 29999, (30003, 30002)
CONTROLLER_VERSION = (5, 11, 0, 0)
READY, DONE = 1, 2  # the control script's states in output integer register 0
MOVEJ_IK, STOPJ, SET_WATCHDOG, IK_HAS_SOLUTION = 2, 34, 35, 60
REALTIME = {24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71}  # the script acks these at once
OUTPUT_TYPES = {
    "timestamp": ("DOUBLE", ">d"),
    "actual_TCP_pose": ("VECTOR6D", ">6d"),
    "actual_TCP_speed": ("VECTOR6D", ">6d"),
    "actual_q": ("VECTOR6D", ">6d"),
    "robot_mode": ("INT32", ">i"),
    "safety_mode": ("INT32", ">i"),
    "safety_status_bits": ("UINT32", ">I"),
    "robot_status_bits": ("UINT32", ">I"),
    "runtime_state": ("UINT32", ">I"),
}
INPUTS = ("speed_slider_fraction", "tool_digital_output", "standard_digital_output")
DASHBOARD = {
    "PolyscopeVersion": "URSoftware 5.11.0.108249 (Mar 01 2021)",
    "get serial number": "20185500571",
    "is in remote control": "true",
    "robotmode": "Robotmode: RUNNING",
    "safetystatus": "Safetystatus: NORMAL",
    "stop": "Stopped",
    "popup": "showing popup",
    "close popup": "closing popup",
}


@dataclass(frozen=True)
class RobotState:
    """One sample of what the controller reports, and the last asynchronous operation done."""

    timestamp: float = 0.0
    actual_TCP_pose: tuple[float, ...] = (0.0,) * 6
    actual_TCP_speed: tuple[float, ...] = (0.0,) * 6
    actual_q: tuple[float, ...] = (0.0,) * 6
    robot_mode: int = 7  # RUNNING
    safety_mode: int = 1  # NORMAL
    safety_status_bits: int = 1  # bit 0: normal mode
    finished_op: int = -1  # the id of the last asynchronous operation the arm finished


def _encode(s: RobotState) -> list[float]:
    return [
        s.timestamp,
        *s.actual_TCP_pose,
        *s.actual_TCP_speed,
        *s.actual_q,
        s.robot_mode,
        s.safety_mode,
        s.safety_status_bits,
        s.finished_op,
    ]


def _decode(v: list[float]) -> RobotState:
    return RobotState(
        v[0], tuple(v[1:7]), tuple(v[7:13]), tuple(v[13:19]), int(v[19]), int(v[20]), int(v[21]), int(v[22])
    )


def _packet(kind: bytes, payload: bytes = b"") -> bytes:
    return struct.pack(">HB", 3 + len(payload), kind[0]) + payload


def _read(conn: socket.socket, n: int) -> bytes:
    data = b""
    while len(data) < n:
        chunk = conn.recv(n - len(data))
        if not chunk:
            raise ConnectionError("the client closed the connection")
        data += chunk
    return data


def _output_type(name: str) -> tuple[str, str]:
    if name in OUTPUT_TYPES:
        return OUTPUT_TYPES[name]
    if name.startswith("output_int_register_"):
        return ("INT32", ">i")
    if name.startswith("output_double_register_"):
        return ("DOUBLE", ">d")
    return ("NOT_FOUND", "")


INPUT_TYPES = {
    "speed_slider_mask": ("UINT32", ">I"),
    "speed_slider_fraction": ("DOUBLE", ">d"),
    "standard_analog_output_0": ("DOUBLE", ">d"),
    "standard_analog_output_1": ("DOUBLE", ">d"),
    "external_force_torque": ("VECTOR6D", ">6d"),
}


def _input_type(name: str) -> tuple[str, str]:
    """An input's RTDE type; the digital output masks and levels and the analog output mask and
    type are bytes."""
    if name in INPUT_TYPES:
        return INPUT_TYPES[name]
    if name.startswith("input_int_register_"):
        return ("INT32", ">i")
    if name.startswith("input_double_register_"):
        return ("DOUBLE", ">d")
    return ("UINT8", ">B")


class URServer:
    """The controller stand-in's process; ``start()`` returns once it listens."""

    def __init__(self, host: str = "127.0.0.1", *, base_yaw: float = math.pi) -> None:
        self.host = host
        self.base_yaw = base_yaw
        self._process: Any = None
        self._shared: Any = None
        self._inputs: Any = None
        self._commands: Any = None
        self._events: dict[str, Any] = {}

    def start(self) -> None:
        """Start the server process and wait until it listens (``OSError`` if it cannot)."""
        import multiprocessing as mp

        # spawn, not fork: a forked child inherits pybullet's and OpenBLAS's state (numpy's
        # linear algebra in a forked child died of SIGFPE here)
        ctx = mp.get_context("spawn")
        self._shared = ctx.Array("d", _encode(RobotState()))
        self._inputs = ctx.Array("d", [1.0, 0.0, 0.0])
        self._commands = ctx.Queue()
        self._events = {n: ctx.Event() for n in ("ready", "failed", "stop", "freeze", "tripped")}
        self._events["drops"] = ctx.Value("i", 0)  # drop() counts up: connections older than it close
        self._process = ctx.Process(
            target=_serve,
            args=(self.host, self.base_yaw, self._shared, self._inputs, self._commands, self._events),
            name="ur-controller-stand-in",
            daemon=True,
        )
        self._process.start()
        while not (self._events["ready"].wait(0.05) or self._events["failed"].is_set()):
            if not self._process.is_alive():
                break
        if not self._events["ready"].is_set():
            self.close()
            raise OSError(f"the UR controller stand-in could not listen on {self.host}")

    def publish(self, state: RobotState) -> None:
        """The state sent from now on."""
        with self._shared.get_lock():
            self._shared[:] = _encode(state)

    def inputs(self) -> dict[str, float]:
        """What the I/O clients set last: the speed slider and the digital output bits."""
        with self._inputs.get_lock():
            return dict(zip(INPUTS, self._inputs[:], strict=True))

    def commands(self) -> list[tuple[Any, ...]]:
        """The moves and stops the control client asked for since the last call, in order."""
        out = []
        while True:
            try:
                out.append(self._commands.get_nowait())
            except queue.Empty:
                return out

    def tripped(self) -> bool:
        """True once the controller's watchdog halted the control script."""
        return bool(self._events["tripped"].is_set())

    def freeze(self) -> None:
        """Stop sending data (the connections stay open)."""
        self._events["freeze"].set()

    def resume(self) -> None:
        """Send data again after ``freeze()``."""
        self._events["freeze"].clear()

    def drop(self) -> None:
        """Close the receive streams open now: what ``RTDEReceiveInterface`` reads ends, and
        a client that connects again afterwards is served. The control client's connection is
        left open: ur_rtde 1.6.5's ``RTDEControlInterface`` crashed the process (segfault)
        whichever way it was closed after that connection had been dropped here."""
        with self._events["drops"].get_lock():
            self._events["drops"].value += 1

    def close(self) -> None:
        """Stop serving and free the ports."""
        if self._process is None:
            return
        self._events["stop"].set()
        self._process.join(timeout=2.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._process = None

    def __enter__(self) -> URServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve(
    host: str, base_yaw: float, shared: Any, inputs: Any, commands: Any, events: dict[str, Any]
) -> None:
    """The server process's entry point."""
    _Controller(host, base_yaw, shared, inputs, commands, events).run()


@dataclass
class _Script:
    """The control script's registers, as the uploaded URScript would keep them."""

    running: bool = False
    out: list[int] = field(default_factory=lambda: [0, 0, 65536])  # output int registers 0-2
    doubles: list[float] = field(default_factory=lambda: [0.0] * 6)
    executing: bool = False
    wr_count: int = 1
    op_id: int = 0
    async_op: int | None = None  # the id of the operation in progress
    watchdog: float | None = None  # s between kicks, once set
    last_kick: float = 0.0

    def write_async(self, value: int) -> None:
        """Output integer register 2, as the script's ``write_async_progress_register``."""
        self.wr_count = (self.wr_count + 1) % 128
        if value == 0:
            self.op_id = (self.op_id + 1) % 128
        reg = self.wr_count * 65536 + self.op_id * 16777216
        if value >= 0:
            reg += min(value, 32767) + 32768
        self.out[2] = reg


class _Controller:
    """Everything that runs in the server's process."""

    def __init__(
        self, host: str, base_yaw: float, shared: Any, inputs: Any, commands: Any, events: dict[str, Any]
    ) -> None:
        self.host, self.base_yaw = host, base_yaw
        self.shared, self.inputs, self.queue, self.events = shared, inputs, commands, events
        self.script = _Script()
        self.lock = threading.Lock()

    def state(self) -> RobotState:
        with self.shared.get_lock():
            return _decode(list(self.shared[:]))

    def run(self) -> None:
        parent = os.getppid()
        listeners = []
        try:
            ports = [(RTDE_PORT, self.rtde), (DASHBOARD_PORT, self.dashboard)]
            ports += [(p, self.upload) for p in SCRIPT_PORTS]
            for port, serve in ports:
                s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
                s.bind((self.host, port))
                s.listen()
                s.settimeout(0.05)
                listeners.append((s, serve))
        except OSError:
            self.events["failed"].set()
            return
        self.events["ready"].set()
        while not self.events["stop"].is_set() and os.getppid() == parent:
            for s, serve in listeners:
                try:
                    conn, _ = s.accept()
                except TimeoutError:
                    continue
                conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                threading.Thread(target=self._guard, args=(serve, conn), daemon=True).start()
        for s, _ in listeners:
            s.close()

    def _guard(self, serve: Any, conn: socket.socket) -> None:
        try:
            serve(conn)
        except (ConnectionError, OSError):
            pass
        finally:
            conn.close()

    # -- the dashboard and the script port -------------------------------------------

    def dashboard(self, conn: socket.socket) -> None:
        conn.sendall(b"Connected: Universal Robots Dashboard Server\n")
        for line in conn.makefile("rb"):
            command = line.decode(errors="replace").strip()
            if command == "running":
                answer = f"Program running: {'true' if self.script.running else 'false'}"
            elif command == "quit":
                conn.sendall(b"Disconnected\n")
                return
            else:
                answer = DASHBOARD.get(command, f"could not understand: '{command}'")
            conn.sendall(answer.encode() + b"\n")

    def upload(self, conn: socket.socket) -> None:
        conn.settimeout(0.2)
        script = b""
        with contextlib.suppress(TimeoutError):
            while not script.rstrip().endswith(b"end"):
                chunk = conn.recv(65536)
                if not chunk:
                    break
                script += chunk
        if b"def rtde_control" in script:
            with self.lock:
                s = self.script
                s.running, s.executing = True, False
                s.write_async(-1)  # reset_async_progress()
                s.out[0] = READY  # signal_ready()

    # -- RTDE ------------------------------------------------------------------------

    def dropped(self, generation: int, names: list[str]) -> bool:
        """True for a receive stream opened before the last ``drop()`` (see ``URServer.drop``)."""
        control = "output_int_register_0" in names
        return bool(names) and not control and self.events["drops"].value != generation

    def rtde(self, conn: socket.socket) -> None:
        generation = self.events["drops"].value
        names: list[str] = []
        recipes: dict[int, list[str]] = {}
        period = 1 / 125
        while not self.events["stop"].is_set():
            size, kind = struct.unpack(">HB", _read(conn, 3))
            body = _read(conn, size - 3)
            if kind == ord("V"):
                conn.sendall(_packet(b"V", b"\x01"))
            elif kind == ord("v"):
                conn.sendall(_packet(b"v", struct.pack(">4I", *CONTROLLER_VERSION)))
            elif kind == ord("O"):
                (frequency,) = struct.unpack(">d", body[:8])
                names = [n for n in body[8:].decode().split(",") if n]
                period = 1 / min(max(frequency, 1.0), 500.0)
                conn.sendall(_packet(b"O", b"\x01" + ",".join(_output_type(n)[0] for n in names).encode()))
            elif kind == ord("I"):
                recipe = len(recipes) + 1
                recipes[recipe] = [n for n in body.decode().split(",") if n]
                types = ",".join(_input_type(n)[0] for n in recipes[recipe])
                conn.sendall(_packet(b"I", bytes([recipe]) + types.encode()))
            elif kind == ord("S"):
                ok = all(_output_type(n)[0] != "NOT_FOUND" for n in names)
                conn.sendall(_packet(b"S", b"\x01" if ok else b"\x00"))
                if ok:
                    args = (conn, names, period, generation)
                    threading.Thread(target=self._stream, args=args, daemon=True).start()
            elif kind == ord("P"):
                conn.sendall(_packet(b"P", b"\x01"))
            elif kind == ord("U"):
                self._take(body, recipes)
            if self.dropped(generation, names):
                return

    def _stream(self, conn: socket.socket, names: list[str], period: float, generation: int) -> None:
        while not (self.events["stop"].wait(period) or self.dropped(generation, names)):
            now = self.state()
            self._tick_script(now)
            if self.events["freeze"].is_set():
                continue
            payload = b"\x01" + b"".join(self._value(now, n) for n in names)
            try:
                conn.sendall(_packet(b"U", payload))
            except OSError:  # the client went (the reading thread closed the socket)
                return
        with contextlib.suppress(OSError):
            conn.shutdown(socket.SHUT_RDWR)

    def _value(self, now: RobotState, name: str) -> bytes:
        s = self.script
        fmt = _output_type(name)[1]
        if name == "robot_status_bits":
            return struct.pack(fmt, 1 | (2 if s.running else 0))  # power on, program running
        if name == "runtime_state":
            return struct.pack(fmt, 2 if s.running else 1)  # PLAYING / STOPPED
        if name.startswith("output_int_register_"):
            i = int(name.rsplit("_", 1)[1])
            return struct.pack(fmt, s.out[i] if i < len(s.out) else 0)
        if name.startswith("output_double_register_"):
            i = int(name.rsplit("_", 1)[1])
            return struct.pack(fmt, s.doubles[i] if i < len(s.doubles) else 0.0)
        value = getattr(now, name)
        return struct.pack(fmt, *(value if isinstance(value, tuple) else (value,)))

    def _tick_script(self, now: RobotState) -> None:
        """What the script's threads do on their own: finish operations, trip the watchdog."""
        with self.lock:
            s = self.script
            if s.async_op is not None and now.finished_op == s.async_op:
                s.async_op = None
                s.write_async(-1)
            if s.running and s.watchdog is not None and now.timestamp - s.last_kick > s.watchdog:
                s.running = False  # rtde_set_watchdog(..., "stop"): the program is stopped
                self.events["tripped"].set()
                self.queue.put(("stop", 10.0, -1))

    def _take(self, body: bytes, recipes: dict[int, list[str]]) -> None:
        names = recipes.get(body[0], [])
        offset, ints, doubles, values = 1, [], [], {}
        for name in names:
            fmt = _input_type(name)[1]
            value = struct.unpack_from(fmt, body, offset)
            offset += struct.calcsize(fmt)
            values[name] = value[0] if len(value) == 1 else value
            if name.startswith("input_int_register_"):
                ints.append(int(value[0]))
            elif name.startswith("input_double_register_"):
                doubles.append(float(value[0]))
        if (names and names[0] == "input_int_register_23") or "speed_slider_mask" in values:
            self._io(values)
        elif names and names[0] == "input_int_register_0":
            self._command(ints, doubles)

    def _io(self, values: dict[str, Any]) -> None:
        with self.inputs.get_lock():
            if values.get("speed_slider_mask"):
                self.inputs[0] = float(values["speed_slider_fraction"])
            for i, prefix in ((1, "tool_digital_output"), (2, "standard_digital_output")):
                if f"{prefix}_mask" in values:
                    mask, level = int(values[f"{prefix}_mask"]), int(values[prefix])
                    self.inputs[i] = float((int(self.inputs[i]) & ~mask) | (level & mask))

    def _command(self, ints: list[int], doubles: list[float]) -> None:
        """One data package on the command recipes: the script's main loop, one iteration."""
        with self.lock:
            s = self.script
            s.last_kick = self.state().timestamp  # any update of input_int_register_0 kicks
            if not s.running:
                return
            cmd = ints[0]
            if cmd == 0:
                s.executing = False
                s.out[0] = READY
                return
            if cmd in REALTIME:
                s.out[0] = READY
                return
            if s.executing:
                return
            s.executing = True
            self._process(cmd, ints, doubles)
            s.out[0] = DONE

    def _process(self, cmd: int, ints: list[int], doubles: list[float]) -> None:
        s = self.script
        if cmd == MOVEJ_IK:
            self._stop_async_move()
            s.write_async(0)
            s.async_op = s.op_id
            self.queue.put(("move", tuple(doubles[:6]), doubles[6], doubles[7], s.op_id))
        elif cmd == STOPJ:
            self._stop_async_move()
            s.write_async(0)
            s.async_op = s.op_id
            self.queue.put(("stop", doubles[0], s.op_id))
        elif cmd == IK_HAS_SOLUTION:
            s.out[1] = int(self._has_solution(doubles[:6]))
        elif cmd == SET_WATCHDOG:
            s.watchdog = 1.0 / doubles[0] if doubles[0] > 0 else None
            s.last_kick = self.state().timestamp

    def _stop_async_move(self) -> None:
        s = self.script
        if s.async_op is not None:
            s.async_op = None
            s.write_async(-1)

    def _has_solution(self, pose: list[float]) -> bool:
        from ..ur import from_controller
        from .kinematics import down_rotation, solve

        target = from_controller(list(pose), self.base_yaw)
        position = np.array([target.x, target.y, target.z])
        current = np.array(self.state().actual_q)
        seeds = [current, np.array([math.atan2(target.y, target.x), -1.9, 1.9, -1.57, -1.57, 0.0])]
        return any(
            solve(position, down_rotation(yaw), seed) is not None
            for seed in seeds
            for yaw in (target.yaw, target.yaw + math.pi)
        )


__all__ = ["RTDE_PORT", "RobotState", "URServer"]
