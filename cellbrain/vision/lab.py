"""Colours told apart in CIE Lab: the most likely calibrated colour, within a reject distance.

Disjoint HSV boxes cannot hold close pairs (gold and yellow, red and orange, dark and light blue
under warm light): the box one colour needs under changing light swallows its neighbour. Here
each colour is a Gaussian in CIE L*a*b*: the mean and covariance of its calibration pixels, taken
under the calibration light and under random lights with sensor noise (so a colour's spread is
the room's, direction by direction: light moves lightness far more than hue). A pixel takes the
colour of highest likelihood (Mahalanobis distance plus the log-determinant, as quadratic
discriminant analysis does), and only if it lies within ``REJECT`` standard deviations of it;
everything else (the arm, clothes, shadows) is no colour at all. A pixel whose sensor may have
clipped (a ``ceiling`` above its value, :func:`~cellbrain.vision.colour_model.white_balance`) is
measured against each colour at the value in its range that fits that colour best.

Calibration measures every pair: the share of one colour's pixels taken for the other
(``overlap``) and the ΔE between their centres; only pairs that really overlap are refused.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, Problem

Image = NDArray[Any]
Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
MIN_SPREAD = 2.0  # ΔE: no colour's standard deviation is narrower than this along any axis
REJECT = 5.0  # Mahalanobis distance beyond which a pixel is none of the colours
MAX_OVERLAP = 0.02  # share of a colour's pixels taken for another that makes the pair inseparable
LEVELS = 6  # values tried across a clipped channel's range (a step of about 2 standard deviations)
CHUNK = 4096  # clipped pixels measured at once


@dataclass(frozen=True)
class LabColour:
    """A colour's centre (L*, a*, b*) and covariance (ΔE², how it spreads under the room's light)."""

    centre: tuple[float, float, float]
    covariance: Matrix3

    def describe(self) -> dict[str, Any]:
        """The colour as the layout file writes it."""
        return {
            "centre": [round(c, 2) for c in self.centre],
            "covariance": [[round(c, 3) for c in row] for row in self.covariance],
        }


def to_lab(rgb: Image) -> NDArray[np.float32]:
    """CIE L*a*b* (L 0-100) of RGB uint8 pixels (any shape ending in 3)."""
    import cv2

    flat = np.ascontiguousarray(rgb, dtype=np.uint8).reshape(-1, 1, 3)
    lab = cv2.cvtColor((flat / np.float32(255.0)).astype(np.float32), cv2.COLOR_RGB2Lab)
    out: NDArray[np.float32] = np.asarray(lab, dtype=np.float32).reshape(*np.shape(rgb)[:-1], 3)
    return out


class LabModel:
    """A ``ColourModel``: each pixel gets its most likely colour within ``REJECT``, or -1."""

    method = "lab"

    def __init__(self, colours: Mapping[str, LabColour]) -> None:
        self.colours = dict(colours)
        self.names = tuple(self.colours)
        self._centres = np.array([c.centre for c in self.colours.values()], dtype=np.float32).reshape(-1, 3)
        covs = np.array([c.covariance for c in self.colours.values()], dtype=np.float64).reshape(-1, 3, 3)
        self._logdet = np.array([np.log(np.linalg.det(c)) for c in covs], dtype=np.float32)
        # d²_k(x) = xᵀ A_k x - 2 (A_k μ_k)ᵀ x + μ_kᵀ A_k μ_k with A_k = Σ_k⁻¹: one matrix product
        # of the pixels' quadratic features (L², a², b², La, Lb, ab, L, a, b, 1) gives all of them
        q = np.zeros((10, len(covs)))
        for k, cov in enumerate(covs):
            inv = np.linalg.inv(cov)
            mu = self._centres[k].astype(np.float64)
            q[:, k] = [
                inv[0, 0],
                inv[1, 1],
                inv[2, 2],
                2 * inv[0, 1],
                2 * inv[0, 2],
                2 * inv[1, 2],
                *(-2 * inv @ mu),
                mu @ inv @ mu,
            ]
        self._quadratic = q.astype(np.float32)

    def squared(self, lab: NDArray[np.float32]) -> NDArray[np.float32]:
        """Squared Mahalanobis distance of every pixel (N, 3) to every colour: (N, K)."""
        x = lab.reshape(-1, 3)
        l_, a, b = x[:, 0], x[:, 1], x[:, 2]
        feats = np.stack([l_ * l_, a * a, b * b, l_ * a, l_ * b, a * b, l_, a, b, np.ones_like(l_)], axis=1)
        out: NDArray[np.float32] = feats @ self._quadratic
        return out

    def censored(self, rgb: NDArray[np.uint8], ceiling: NDArray[np.uint8]) -> NDArray[np.float32]:
        """Squared Mahalanobis distance (N, K) of pixels (N, 3) whose true value lies anywhere
        between ``rgb`` and ``ceiling``: to each colour, the least over ``LEVELS`` values per
        open channel (its range's ends included)."""
        d2 = self.squared(to_lab(rgb.reshape(-1, 1, 3)))
        open_ = ceiling > rgb
        code = open_ @ np.array([1, 2, 4])
        steps = np.linspace(0.0, 1.0, LEVELS, dtype=np.float32)
        for pattern in range(1, 8):
            rows = np.flatnonzero(code == pattern)
            if not len(rows):
                continue
            channels = [c for c in range(3) if pattern >> c & 1]
            axes = np.meshgrid(*[steps] * len(channels), indexing="ij")
            grid = np.stack(axes, -1).reshape(-1, len(channels))
            for start in range(0, len(rows), CHUNK):
                part = rows[start : start + CHUNK]
                lo = rgb[part].astype(np.float32)
                span = ceiling[part].astype(np.float32) - lo
                cand = np.repeat(lo[:, None, :], len(grid), axis=1)
                cand[:, :, channels] += grid[None, :, :] * span[:, None, channels]
                lab = to_lab(np.rint(cand).astype(np.uint8).reshape(-1, 1, 3))
                d2[part] = self.squared(lab).reshape(len(part), len(grid), -1).min(axis=1)
        return d2

    def classify(self, rgb: Image, ceiling: Image | None = None) -> NDArray[np.int16]:
        """Index into ``names`` of every pixel's colour (H, W), -1 where it is none of them;
        with a ``ceiling``, each pixel measured anywhere in its range (``censored``)."""
        shape = np.shape(rgb)[:-1]
        if not self.names:
            return np.full(shape, -1, dtype=np.int16)
        if ceiling is None:
            d2 = self.squared(to_lab(rgb))
        else:
            flat = np.asarray(rgb, np.uint8).reshape(-1, 3)
            d2 = self.censored(flat, np.asarray(ceiling, np.uint8).reshape(-1, 3))
        score = d2 + self._logdet
        best = score.argmin(axis=1)
        rows = np.arange(len(best))
        out = best.astype(np.int16)
        out[d2[rows, best] > REJECT * REJECT] = -1
        result: NDArray[np.int16] = out.reshape(shape)
        return result


@dataclass(frozen=True)
class PairSeparation:
    """How well colour ``a``'s pixels stay out of colour ``b``: the share of ``a``'s pixels taken
    for ``b``, and the ΔE between their centres."""

    a: str
    b: str
    overlap: float
    delta_e: float

    @property
    def separable(self) -> bool:
        """Whether few enough of ``a``'s pixels are taken for ``b``."""
        return self.overlap <= MAX_OVERLAP


def fit(samples: Mapping[str, Image]) -> dict[str, LabColour]:
    """A colour per name from its RGB ``samples`` (N, 3): their mean and covariance in Lab, each
    axis at least ``MIN_SPREAD`` wide."""
    out = {}
    for name, px in samples.items():
        lab = to_lab(np.asarray(px).reshape(-1, 3)).astype(np.float64)
        centre = lab.mean(axis=0)
        cov = np.cov(lab.T) if len(lab) > 3 else np.zeros((3, 3))
        cov = cov + np.eye(3) * MIN_SPREAD**2
        rows = tuple(tuple(float(x) for x in row) for row in cov)
        out[name] = LabColour((float(centre[0]), float(centre[1]), float(centre[2])), rows)  # type: ignore[arg-type]
    return out


def separations(colours: Mapping[str, LabColour], samples: Mapping[str, Image]) -> list[PairSeparation]:
    """Every ordered pair's separation, worst first."""
    model = LabModel(colours)
    index = {n: i for i, n in enumerate(model.names)}
    out = []
    for a, px in samples.items():
        labels = model.classify(np.asarray(px).reshape(-1, 1, 3))[:, 0]
        for b in model.names:
            if a == b:
                continue
            share = float(np.mean(labels == index[b]))
            de = float(np.linalg.norm(np.subtract(colours[a].centre, colours[b].centre)))
            out.append(PairSeparation(a, b, share, de))
    return sorted(out, key=lambda p: (-p.overlap, p.delta_e))


def calibrate(
    samples: Mapping[str, Image],
    path: str = "<calibration>",
    positions: Mapping[str, tuple[int, int]] | None = None,
) -> tuple[dict[str, LabColour], list[PairSeparation]]:
    """Colours from RGB pixel samples and every pair's separation; a ``ConfigError`` naming
    each pair that overlaps (more than ``MAX_OVERLAP`` of one's pixels taken for the other), at
    the ``positions`` (line, column) of the first colour's definition when given."""
    colours = fit(samples)
    pairs = separations(colours, samples)
    problems = [
        Problem(
            path,
            *(positions or {}).get(p.a, (1, 1)),
            f"colours {p.a!r} and {p.b!r} overlap: {p.overlap:.1%} of {p.a!r} pixels are taken for {p.b!r} "
            f"(ΔE between them {p.delta_e:.1f}, at most {MAX_OVERLAP:.0%} allowed); make them differ more "
            "in the palette, or light the cell more evenly",
        )
        for p in pairs
        if not p.separable
    ]
    if problems:
        raise ConfigError(problems)
    return colours, pairs
