"""HSV colour ranges (OpenCV scale: H 0-180, S and V 0-255): matching, calibration, separability."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, Problem

Image = NDArray[Any]


@dataclass(frozen=True)
class HsvRange:
    """Lower and upper HSV bounds; ``h_lo > h_hi`` means the hue range wraps through 0 (reds)."""

    lo: tuple[int, int, int]
    hi: tuple[int, int, int]

    def mask(self, hsv: Image) -> NDArray[np.bool_]:
        h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
        sv = (s >= self.lo[1]) & (s <= self.hi[1]) & (v >= self.lo[2]) & (v <= self.hi[2])
        if self.lo[0] <= self.hi[0]:
            return sv & (h >= self.lo[0]) & (h <= self.hi[0])
        return sv & ((h >= self.lo[0]) | (h <= self.hi[0]))

    def as_lists(self) -> list[list[int]]:
        return [list(self.lo), list(self.hi)]


# Margins around the rendered colour: hue is stable under lighting, value is not.
H_MARGIN, S_MARGIN, V_MARGIN = 7, 45, 70
DARK = 60  # a colour whose brightest pixels are below this value is told by value alone


def fit_range(samples: Image) -> HsvRange:
    """A range covering HSV ``samples`` (N, 3) with margins; achromatic colours get the full hue range."""
    s = samples.astype(int)
    sat = np.percentile(s[:, 1], [1, 99])
    val = np.percentile(s[:, 2], [1, 99])
    lo_s, hi_s = max(0, int(sat[0]) - S_MARGIN), min(255, int(sat[1]) + S_MARGIN)
    lo_v, hi_v = max(0, int(val[0]) - V_MARGIN), min(255, int(val[1]) + V_MARGIN)
    if val[1] < DARK:  # black: hue and saturation are noise; only value tells it
        return HsvRange((0, 0, 0), (180, 255, hi_v))
    if sat[1] < 40:  # white/grey: hue is meaningless; saturation and value tell them
        return HsvRange((0, 0, lo_v), (180, hi_s, hi_v))
    # circular mean of hue (OpenCV hue is degrees / 2)
    ang = s[:, 0] * (2 * np.pi / 180)
    mean = round(float(np.angle(np.exp(1j * ang).mean())) * 180 / (2 * np.pi)) % 180
    spread = int(np.percentile(np.abs(((s[:, 0] - mean + 90) % 180) - 90), 99))
    lo_h, hi_h = (mean - spread - H_MARGIN) % 180, (mean + spread + H_MARGIN) % 180
    return HsvRange((lo_h, lo_s, lo_v), (hi_h, hi_s, hi_v))


def calibrate(samples: Mapping[str, Image], path: str = "<calibration>") -> dict[str, HsvRange]:
    """Ranges per colour from rendered pixel samples; a ``ConfigError`` if two cannot be separated.

    Colour A cannot be separated from B when more than 2 % of B's pixels fall in A's range.
    """
    ranges = {name: fit_range(px) for name, px in samples.items()}
    problems = []
    for a, ra in ranges.items():
        for b, px in samples.items():
            if a == b:
                continue
            inside = ra.mask(px[None, :, :])[0].mean()
            if inside > 0.02:
                problems.append(
                    f"colours {a!r} and {b!r} cannot be separated: {inside:.0%} of {b!r} pixels fall in "
                    f"{a!r}'s range {ra.as_lists()}; make them differ in hue or brightness in the palette"
                )
    if problems:
        raise ConfigError([Problem(path, 1, 1, m) for m in problems])
    return ranges


class HsvModel:
    """A ``ColourModel`` on the thesis's HSV ranges: a pixel takes the first range it falls in."""

    method = "hsv"

    def __init__(self, ranges: Mapping[str, HsvRange]) -> None:
        self.ranges = dict(ranges)
        self.names = tuple(self.ranges)

    def classify(self, rgb: Image, ceiling: Image | None = None) -> NDArray[np.int16]:
        """Index into ``names`` of each pixel's colour, -1 where none; a pixel with a
        ``ceiling`` (a clipped sensor) is taken at the middle of its range."""
        import cv2

        if ceiling is not None:
            rgb = ((np.asarray(rgb, np.uint16) + np.asarray(ceiling, np.uint16)) // 2).astype(np.uint8)
        hsv = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2HSV)
        out = np.full(hsv.shape[:-1], -1, dtype=np.int16)
        for i, rng in reversed(list(enumerate(self.ranges.values()))):
            out[rng.mask(hsv)] = i
        return out
