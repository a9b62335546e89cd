"""A loopback RTDE server: a UR controller's port 30004 for ur_rtde's receive and I/O clients.

It speaks RTDE protocol version 2 as UR documents it (a 3-byte header: big-endian uint16
size and a uint8 type; requests ``V`` protocol version, ``v`` controller version, ``O``
output setup, ``I`` input setup, ``S`` start and ``P`` pause; ``U`` data packages both
ways), so the real ``RTDEReceiveInterface`` connects, negotiates and parses the simulated
robot's state exactly as it would a controller's, and the real ``RTDEIOInterface``'s speed
slider and digital outputs arrive here as they would there. It serves the outputs in
``TYPES`` (those ``cellbrain.ur.RECEIVE_VARIABLES`` asks for). The control interface (its
dashboard and script connections, and the URScript program that answers its commands) is
not emulated: see ``cellbrain.sim.ur_standin``.

The served state is a snapshot the owner sets with ``publish()``; the server runs in its own
process and never touches pybullet. ``drop()`` closes the streaming connections (what a
receive client reads ends); ``freeze()`` keeps them open and stops sending (a hung
controller).
"""

from __future__ import annotations

import os
import socket
import struct
import threading
from dataclasses import dataclass
from typing import Any

from ..logs import get_logger

log = get_logger("cellbrain.sim.rtde_server")
PORT = 30004
TYPES = {
    "timestamp": ("DOUBLE", ">d"),
    "actual_TCP_pose": ("VECTOR6D", ">6d"),
    "actual_TCP_speed": ("VECTOR6D", ">6d"),
    "robot_mode": ("INT32", ">i"),
    "safety_mode": ("INT32", ">i"),
    "safety_status_bits": ("UINT32", ">I"),
    "runtime_state": ("UINT32", ">I"),
}
INPUT_TYPES = {  # what an input recipe may name (RTDEIOInterface's recipes), and its encoding
    "speed_slider_mask": ("UINT32", ">I"),
    "speed_slider_fraction": ("DOUBLE", ">d"),
    "standard_analog_output_0": ("DOUBLE", ">d"),
    "standard_analog_output_1": ("DOUBLE", ">d"),
}
INPUTS = ("speed_slider_fraction", "tool_digital_output", "standard_digital_output")
CONTROLLER_VERSION = (5, 11, 0, 0)  # an e-Series controller (the client then asks for 500 Hz)


@dataclass(frozen=True)
class RobotState:
    """One sample of what the controller reports."""

    timestamp: float = 0.0
    actual_TCP_pose: tuple[float, ...] = (0.0,) * 6
    actual_TCP_speed: tuple[float, ...] = (0.0,) * 6
    robot_mode: int = 7  # RUNNING
    safety_mode: int = 1  # NORMAL
    safety_status_bits: int = 1  # bit 0: normal mode
    runtime_state: int = 2  # PLAYING


def _input_type(name: str) -> tuple[str, str]:
    if name in INPUT_TYPES:
        return INPUT_TYPES[name]
    if name.startswith("input_int_register_"):
        return ("INT32", ">i")
    if name.startswith("input_double_register_"):
        return ("DOUBLE", ">d")
    return ("UINT8", ">B")  # the digital output masks and levels, the analog output mask and type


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


FIELDS = ("timestamp", *(f"pose{i}" for i in range(6)), *(f"speed{i}" for i in range(6)))
FIELDS += ("robot_mode", "safety_mode", "safety_status_bits", "runtime_state")


def _encode(state: RobotState) -> list[float]:
    return [
        state.timestamp,
        *state.actual_TCP_pose,
        *state.actual_TCP_speed,
        state.robot_mode,
        state.safety_mode,
        state.safety_status_bits,
        state.runtime_state,
    ]


def _decode(values: list[float]) -> RobotState:
    return RobotState(
        values[0],
        tuple(values[1:7]),
        tuple(values[7:13]),
        int(values[13]),
        int(values[14]),
        int(values[15]),
        int(values[16]),
    )


class RTDEServer:
    """Serves ``publish()``ed states on ``host:PORT`` from a child process.

    ur_rtde's constructors hold Python's GIL while they wait for the controller's answers,
    so the server cannot be a thread of the process that builds the client: it runs in its
    own (spawned) process and reads the state from shared memory. ``start()`` returns once
    it listens (``OSError`` naming the address if it cannot); ``close()`` ends it.
    """

    def __init__(self, host: str = "127.0.0.1", port: int = PORT) -> None:
        self.host = host
        self.port = port
        self._process: Any = None
        self._shared: Any = None
        self._events: dict[str, Any] = {}
        self._connections: Any = None
        self._inputs: Any = None

    def start(self) -> None:
        """Spawn the server and wait until it listens."""
        import multiprocessing as mp

        ctx = mp.get_context("fork")  # spawn would re-run the parent's main module
        self._shared = ctx.Array("d", _encode(RobotState()))
        self._events = {name: ctx.Event() for name in ("ready", "failed", "stop", "freeze", "drop")}
        self._connections = ctx.Value("i", 0)
        self._inputs = ctx.Array("d", [1.0, 0.0, 0.0])  # INPUTS, as the clients last set them
        self._process = ctx.Process(
            target=_serve_forever,
            args=(self.host, self.port, self._shared, self._events, self._connections, self._inputs),
            name="rtde-server",
            daemon=True,
        )
        self._process.start()
        while not (self._events["ready"].wait(0.05) or self._events["failed"].is_set()):
            if not self._process.is_alive():
                break
        if not self._events["ready"].is_set():
            self.close()
            raise OSError(f"the RTDE stand-in could not listen on {self.host}:{self.port}")

    def publish(self, state: RobotState) -> None:
        """The state sent from now on."""
        with self._shared.get_lock():
            self._shared[:] = _encode(state)

    def inputs(self) -> dict[str, float]:
        """What the clients set last: the speed slider fraction and the digital output bits."""
        with self._inputs.get_lock():
            return dict(zip(INPUTS, self._inputs[:], strict=True))

    @property
    def connections(self) -> int:
        """Clients that completed the handshake and are being served."""
        return int(self._connections.value) if self._connections is not None else 0

    def freeze(self) -> None:
        """Stop sending (the connections stay open)."""
        self._events["freeze"].set()

    def drop(self) -> None:
        """Close the streaming connections (the receive interfaces'); a client that only sends
        (the I/O interface) keeps its socket: ur_rtde 1.6.5 aborts the process when an
        ``RTDEIOInterface`` whose connection was closed under it is destroyed."""
        self._events["drop"].set()

    def close(self) -> None:
        """Stop serving and free the port."""
        if self._process is None:
            return
        self._events["stop"].set()
        self._process.join(timeout=2.0)
        if self._process.is_alive():
            self._process.kill()
            self._process.join()
        self._process = None

    def __enter__(self) -> RTDEServer:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _serve_forever(
    host: str, port: int, shared: Any, events: dict[str, Any], connections: Any, inputs: Any
) -> None:
    """The child process: accept clients and serve each in a thread until ``stop`` (or until
    its parent is gone: a killed test run leaves no server behind)."""
    parent = os.getppid()
    listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        listener.bind((host, port))
    except OSError:
        events["failed"].set()
        return
    listener.listen()
    listener.settimeout(0.05)
    events["ready"].set()

    def state() -> RobotState:
        with shared.get_lock():
            return _decode(list(shared[:]))

    while not events["stop"].is_set() and os.getppid() == parent:
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        threading.Thread(
            target=_serve, args=(conn, state, events, connections, inputs), name="rtde-client", daemon=True
        ).start()
    listener.close()


def _serve(conn: socket.socket, state: Any, events: dict[str, Any], connections: Any, inputs: Any) -> None:
    """One client: the handshake, then data packages until it goes or the server stops."""
    names: list[str] = []
    recipes: dict[int, list[str]] = {}  # input recipes by id
    period = 1 / 125
    try:
        while not events["stop"].is_set():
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
                types = ",".join(TYPES[n][0] if n in TYPES else "NOT_FOUND" for n in names)
                conn.sendall(_packet(b"O", b"\x01" + types.encode()))
            elif kind == ord("I"):
                recipe = len(recipes) + 1
                recipes[recipe] = [n for n in body.decode().split(",") if n]
                types = ",".join(_input_type(n)[0] for n in recipes[recipe])
                conn.sendall(_packet(b"I", bytes([recipe]) + types.encode()))
            elif kind == ord("U"):
                _take_inputs(body, recipes, inputs)
            elif kind == ord("S"):
                ok = all(n in TYPES for n in names)
                conn.sendall(_packet(b"S", b"\x01" if ok else b"\x00"))
                if ok:
                    with connections.get_lock():
                        connections.value += 1
                    _stream(conn, names, period, state, events)
                    return
            elif kind == ord("P"):
                conn.sendall(_packet(b"P", b"\x01"))
    except (ConnectionError, OSError):
        pass
    finally:
        conn.close()


def _take_inputs(body: bytes, recipes: dict[int, list[str]], inputs: Any) -> None:
    """Decode a client's data package by its recipe and keep the inputs the stand-in reads."""
    names = recipes.get(body[0], [])
    offset, values = 1, {}
    for name in names:
        fmt = _input_type(name)[1]
        (values[name],) = struct.unpack_from(fmt, body, offset)
        offset += struct.calcsize(fmt)
    with inputs.get_lock():
        if values.get("speed_slider_mask"):
            inputs[0] = float(values["speed_slider_fraction"])
        for i, (mask, level) in enumerate(
            (
                ("tool_digital_output_mask", "tool_digital_output"),
                ("standard_digital_output_mask", "standard_digital_output"),
            ),
            start=1,
        ):
            if mask in values:
                bits = int(inputs[i])
                bits = (bits & ~values[mask]) | (values[level] & values[mask])
                inputs[i] = float(bits)


def _stream(conn: socket.socket, names: list[str], period: float, state: Any, events: dict[str, Any]) -> None:
    while not (events["stop"].wait(period) or events["drop"].is_set()):
        if events["freeze"].is_set():
            continue
        now = state()
        payload = b"\x01" + b"".join(struct.pack(TYPES[n][1], *_values(now, n)) for n in names)
        conn.sendall(_packet(b"U", payload))


def _values(state: RobotState, name: str) -> tuple[float | int, ...]:
    value = getattr(state, name)
    return tuple(value) if isinstance(value, tuple) else (value,)


__all__ = ["PORT", "TYPES", "RTDEServer", "RobotState"]
