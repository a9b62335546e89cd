"""The colour-model contract camera perception classifies pixels with, and the white balance
that makes a frame look as the calibration saw it.

Two models: ``LabModel`` (nearest colour in CIE Lab with a reject distance, the default) and
``HsvModel`` (the thesis's HSV ranges). A layout's ``perception.method`` chooses.

A sensor clips: under a light brighter than the calibration's, a white or yellow block reads 255
in its bright channels, and the gains that give the table its calibrated look darken those
channels to 255 x gain, a grey the block never was (measured: white read as skin, yellow as no
colour at all under ambient 0.76 + diffuse 0.77). A clipped channel says only that the value is
at least that; ``white_balance`` gives each pixel the range its true value lies in (``Balanced``:
the balanced value and a ``ceiling``), and the models classify a pixel by the colour that fits
it best anywhere in its range (a censored observation).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

Image = NDArray[Any]
TABLE_BAND = 0.004  # |height| (m) of a pixel that shows the table top
CLIPPED = 240  # a raw channel this bright may have been clipped (sensor noise spreads 255 down)
SKIN = "skin"  # the calibrated colour of the operator's hand


class ColourModel(Protocol):
    """Names the colour of each pixel."""

    method: str
    names: tuple[str, ...]

    def classify(self, rgb: Image, ceiling: Image | None = None) -> NDArray[np.int16]:
        """Index into ``names`` of each pixel's colour (H, W); -1 where it is none of them.
        With a ``ceiling`` (same shape, >= ``rgb``) a pixel's true value is anywhere between
        ``rgb`` and ``ceiling``, channel by channel (a clipped sensor)."""


@dataclass(frozen=True)
class Balanced:
    """White-balanced pixels and, where the sensor may have clipped, how bright they may truly
    be (``ceiling``; ``None`` when nothing clipped). Indexing crops both."""

    rgb: Image
    ceiling: Image | None = None

    def __getitem__(self, key: Any) -> Balanced:
        return Balanced(self.rgb[key], None if self.ceiling is None else self.ceiling[key])

    def classify(self, model: ColourModel, where: NDArray[np.bool_] | None = None) -> NDArray[np.int16]:
        """``model``'s colour of each pixel, within its range; only the pixels ``where`` says
        (those whose colour is looked at: what stands above the table) are given their range,
        the rest are taken at their value (a range costs a search)."""
        ceiling = self.ceiling
        if ceiling is not None and where is not None:
            ceiling = np.where(where[..., None], ceiling, self.rgb)
        return model.classify(self.rgb, ceiling)


def white_balance(rgb: Image, gains: NDArray[np.float32] | None) -> Balanced:
    """``rgb`` with per-channel ``gains`` applied, and the ceiling of each channel that was
    bright enough to have clipped: its true balanced value is anywhere from ``rgb x gain`` up
    to 255 (a gain below 1 darkens what was clipped; without gains nothing moves)."""
    balanced = apply_gains(rgb, gains)
    if gains is None or not (np.asarray(gains) < 1.0).any():
        return Balanced(balanced)
    open_ = (np.asarray(rgb) >= CLIPPED) & (np.asarray(gains) < 1.0)
    if not open_.any():
        return Balanced(balanced)
    ceiling: Image = np.where(open_, np.uint8(255), balanced).astype(np.uint8)
    return Balanced(balanced, ceiling)


def mean_colour(
    pixels: Image | Balanced, model: ColourModel, allowed: Mapping[str, int], min_pixels: int = 1
) -> str | None:
    """The colour (one of ``allowed``: name -> index in ``model.names``) of the mean of those
    ``pixels`` (any shape ending in 3) that ``model`` gives one of the allowed colours; ``None``
    when fewer than ``min_pixels`` do, or their mean is none of the allowed colours.

    Where two colours are close, a surface's pixels scatter across the border between them
    (sensor noise; a bright light that saturates one towards the other); their mean is its colour.
    ``Balanced`` pixels carry their ceilings (the mean's ceiling is the mean of theirs).
    """
    px = pixels if isinstance(pixels, Balanced) else Balanced(pixels)
    flat = np.asarray(px.rgb).reshape(-1, 1, 3)
    top = None if px.ceiling is None else np.asarray(px.ceiling).reshape(-1, 1, 3)
    ok = np.isin(model.classify(flat, top)[:, 0], list(allowed.values()))
    if int(ok.sum()) < max(1, min_pixels):
        return None
    mean = flat[ok].mean(axis=0).round().astype(np.uint8).reshape(1, 1, 3)
    mean_top = None if top is None else top[ok].mean(axis=0).round().astype(np.uint8).reshape(1, 1, 3)
    index = int(model.classify(mean, mean_top)[0, 0])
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
