"""The cell layout now lives in the core (``cellbrain.layout``); this name stays for imports."""

from __future__ import annotations

from ..layout import CAMERA_KEYS, SECTIONS, Layout, Safety, load_layout, load_workspace

__all__ = ["CAMERA_KEYS", "SECTIONS", "Layout", "Safety", "load_layout", "load_workspace"]
