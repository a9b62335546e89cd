"""``cellbrain perception calibrate``: HSV ranges from rendered frames of the layout's palette."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..files import write_atomic
from ..flags import FlagSet
from ..vision.camera import Camera
from ..vision.colors import HsvRange, calibrate
from .layout import Layout
from .world import SimWorld

SKIN = "skin"


def sample_colours(layout: Layout, flags: FlagSet) -> dict[str, NDArray[Any]]:
    """HSV pixels of every block colour, the violet signal and the operator's hand, from the top camera."""
    import cv2

    world = SimWorld(layout, flags)
    world.setup()
    try:
        world.p.removeBody(world.robot, physicsClientId=world.client)  # nothing may hide the palette
        cam = Camera(layout.cameras["top"])
        rgb, _ = cam.render(world.p, world.client)
        hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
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
        return {k: np.concatenate(v) for k, v in samples.items()}
    finally:
        world.close()


def calibrate_layout(layout: Layout, flags: FlagSet) -> dict[str, HsvRange]:
    """Ranges for the palette as rendered; ``ConfigError`` if two colours cannot be separated."""
    return calibrate(sample_colours(layout, flags), path=layout.source)


def render_section(ranges: dict[str, HsvRange]) -> str:
    lines = ["perception:                       # written by `cellbrain perception calibrate`", "  hsv:"]
    for name, r in ranges.items():
        lines.append(f"    {name}: {r.as_lists()}")
    return "\n".join(lines) + "\n"


def write_ranges(path: Path, ranges: dict[str, HsvRange]) -> None:
    """Replace (or add) the layout file's ``perception`` section, keeping everything else as written."""
    text = path.read_text(encoding="utf-8")
    section = render_section(ranges)
    match = re.search(r"^perception:.*?(?=^\S|\Z)", text, flags=re.S | re.M)
    if match:
        text = text[: match.start()] + section + text[match.end() :]
    else:
        text = text.rstrip("\n") + "\n" + section
    write_atomic(path, text)
