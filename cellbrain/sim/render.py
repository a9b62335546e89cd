"""Rendering the simulated cell for camera perception, with the room's imperfections.

``SceneRenderer`` is the only handle camera perception has on the simulation: a
``FrameSource`` (the core's contract, :mod:`cellbrain.vision.frames`) delivering RGB-D
frames. The realism options live here, on the scene's side: a light that differs per episode
(direction, ambient and diffuse strength), sensor noise, and the operator's other arm resting
over a signal block now and then.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import CellbrainError
from ..vision.camera import PinholeCamera
from ..vision.frames import Capture, Frame, Window, depth_metres, depth_units
from .world import SimWorld

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Realism:
    """Options that make the images harder: light changes, sensor noise, occluding arm."""

    lighting: bool = False
    noise: float = 0.0  # RGB noise standard deviation (0-255 scale)
    occlusion: bool = False

    @classmethod
    def parse(cls, text: str | None) -> Realism:
        if not text:
            return cls()
        names = {t.strip() for t in text.split(",") if t.strip()}
        unknown = names - {"lighting", "noise", "occlusion"}
        if unknown:
            raise ValueError(
                f"unknown realism option {sorted(unknown)[0]!r}; expected lighting, noise, occlusion"
            )
        return cls("lighting" in names, 20.0 if "noise" in names else 0.0, "occlusion" in names)


def check_realism(realism: str | None, perceptions: Iterable[str]) -> None:
    """Realism options must be known and apply only to camera perception (``CellbrainError``)."""
    if not realism:
        return
    if set(perceptions) != {"camera"}:
        raise CellbrainError("--realism applies to --perception camera")
    try:
        Realism.parse(realism)
    except ValueError as exc:
        raise CellbrainError(str(exc)) from None


def gl_matrices(cam: PinholeCamera) -> tuple[list[float], list[float]]:
    """(view, projection) flattened column-major, as ``getCameraImage`` takes them, rendering
    exactly ``cam``'s pixels (an off-axis frustum for a crop; no lens distortion)."""
    rot = np.asarray(cam.rotation, dtype=float)
    flip = np.diag([1.0, -1.0, -1.0])  # optical (x right, y down, z forward) -> OpenGL eye
    view = np.eye(4)
    view[:3, :3] = flip @ rot.T
    view[:3, 3] = -view[:3, :3] @ cam.eye
    w, h, n, f = cam.width, cam.height, cam.near, cam.far
    proj = np.zeros((4, 4))
    proj[0, 0], proj[0, 2] = 2 * cam.fx / w, 1 - 2 * (cam.cx + 0.5) / w
    proj[1, 1], proj[1, 2] = 2 * cam.fy / h, 2 * (cam.cy + 0.5) / h - 1
    proj[2, 2], proj[2, 3] = (f + n) / (n - f), 2 * f * n / (n - f)
    proj[3, 2] = -1
    return view.T.reshape(-1).tolist(), proj.T.reshape(-1).tolist()


def render(
    p: Any, client: int, cam: PinholeCamera, *, body: int | None = None, **light: Any
) -> tuple[NDArray[np.uint8], Array, NDArray[np.bool_] | None]:
    """RGB (H, W, 3), metric depth (H, W) of ``cam`` from pybullet's TinyRenderer, and the
    pixels of ``body`` (the robot: its model at its joints, as a self-filter draws it)."""
    view, proj = gl_matrices(cam)
    w, h = cam.width, cam.height
    _, _, rgba, buffer, seg = p.getCameraImage(
        w, h, view, proj, renderer=p.ER_TINY_RENDERER, physicsClientId=client, **light
    )
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3]
    d = np.asarray(buffer, dtype=np.float64).reshape(h, w)
    depth: Array = cam.far * cam.near / (cam.far - (cam.far - cam.near) * d)
    mask = None if body is None else np.asarray(seg, dtype=np.int32).reshape(h, w) == body
    return np.ascontiguousarray(rgb), depth, mask


class SceneRenderer:
    """A ``FrameSource`` on the pybullet scene (TinyRenderer, headless) under ``realism``.

    It delivers what a real RGB-D camera would: RGB, metric depth quantised to 0.1 mm (as a
    16-bit depth image stores it, so recorded frames replay bit for bit) and the capture time
    (the simulation's clock). Told by ``focus`` which windows perception reads, it renders
    those at full resolution and the rest of the image at a fraction of it. With
    ``self_filter`` each frame also carries the robot's own pixels (``Frame.robot``): the arm's
    model drawn at its joints, what a real cell's robot self-filter gives from the URDF and the
    measured joint angles.
    """

    def __init__(
        self,
        world: SimWorld,
        realism: Realism | None = None,
        rng: np.random.Generator | None = None,
        cameras: dict[str, PinholeCamera] | None = None,
        self_filter: bool = False,
    ):
        self.world = world
        self.self_filter = self_filter  # frames carry the robot's own pixels
        self.realism = realism or Realism()
        self.rng = rng or np.random.default_rng(0)
        self._cameras = dict(cameras if cameras is not None else world.layout.cameras)
        self._focus: dict[str, tuple[list[Window], int]] = {}
        self.light: dict[str, Any] = {}
        if self.realism.lighting:
            az = self.rng.uniform(0, 2 * math.pi)
            self.light = {
                "lightDirection": [math.cos(az), math.sin(az), self.rng.uniform(0.6, 1.5)],
                "lightAmbientCoeff": float(self.rng.uniform(0.25, 0.8)),
                "lightDiffuseCoeff": float(self.rng.uniform(0.3, 0.8)),
            }
        self._occluder = -1
        self.renders = 0
        self.pixels = 0

    @property
    def cameras(self) -> dict[str, PinholeCamera]:
        return self._cameras

    def focus(self, camera: str, windows: list[Window], overview: int) -> None:
        self._focus[camera] = (list(windows), max(1, int(overview)))

    def read(self) -> Capture:
        t = float(self.world.t)
        return {name: self.frame(name, t) for name in self._cameras}

    def frame(self, name: str, t: float | None = None) -> Frame:
        """One camera's frame now (focused windows at full resolution, the rest coarser)."""
        cam = self._cameras[name]
        when = float(self.world.t) if t is None else t
        windows, k = self._focus.get(name, ([], 1))
        if k == 1:
            rgb, depth, robot = self._render(cam)
        else:
            small_rgb, small_depth, small_robot = self._render(cam.scaled(k))
            rgb = _upsample(small_rgb, k, cam.width, cam.height)
            depth = _upsample(small_depth, k, cam.width, cam.height)
            robot = None if small_robot is None else _upsample(small_robot, k, cam.width, cam.height)
            for u0, v0, u1, v1 in windows:
                part = self._render(cam.crop(u0, v0, u1, v1))
                rgb[v0:v1, u0:u1], depth[v0:v1, u0:u1] = part[0], part[1]
                if robot is not None and part[2] is not None:
                    robot[v0:v1, u0:u1] = part[2]
        return Frame(rgb, depth_metres(depth_units(depth)), cam, when, robot)

    def _render(self, cam: PinholeCamera) -> tuple[NDArray[np.uint8], Array, NDArray[np.bool_] | None]:
        body = self.world.robot if self.self_filter and self.world.robot >= 0 else None
        rgb, depth, robot = render(self.world.p, self.world.client, cam, body=body, **self.light)
        self.renders += 1
        self.pixels += cam.width * cam.height
        if self.realism.noise > 0:
            noise = self.rng.normal(0, self.realism.noise, rgb.shape)
            rgb = np.clip(rgb.astype(np.float32) + noise, 0, 255).astype(np.uint8)
        return rgb, depth, robot

    def update(self, t: float) -> None:
        """Advance the scene's own imperfections to time ``t`` (the resting arm)."""
        if not self.realism.occlusion:
            return
        w = self.world
        if self._occluder < 0:
            vis = w.p.createVisualShape(
                w.p.GEOM_BOX,
                halfExtents=(0.05, 0.12, 0.03),
                rgbaColor=(0.25, 0.35, 0.55, 1),
                physicsClientId=w.client,
            )
            self._occluder = w.p.createMultiBody(
                0, -1, vis, basePosition=(3, 3, -1), physicsClientId=w.client
            )
        phase = int(t // 4)
        rng = np.random.default_rng([phase, 99])
        if rng.random() < 0.4:
            color = list(w.signals)[int(rng.integers(len(w.signals)))]
            x, y, _ = w.position(w.signals[color])
            w.move_body(self._occluder, (x + 0.02, y, 0.12))
        else:
            w.move_body(self._occluder, (3, 3, -1))


def _upsample(img: NDArray[Any], k: int, width: int, height: int) -> NDArray[Any]:
    """Each pixel of a 1/k image as a k x k block of a ``width`` x ``height`` one (edges repeated)."""
    big = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    pad = [(0, max(0, height - big.shape[0])), (0, max(0, width - big.shape[1]))] + [(0, 0)] * (img.ndim - 2)
    out: NDArray[Any] = np.ascontiguousarray(np.pad(big, pad, mode="edge")[:height, :width])
    return out
