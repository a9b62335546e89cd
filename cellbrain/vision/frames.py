"""The frame-source contract: what camera perception reads, from a simulator or a real camera.

A ``Frame`` is one camera's image at one instant: RGB, metric depth (metres along the optical
axis, 0 where unknown, ``None`` for a colour-only camera), the ``PinholeCamera`` it was taken
with and its capture time. A ``FrameSource`` delivers the frames of its cameras together, one
``Capture`` per ``read()``, until it has no more (``None``).

Sources: the simulator's renderer (``cellbrain.sim.render.SceneRenderer``), a folder of recorded
frames (:mod:`cellbrain.vision.recording`), a video file or USB camera through OpenCV and a
RealSense (:mod:`cellbrain.vision.sources`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .camera import PinholeCamera

Window = tuple[int, int, int, int]  # u0, v0, u1, v1: pixels [u0, u1) x [v0, v1)

DEPTH_UNIT = 1e-4  # metres per unit of a 16-bit depth image (0.1 mm; 6.5 m at most)


@dataclass(frozen=True)
class Frame:
    """One camera's image: RGB (H, W, 3) uint8, metric depth (H, W) float32 or ``None``."""

    rgb: NDArray[np.uint8]
    depth: NDArray[np.float32] | None
    camera: PinholeCamera
    t: float  # capture time (s, the cell's clock)
    # the robot's own pixels (H, W) bool: its model drawn at its measured joints (a robot
    # self-filter), so that nothing of the arm is taken for the scene; None: not known
    robot: NDArray[np.bool_] | None = None

    def crop(self, window: Window) -> Frame:
        """The part of this frame in ``window`` (its camera cropped to match)."""
        u0, v0, u1, v1 = window
        depth = None if self.depth is None else self.depth[v0:v1, u0:u1]
        robot = None if self.robot is None else self.robot[v0:v1, u0:u1]
        return Frame(self.rgb[v0:v1, u0:u1], depth, self.camera.crop(*window), self.t, robot)

    def scaled(self, factor: int) -> Frame:
        """This frame with ``factor`` x ``factor`` pixels merged: RGB averaged, depth sampled."""
        if factor == 1:
            return self
        import cv2

        cam = self.camera.scaled(factor)
        rgb = cv2.resize(self.rgb, (cam.width, cam.height), interpolation=cv2.INTER_AREA)
        c = factor // 2
        depth = None
        if self.depth is not None:
            depth = self.depth[c::factor, c::factor][: cam.height, : cam.width]
        robot = None
        if self.robot is not None:  # a merged pixel is the robot's if any of its pixels is
            h, w = cam.height * factor, cam.width * factor
            blocks = self.robot[:h, :w].reshape(cam.height, factor, cam.width, factor)
            robot = np.ascontiguousarray(blocks.any(axis=(1, 3)))
        return Frame(np.ascontiguousarray(rgb), depth, cam, self.t, robot)


Capture = Mapping[str, Frame]  # the frames of one instant, by camera name


@runtime_checkable
class FrameSource(Protocol):
    """Delivers frames; ``cameras`` names the cameras it has and how each is calibrated."""

    @property
    def cameras(self) -> Mapping[str, PinholeCamera]:
        """The cameras this source has, by name, as calibrated."""

    def read(self) -> Capture | None:
        """The next frames (one per camera, a camera that has none this instant left out), or
        ``None`` when the source has no more."""


@runtime_checkable
class FocusedSource(FrameSource, Protocol):
    """A source that can save work when told which pixels will be read (a renderer: pixels nobody
    reads need not be rendered at full resolution). Real cameras ignore this and deliver all."""

    def focus(self, camera: str, windows: list[Window], overview: int) -> None:
        """From now on only ``windows`` of ``camera`` are read at full resolution; the rest of
        its image is read at 1/``overview`` resolution."""


def depth_units(depth: NDArray[Any]) -> NDArray[np.uint16]:
    """Metric depth as 16-bit units of ``DEPTH_UNIT`` (0 = unknown), for lossless storage."""
    d = np.nan_to_num(np.asarray(depth, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    out: NDArray[np.uint16] = np.clip(np.round(d / DEPTH_UNIT), 0, 65535).astype(np.uint16)
    return out


def depth_metres(units: NDArray[Any], unit: float = DEPTH_UNIT) -> NDArray[np.float32]:
    """Metric depth (float32) from 16-bit units; ``depth_metres(depth_units(d))`` is the quantised ``d``."""
    out: NDArray[np.float32] = (units.astype(np.float32) * np.float32(unit)).astype(np.float32)
    return out
