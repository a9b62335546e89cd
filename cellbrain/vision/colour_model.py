"""The colour-model contract camera perception classifies pixels with, and the white balance
that makes a frame look as the calibration saw it.

Two models: ``LabModel`` (nearest colour in CIE Lab with a reject distance, the default) and
``HsvModel`` (the thesis's HSV ranges). A layout's ``perception.method`` chooses.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

Image = NDArray[Any]
TABLE_BAND = 0.004  # |height| (m) of a pixel that shows the table top
SKIN = "skin"  # the calibrated colour of the operator's hand


class ColourModel(Protocol):
    """Names the colour of each pixel."""

    method: str
    names: tuple[str, ...]

    def classify(self, rgb: Image) -> NDArray[np.int16]:
        """Index into ``names`` of each pixel's colour (H, W); -1 where it is none of them."""


def mean_colour(
    pixels: Image, model: ColourModel, allowed: Mapping[str, int], min_pixels: int = 1
) -> str | None:
    """The colour (one of ``allowed``: name -> index in ``model.names``) of the mean of those
    ``pixels`` (any shape ending in 3) that ``model`` gives one of the allowed colours; ``None``
    when fewer than ``min_pixels`` do, or their mean is none of the allowed colours.

    Where two colours are close, a surface's pixels scatter across the border between them
    (sensor noise; a bright light that saturates one towards the other); their mean is its colour.
    """
    flat = np.asarray(pixels).reshape(-1, 1, 3)
    ok = np.isin(model.classify(flat)[:, 0], list(allowed.values()))
    if int(ok.sum()) < max(1, min_pixels):
        return None
    mean = flat[ok].mean(axis=0).round().astype(np.uint8).reshape(1, 1, 3)
    index = int(model.classify(mean)[0, 0])
    name = model.names[index] if index >= 0 else None
    return name if name in allowed else None


def table_gains(
    rgb: Image, heights: NDArray[np.float64] | None, reference: tuple[float, float, float] | None
) -> NDArray[np.float32] | None:
    """Per-channel gains that give the table's median colour its calibration ``reference``
    (grey-world on the table); ``None`` when there is no reference or too little table in view."""
    if reference is None or heights is None:
        return None
    table = rgb[np.abs(heights) < TABLE_BAND]
    if len(table) < 50:
        return None
    seen = np.median(table.astype(np.float32), axis=0)
    out: NDArray[np.float32] = (np.asarray(reference, dtype=np.float32) / np.maximum(seen, 1.0)).astype(
        np.float32
    )
    return out


def apply_gains(rgb: Image, gains: NDArray[np.float32] | None) -> Image:
    """``rgb`` with per-channel ``gains`` applied (unchanged when there are none)."""
    if gains is None:
        return rgb
    out: Image = np.clip(rgb * gains, 0, 255).astype(np.uint8)
    return out


def denoise(rgb: Image) -> Image:
    """A 3x3 median (a 5x5 one loses the half-hidden blocks beside the arm, measured)."""
    import cv2

    out: Image = cv2.medianBlur(np.ascontiguousarray(rgb), 3)
    return out
