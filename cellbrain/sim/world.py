"""The pybullet scene: table, UR10e, blocks, signal blocks, handover tables, the operator."""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..arm import Pose
from ..assets import asset
from ..errors import CellRuntimeError
from ..flags import FlagSet
from ..layout import HANDOVER_HALF, Layout
from ..workspace import Workspace

PHYSICS_HZ = 240
PHYSICS_MODES = ("physics", "kinematic")
TOL = 0.02  # a block within this of a place is in it (m)
RESTING_BELOW = 0.06  # a block centre lower than this lies on the table (m)


@contextlib.contextmanager
def quiet_stdout() -> Iterator[None]:
    """Silence C-level prints (pybullet's banner and URDF warnings would corrupt --json output)."""
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no stdout to protect
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    libc = _libc()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        if libc is not None:
            libc.fflush(None)
        for target, fd in zip((1, 2), saved, strict=True):
            os.dup2(fd, target)
            os.close(fd)
        os.close(devnull)


def _libc() -> Any:
    try:
        return ctypes.CDLL(None)
    except OSError:  # pragma: no cover
        return None


def import_pybullet() -> Any:
    """pybullet, imported lazily and without its build-time banner."""
    with quiet_stdout():
        import pybullet

    return pybullet


@dataclass
class Block:
    """A big block: its id, colour, own stock slot and pybullet body."""

    name: str
    color: str
    slot: Pose
    body: int = -1


def gui_unavailable() -> str | None:
    """Why pybullet's window cannot open here, or ``None``. Without an X display pybullet's GUI
    ends the whole process (exit 1, its message on the C stdout the world diverts), so the
    display is opened (and closed) first, as pybullet would open it."""
    if not sys.platform.startswith("linux"):
        return None
    fix = "run without --gui, under xvfb-run, or record the episode (--record DIR)"
    display = os.environ.get("DISPLAY")
    if not display:
        return f"--gui needs a display and DISPLAY is not set: {fix}"
    import ctypes.util

    try:
        x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    except OSError:
        return f"--gui needs libX11, which is not installed: {fix}"
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = x11.XOpenDisplay(display.encode())
    if not handle:
        return f"--gui cannot open the X display {display!r}: {fix}"
    x11.XCloseDisplay(handle)
    return None


class SimWorld:
    """Builds and steps the scene. Construct offline; ``setup()`` connects to pybullet.

    ``physics="kinematic"`` never steps the dynamics: time advances, bodies are where they were
    last put (``move_body``), and their positions are kept here, not asked of pybullet.
    """

    def __init__(
        self, layout: Layout, flags: FlagSet, *, gui: bool = False, physics: str = "physics"
    ) -> None:
        if physics not in PHYSICS_MODES:
            raise ValueError(f"physics must be one of {', '.join(PHYSICS_MODES)}, not {physics!r}")
        self.layout = layout
        self.flags = flags
        self.gui = gui
        self.kinematic = physics == "kinematic"
        self._positions: dict[int, tuple[float, float, float]] = {}  # kinematic: where each block is
        self.placements = 0
        self.workspace: Workspace = layout.workspace(flags)
        self.blocks: dict[str, Block] = {
            s.block: Block(s.block, s.color, s.pose) for s in self.workspace.slots
        }
        self.signals: dict[str, int] = {}
        self.p: Any = None
        self.client = -1
        self.robot = -1
        self.body = -1
        self.hand = -1
        self.steps = 0
        self._saved_stdout: tuple[Any, int] | None = None

    @property
    def t(self) -> float:
        return self.steps / PHYSICS_HZ

    def now(self) -> float:
        """Simulated seconds since the scene was built (the cell's clock)."""
        return self.t

    def setup(self) -> None:
        if self.gui and (why := gui_unavailable()) is not None:
            raise CellRuntimeError(why)
        p = self.p = import_pybullet()
        if self.gui:
            self._divert_c_stdout()
        with quiet_stdout():
            self.client = p.connect(p.GUI if self.gui else p.DIRECT)
        if self.client < 0:
            raise CellRuntimeError(
                "could not connect to pybullet" + (" (no display for --gui?)" if self.gui else "")
            )
        self.reset()

    def reset(self) -> None:
        """Rebuild the scene from scratch (deterministic: no state carried between episodes)."""
        p, c = self.p, self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(1 / PHYSICS_HZ, physicsClientId=c)
        p.setPhysicsEngineParameter(
            numSolverIterations=50, deterministicOverlappingPairs=1, physicsClientId=c
        )
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
            p.resetDebugVisualizerCamera(2.2, 120, -40, [0.4, 0.2, 0.0], physicsClientId=c)
        lay = self.layout
        (cx, cy), (sx, sy), th = lay.table_center, lay.table_size, lay.table_thickness
        self.table = self._box((sx / 2, sy / 2, th / 2), (cx, cy, -th / 2), (0.55, 0.42, 0.30), mass=0)
        with quiet_stdout():
            self.robot = p.loadURDF(
                str(asset("sim", "ur10e.urdf")),
                useFixedBase=True,
                flags=p.URDF_USE_INERTIA_FROM_FILE,
                physicsClientId=c,
            )
        s = lay.block_size / 2
        for block in self.blocks.values():
            block.body = self._box(
                (s, s, s),
                (block.slot.x, block.slot.y, block.slot.z),
                lay.color(block.color),
                mass=lay.block_mass,
            )
            p.changeDynamics(block.body, -1, lateralFriction=0.8, physicsClientId=c)
        self._positions = {b.body: (b.slot.x, b.slot.y, b.slot.z) for b in self.blocks.values()}
        self.placements += 1  # kinematic: bumped whenever blocks are put somewhere (never reset)
        ss = lay.signal_size / 2
        self.signals = {}
        for i, color in enumerate(lay.signal_colors(self.flags)):
            x, y, z = lay.signal_position(i)
            self.signals[color] = self._box((ss, ss, ss), (x, y, z), lay.color(color), mass=0)
        for x, y in lay.handover.values():
            half = (HANDOVER_HALF, HANDOVER_HALF, 0.002)
            self._box(half, (x, y, 0.001), (0.85, 0.85, 0.8), mass=0, collide=False)
        fx, fy = lay.flag_area
        self._box((0.05, 0.12, 0.001), (fx, fy, 0.001), (0.3, 0.3, 0.3), mass=0, collide=False)
        ox, oy = lay.operator["right"]
        self.body = self._box(
            (0.12, 0.2, 0.45), (ox + 0.05, oy, 0.45), (0.25, 0.35, 0.55), mass=0, collide=False
        )
        hand = p.createVisualShape(
            p.GEOM_SPHERE, radius=0.045, rgbaColor=(0.93, 0.75, 0.62, 1), physicsClientId=c
        )
        hx, hy, hz = lay.hand_rest
        self.hand = p.createMultiBody(0, -1, hand, basePosition=(ox - hx, oy + hy, hz), physicsClientId=c)
        self.steps = 0

    def _box(
        self,
        half: tuple[float, float, float],
        pos: tuple[float, float, float],
        rgb: tuple[float, float, float],
        *,
        mass: float,
        collide: bool = True,
    ) -> int:
        p, c = self.p, self.client
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=c) if collide else -1
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=(*rgb, 1), physicsClientId=c)
        return int(p.createMultiBody(mass, col, vis, basePosition=pos, physicsClientId=c))

    def step(self) -> None:
        """One physics step (kinematic: time advances, nothing moves by itself)."""
        if not self.kinematic:
            self.p.stepSimulation(physicsClientId=self.client)
        self.steps += 1

    def advance(self, steps: int) -> None:
        """Advance the clock ``steps`` physics steps at once (kinematic mode only)."""
        assert self.kinematic, "advance() skips the dynamics: kinematic mode only"
        self.steps += steps

    def _divert_c_stdout(self) -> None:
        """The GUI's render thread prints to stdout at any time: send C-level output to stderr,
        keep Python's ``sys.stdout`` on the real stdout (so ``--json`` stays clean)."""
        sys.stdout.flush()
        self._saved_stdout = (sys.stdout, os.dup(1))
        sys.stdout = os.fdopen(os.dup(1), "w", buffering=1)
        os.dup2(2, 1)

    def close(self) -> None:
        if self.p is not None and self.client >= 0:
            with contextlib.suppress(Exception), quiet_stdout():
                self.p.disconnect(physicsClientId=self.client)
            self.client = -1
        saved = self._saved_stdout
        if saved is not None:
            sys.stdout.flush()
            os.dup2(saved[1], 1)
            os.close(saved[1])
            sys.stdout.close()
            sys.stdout = saved[0]
            self._saved_stdout = None

    # -- where things are ---------------------------------------------------------------

    def position(self, body: int) -> tuple[float, float, float]:
        if self.kinematic:
            known = self._positions.get(body)
            if known is not None:
                return known
        pos, _ = self.p.getBasePositionAndOrientation(body, physicsClientId=self.client)
        return (float(pos[0]), float(pos[1]), float(pos[2]))

    def move_body(self, body: int, pos: tuple[float, float, float], yaw: float = 0.0) -> None:
        orn = self.p.getQuaternionFromEuler((0, 0, yaw))
        self.place_body(body, pos, orn)

    def place_body(
        self, body: int, pos: Sequence[float], orientation: Sequence[float] = (0.0, 0.0, 0.0, 1.0)
    ) -> None:
        """Put ``body`` at ``pos`` with the quaternion ``orientation``, at rest."""
        c = self.client
        self.p.resetBasePositionAndOrientation(body, pos, orientation, physicsClientId=c)
        if body in self._positions:
            self._positions[body] = (float(pos[0]), float(pos[1]), float(pos[2]))
            self.placements += 1
        if not self.kinematic:
            self.p.resetBaseVelocity(body, (0, 0, 0), (0, 0, 0), physicsClientId=c)

    def support_height(self, body: int, x: float, y: float, z: float) -> float:
        """The height a block released at (x, y, z) comes to rest on: the table, a block below it,
        or the floor."""
        lay = self.layout
        (cx, cy), (sx, sy) = lay.table_center, lay.table_size
        if abs(x - cx) > sx / 2 or abs(y - cy) > sy / 2:
            return -1.0  # off the table: it falls
        size = lay.block_size
        tops = [
            oz + size / 2
            for other, (ox, oy, oz) in self._positions.items()
            if other != body and oz < z and abs(ox - x) < size and abs(oy - y) < size
        ]
        return max([0.0, *tops])

    def set_kinematic(self, body: int, kinematic: bool) -> None:
        """Mass 0 while a hand carries a block (so it does not fall between updates)."""
        if self.kinematic:
            return
        mass = 0.0 if kinematic else self.layout.block_mass
        self.p.changeDynamics(body, -1, mass=mass, physicsClientId=self.client)

    def at(self, block: str, pose: Pose | tuple[float, float, float], tol: float = TOL) -> bool:
        x, y, z = self.position(self.blocks[block].body)
        px, py, pz = (pose.x, pose.y, pose.z) if isinstance(pose, Pose) else pose
        return (x - px) ** 2 + (y - py) ** 2 + (z - pz) ** 2 < tol * tol

    def handover_side(self, pos: tuple[float, float, float], *, resting: bool = True) -> str | None:
        """The handover mat under ``pos`` (and, if ``resting``, low enough to lie on it), if any."""
        x, y, z = pos
        if resting and z >= RESTING_BELOW:
            return None
        for side, (hx, hy) in self.layout.handover.items():
            if abs(x - hx) < HANDOVER_HALF and abs(y - hy) < HANDOVER_HALF:
                return side
        return None

    def in_stock(self, block: str) -> bool:
        return self.at(block, self.blocks[block].slot)
