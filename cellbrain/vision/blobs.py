"""Block detection as in the thesis, on a colour-label image: per colour a mask kept to the
expected heights, a morphological close, connected components."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .camera import PinholeCamera

Heights = NDArray[np.float64] | None  # None: a colour-only camera, heights unknown


@dataclass(frozen=True)
class Blob:
    color: str
    area: int
    u: float  # pixel of the blob's centre in the whole frame
    v: float
    x: float  # cell position of the blob's centre (on the block's top face)
    y: float
    z: float


def in_band(heights: Heights, band: tuple[float, float], shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Pixels whose height is inside ``band``; all of them when heights are unknown."""
    if heights is None:
        return np.ones(shape, dtype=bool)
    out: NDArray[np.bool_] = (heights >= band[0]) & (heights <= band[1])
    return out


def segment(
    labels: NDArray[np.int16],
    colours: Mapping[str, int],
    heights: Heights,
    camera: PinholeCamera,
    *,
    band: tuple[float, float],
    min_area: int,
    top: float,
    kernel: int = 3,
    offset: tuple[int, int] = (0, 0),
) -> list[Blob]:
    """Blobs of each colour (name -> label index) whose pixels lie ``band`` metres above the table.

    ``camera`` is the camera of these pixels (a crop's); ``offset`` is their top-left pixel in the
    whole frame. ``top`` is the height assumed for a blob when heights are unknown.

    The height band (from the depth image) keeps out the table, the handover mats, the arm and
    the operator, which colour alone would confuse with blocks.
    """
    keep = in_band(heights, band, labels.shape)
    close = cv2.getStructuringElement(cv2.MORPH_RECT, (kernel, kernel))
    blobs: list[Blob] = []
    for color, index in colours.items():
        mask = cv2.morphologyEx(((labels == index) & keep).astype(np.uint8), cv2.MORPH_CLOSE, close)
        n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        for i in range(1, n):
            area = int(stats[i, cv2.CC_STAT_AREA])
            if area < min_area:
                continue
            u, v = (float(c) for c in centroids[i])
            z = top if heights is None else float(heights[round(v), round(u)])
            x, y, _ = camera.on_plane(u, v, z)
            blobs.append(Blob(color, area, u + offset[0], v + offset[1], x, y, z))
    return blobs


def one_per_block(blobs: list[Blob], size: float) -> list[Blob]:
    """The blobs with each block's colour once: of blobs whose centres lie closer than half a
    block's ``size`` (m), the largest. A block has one colour; a patch of its face read as a
    close colour (a yellow block's shaded edge as gold) is part of it, not another block."""
    kept: list[Blob] = []
    for blob in sorted(blobs, key=lambda b: -b.area):
        if all(math.hypot(blob.x - k.x, blob.y - k.y) >= size / 2 for k in kept):
            kept.append(blob)
    return kept


def coverage(
    labels: NDArray[np.int16],
    index: int,
    heights: Heights,
    window: tuple[int, int, int, int],
    band: tuple[float, float],
) -> float:
    """Fraction of a pixel window (u0, v0, u1, v1) showing the colour at the expected height."""
    u0, v0, u1, v1 = window
    patch = labels[v0:v1, u0:u1]
    if patch.size == 0:
        return 0.0
    hp = None if heights is None else heights[v0:v1, u0:u1]
    ok = (patch == index) & in_band(hp, band, patch.shape)
    return float(ok.mean())
