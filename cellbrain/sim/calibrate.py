"""``cellbrain perception calibrate``: HSV ranges from rendered frames of the layout's palette."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..files import write_atomic
from ..flags import FlagSet
from ..layout import Layout
from ..vision.camera import Camera
from ..vision.colors import HsvRange, calibrate
from .world import SimWorld

SKIN = "skin"
TABLE_BAND = 0.004  # |height| (m) of a pixel that shows the table top


@dataclass(frozen=True)
class Calibration:
    """HSV ranges per colour, and the table's median RGB under the calibration's light."""

    hsv: dict[str, HsvRange]
    table: tuple[float, float, float]


def sample_colours(
    layout: Layout, flags: FlagSet
) -> tuple[dict[str, NDArray[Any]], tuple[float, float, float]]:
    """HSV pixels of every block colour, the violet signal and the operator's hand, from the top
    camera, and the median RGB of the table's pixels."""
    import cv2

    world = SimWorld(layout, flags)
    world.setup()
    try:
        world.p.removeBody(world.robot, physicsClientId=world.client)  # nothing may hide the palette
        cam = Camera(layout.cameras["top"])
        rgb, depth = cam.render(world.p, world.client)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
        table_px = rgb[np.abs(cam.heights(depth)) < TABLE_BAND]
        table = tuple(round(float(c), 1) for c in np.median(table_px, axis=0))
        samples: dict[str, list[NDArray[Any]]] = {}

        def take(name: str, point: tuple[float, float, float], half: int) -> None:
            u, v = cam.project(np.array([point]))[0]
            u0, v0 = round(u), round(v)
            samples.setdefault(name, []).append(
                hsv[v0 - half : v0 + half + 1, u0 - half : u0 + half + 1].reshape(-1, 3)
            )

        size = layout.block_size
        for block in world.blocks.values():
            take(block.color, (block.slot.x, block.slot.y, size), 2)
        for color, body in world.signals.items():
            x, y, _ = world.position(body)
            take(color, (x, y, layout.signal_size), 1)
        hx, hy, hz = world.position(world.hand)
        take(SKIN, (hx, hy, hz + 0.045), 2)
        return {k: np.concatenate(v) for k, v in samples.items()}, table  # type: ignore[return-value]
    finally:
        world.close()


def calibrate_layout(layout: Layout, flags: FlagSet) -> Calibration:
    """Ranges for the palette as rendered; ``ConfigError`` if two colours cannot be separated."""
    samples, table = sample_colours(layout, flags)
    return Calibration(calibrate(samples, path=layout.source), table)


def render_section(cal: Calibration) -> str:
    lines = ["perception:                       # written by `cellbrain perception calibrate`"]
    lines.append(f"  table: {list(cal.table)}            # the table's RGB at calibration (white balance)")
    lines.append("  hsv:")
    for name, r in cal.hsv.items():
        lines.append(f"    {name}: {r.as_lists()}")
    return "\n".join(lines) + "\n"


def write_ranges(source: Path, cal: Calibration, out: Path | None = None) -> None:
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
