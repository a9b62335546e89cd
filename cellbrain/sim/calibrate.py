"""``cellbrain perception calibrate``: the layout's colours from rendered frames of its palette.

The scene is rendered once under the calibration light (which sets each colour's centre and
the table's look, the white balance's reference) and ``LIGHTS`` more times under the realism
options' random light and sensor noise, each frame cleaned as perception cleans it (denoised,
white-balanced on the table): those pixels give each colour's mean and covariance in Lab and
tell which pairs overlap. ``method="hsv"`` fits the thesis's HSV ranges instead.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _yaml
from ..errors import CellbrainError
from ..files import write_atomic
from ..flags import FlagSet
from ..layout import Layout
from ..vision import colors, lab
from ..vision.colour_model import SKIN, TABLE_BAND, apply_gains, denoise, table_gains
from ..vision.description import ColourCalibration
from .config import check_colours
from .render import Realism, SceneRenderer
from .world import SimWorld

__all__ = ["SKIN", "Calibration", "calibrate_layout", "render_section", "sample_colours", "write_colours"]

LIGHTS = 6  # renders under random light and noise beside the calibration light's
SEED = 2024


@dataclass(frozen=True)
class Calibration:
    """The calibrated colours and, for the Lab model, every pair's measured separation."""

    colours: ColourCalibration
    pairs: list[lab.PairSeparation] = field(default_factory=list)


def sample_colours(
    layout: Layout, flags: FlagSet, lights: int = LIGHTS
) -> tuple[dict[str, NDArray[Any]], dict[str, NDArray[Any]], tuple[float, float, float]]:
    """RGB pixels of every block colour, the signals (violet too) and the operator's hand from the
    top camera: (under the calibration light, under it and ``lights`` random ones), and the table's
    median RGB under the calibration light."""
    world = SimWorld(layout, flags)
    world.setup()
    try:
        world.p.removeBody(world.robot, physicsClientId=world.client)  # nothing may hide the palette
        cam = layout.cameras["top"]
        points: list[tuple[str, tuple[float, float, float], int]] = []
        size = layout.block_size
        for block in world.blocks.values():
            points.append((block.color, (block.slot.x, block.slot.y, size), 2))
        for color, body in world.signals.items():
            x, y, _ = world.position(body)
            points.append((color, (x, y, layout.signal_size), 1))
        hx, hy, hz = world.position(world.hand)
        points.append((SKIN, (hx, hy, hz + 0.045), 2))
        typical: dict[str, list[NDArray[Any]]] = {}
        spread: dict[str, list[NDArray[Any]]] = {}
        reference: tuple[float, float, float] | None = None
        rng = np.random.default_rng(SEED)
        for k in range(lights + 1):
            realism = Realism() if k == 0 else Realism(lighting=True, noise=20.0)
            frame = SceneRenderer(world, realism, rng=rng, cameras={"top": cam}).frame("top", 0.0)
            assert frame.depth is not None
            heights = cam.heights(frame.depth)
            rgb = denoise(frame.rgb)
            if reference is None:
                table_px = rgb[np.abs(heights) < TABLE_BAND]
                reference = tuple(round(float(c), 1) for c in np.median(table_px, axis=0))  # type: ignore[assignment]
            rgb = apply_gains(rgb, table_gains(rgb, heights, reference))
            for name, point, half in points:
                u, v = cam.project(np.array([point]))[0]
                u0, v0 = round(u), round(v)
                px = rgb[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1].reshape(-1, 3)
                spread.setdefault(name, []).append(px)
                if k == 0:
                    typical.setdefault(name, []).append(px)
        assert reference is not None
        return (
            {k: np.concatenate(v) for k, v in typical.items()},
            {k: np.concatenate(v) for k, v in spread.items()},
            reference,
        )
    finally:
        world.close()


def calibrate_layout(layout: Layout, flags: FlagSet, method: str = "lab") -> Calibration:
    """Colours for the palette as rendered; ``ConfigError`` naming each pair that overlaps (or
    each inventory colour the layout cannot draw, at its place in the flag file)."""
    check_colours(flags, layout)
    typical, spread, table = sample_colours(layout, flags, LIGHTS if method == "lab" else 0)
    if method == "hsv":
        hsv_px = {k: _hsv(v) for k, v in typical.items()}
        return Calibration(ColourCalibration("hsv", {}, colors.calibrate(hsv_px, path=layout.source), table))
    found, pairs = lab.calibrate(spread, path=layout.source, positions=palette_positions(layout.source))
    return Calibration(ColourCalibration("lab", found, {}, table), pairs)


def palette_positions(path: str) -> dict[str, tuple[int, int]]:
    """(line, column) of each colour the layout file's ``palette`` defines, to point at."""
    try:
        root = _yaml.load(path)
    except (OSError, CellbrainError):
        return {}
    palette = root.value.get("palette") if root is not None and isinstance(root.value, dict) else None
    if palette is None or not isinstance(palette.value, dict):
        return {}
    return dict(palette.key_pos)


def _hsv(rgb: NDArray[Any]) -> NDArray[Any]:
    import cv2

    out: NDArray[Any] = cv2.cvtColor(rgb.reshape(-1, 1, 3).astype(np.uint8), cv2.COLOR_RGB2HSV).reshape(-1, 3)
    return out


def render_section(cal: ColourCalibration) -> str:
    lines = ["perception:                       # written by `cellbrain perception calibrate`"]
    lines.append(
        f"  table: {list(cal.table or ())}            # the table's RGB at calibration (white balance)"
    )
    lines.append(f"  method: {cal.method}")
    if cal.lab:
        lines.append("  lab:                            # centre [L, a, b] and covariance (ΔE²)")
        for name, c in cal.lab.items():
            d = c.describe()
            lines.append(f"    {name}: {{centre: {d['centre']}, covariance: {d['covariance']}}}")
    if cal.hsv:
        lines.append("  hsv:")
        for name, r in cal.hsv.items():
            lines.append(f"    {name}: {r.as_lists()}")
    return "\n".join(lines) + "\n"


def write_colours(source: Path, cal: ColourCalibration, out: Path | None = None) -> None:
    """Replace (or add) the layout's ``perception`` section, keeping everything else as written;
    into ``out`` if given, else into ``source`` itself."""
    path = out or source
    text = source.read_text(encoding="utf-8")
    section = render_section(cal)
    match = re.search(r"^perception:.*?(?=^\S|\Z)", text, flags=re.S | re.M)
    if match:
        text = text[: match.start()] + section + text[match.end() :]
    else:
        text = text.rstrip("\n") + "\n" + section
    write_atomic(path, text)
