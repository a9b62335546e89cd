"""Named colours (RGB 0..1) that flag files may use; a layout's ``palette`` may add or override."""

from __future__ import annotations

from collections.abc import Mapping

RGB = tuple[float, float, float]

NAMED_COLOURS: Mapping[str, RGB] = {
    "black": (0.04, 0.04, 0.05),
    "blue": (0.10, 0.30, 0.85),
    "brown": (0.45, 0.26, 0.10),
    "cyan": (0.10, 0.80, 0.85),
    "dark_blue": (0.05, 0.15, 0.55),
    "dark_green": (0.05, 0.35, 0.15),
    "gold": (0.85, 0.65, 0.12),
    "green": (0.15, 0.62, 0.20),
    "grey": (0.50, 0.50, 0.50),
    "light_blue": (0.45, 0.75, 0.95),
    "lime": (0.60, 0.90, 0.15),
    "magenta": (0.85, 0.10, 0.65),
    "maroon": (0.45, 0.05, 0.10),
    "mauve": (0.70, 0.50, 0.75),
    "navy": (0.05, 0.08, 0.35),
    "ochre": (0.80, 0.55, 0.15),
    "olive": (0.45, 0.45, 0.10),
    "orange": (0.95, 0.45, 0.05),
    "pink": (0.95, 0.55, 0.70),
    "purple": (0.40, 0.10, 0.50),
    "red": (0.80, 0.08, 0.08),
    "teal": (0.05, 0.50, 0.50),
    "violet": (0.55, 0.20, 0.75),
    "white": (0.95, 0.95, 0.95),
    "yellow": (0.95, 0.85, 0.10),
}
