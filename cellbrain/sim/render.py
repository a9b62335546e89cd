"""Rendering the simulated cell for camera perception, with the room's imperfections.

``SceneRenderer`` is the only handle camera perception has on the simulation: it turns a
camera into an RGB-D frame. The realism options live here, on the scene's side: a light that
differs per episode (direction, ambient and diffuse strength), sensor noise, and the
operator's other arm resting over a signal block now and then.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from ..errors import CellbrainError
from ..vision.camera import Camera
from .world import SimWorld

Frame = tuple[NDArray[np.uint8], NDArray[np.float64]]


class Renderer(Protocol):
    """Turns a camera (or a crop of one) into an RGB image and a depth buffer."""

    def render(self, camera: Camera) -> Frame:
        """RGB (H, W, 3) uint8 and the depth buffer (H, W) in 0..1."""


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


class SceneRenderer:
    """Renders the pybullet scene with pybullet's TinyRenderer (headless) under ``realism``."""

    def __init__(
        self, world: SimWorld, realism: Realism | None = None, rng: np.random.Generator | None = None
    ):
        self.world = world
        self.realism = realism or Realism()
        self.rng = rng or np.random.default_rng(0)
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

    def render(self, camera: Camera) -> Frame:
        rgb, depth = camera.render(self.world.p, self.world.client, **self.light)
        self.renders += 1
        self.pixels += camera.width * camera.height
        if self.realism.noise > 0:
            noise = self.rng.normal(0, self.realism.noise, rgb.shape)
            rgb = np.clip(rgb.astype(np.float32) + noise, 0, 255).astype(np.uint8)
        return rgb, depth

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
