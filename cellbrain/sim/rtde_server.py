"""A loopback RTDE server: what a UR controller's port 30004 sends to ``RTDEReceiveInterface``.

It speaks RTDE protocol version 2 as UR documents it (a 3-byte header: big-endian uint16
size and a uint8 type; requests ``V`` protocol version, ``v`` controller version, ``O``
output setup, ``S`` start and ``P`` pause; then ``U`` data packages at the requested
frequency), so the real ur_rtde receive client connects to it, negotiates, and parses the
simulated robot's state exactly as it would a controller's. It serves the variables in
``TYPES`` (those ``cellbrain.ur.RECEIVE_VARIABLES`` asks for); input recipes and the
controller's script are not emulated (see ``cellbrain.sim.ur_standin``).

The served state is a snapshot the owner sets with ``publish()``; the server runs in its own
process and never touches pybullet. ``drop()`` closes every connection (a pulled
cable); ``freeze()`` keeps them open and stops sending (a hung controller).
"""

from __future__ import annotations

import contextlib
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

    def start(self) -> None:
        """Spawn the server and wait until it listens."""
        import multiprocessing as mp

        ctx = mp.get_context("fork")  # spawn would re-run the parent's main module
        self._shared = ctx.Array("d", _encode(RobotState()))
        self._events = {name: ctx.Event() for name in ("ready", "failed", "stop", "freeze", "drop")}
        self._connections = ctx.Value("i", 0)
        self._process = ctx.Process(
            target=_serve_forever,
            args=(self.host, self.port, self._shared, self._events, self._connections),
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

    @property
    def connections(self) -> int:
        """Clients that completed the handshake and are being served."""
        return int(self._connections.value) if self._connections is not None else 0

    def freeze(self) -> None:
        """Stop sending (the connections stay open)."""
        self._events["freeze"].set()

    def drop(self) -> None:
        """Close every client connection."""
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


def _serve_forever(host: str, port: int, shared: Any, events: dict[str, Any], connections: Any) -> None:
    """The child process: accept clients and serve each in a thread until ``stop``."""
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
    conns: list[socket.socket] = []

    def state() -> RobotState:
        with shared.get_lock():
            return _decode(list(shared[:]))

    while not events["stop"].is_set():
        if events["drop"].is_set():
            for conn in conns:
                with contextlib.suppress(OSError):
                    conn.shutdown(socket.SHUT_RDWR)
                conn.close()
            conns.clear()
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            continue
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conns.append(conn)
        threading.Thread(
            target=_serve, args=(conn, state, events, connections), name="rtde-client", daemon=True
        ).start()
    listener.close()


def _serve(conn: socket.socket, state: Any, events: dict[str, Any], connections: Any) -> None:
    """One client: the handshake, then data packages until it goes or the server stops."""
    names: list[str] = []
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
                conn.sendall(_packet(b"I", b"\x01NOT_FOUND"))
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
