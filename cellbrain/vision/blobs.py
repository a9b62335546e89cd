"""Block detection as in the thesis: HSV ranges, morphological close, connected components."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .camera import Camera
from .colors import HsvRange


@dataclass(frozen=True)
class Blob:
    color: str
    area: int
    u: float
    v: float
    x: float  # world position of the blob's centre (on the block's top face)
    y: float
    z: float


def segment(
    rgb: NDArray[Any],
    heights: NDArray[np.float64],
    ranges: Mapping[str, HsvRange],
    camera: Camera,
    *,
    band: tuple[float, float],
    min_area: int,
    kernel: int = 3,
    offset: tuple[int, int] = (0, 0),
) -> list[Blob]:
    """Blobs of each colour whose pixels lie ``band`` metres above the table.

    ``offset`` is the (u, v) of the images' top-left pixel when they are a crop of the frame.

    The height band (from the depth image) keeps out the table, the handover mats, the arm and
    the operator, which a colour threshold alone would confuse with blocks.
    """
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    in_band = (heights >= band[0]) & (heights <= band[1])
    close = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel, kernel))
    blobs: list[Blob] = []
    for color, rng in ranges.items():
        mask = cv2.morphologyEx((rng.mask(hsv) & in_band).astype(np.uint8), cv2.MORPH_CLOSE, close)
        n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        for i in range(1, n):
            area = int(stats[i, cv2.CC_STAT_AREA])
            if area < min_area:
                continue
            u, v = centroids[i]
            z = float(heights[round(v), round(u)])
            u, v = u + offset[0], v + offset[1]
            blobs.append(Blob(color, area, float(u), float(v), *_on_plane(camera, u, v, z)))
    return blobs


def _on_plane(camera: Camera, u: float, v: float, z: float) -> tuple[float, float, float]:
    """The world point seen at pixel (u, v) on the horizontal plane at height z."""
    eye = np.asarray(camera.spec.eye)
    far = camera.unproject(np.array([u]), np.array([v]), np.array([1.0]))[0]
    ray = far - eye
    t = (z - eye[2]) / ray[2]
    p = eye + t * ray
    return float(p[0]), float(p[1]), z


def coverage(
    hsv: NDArray[Any],
    heights: NDArray[np.float64],
    rng: HsvRange,
    window: tuple[int, int, int, int],
    band: tuple[float, float],
) -> float:
    """Fraction of a pixel window (u0, v0, u1, v1) showing the colour at the expected height."""
    u0, v0, u1, v1 = window
    patch, hp = hsv[v0:v1, u0:u1], heights[v0:v1, u0:u1]
    if patch.size == 0:
        return 0.0
    ok = rng.mask(patch) & (hp >= band[0]) & (hp <= band[1])
    return float(ok.mean())
