"""The cell layout now lives in the core (``cellbrain.layout``); this name stays for imports."""

from __future__ import annotations

from ..layout import SECTIONS, Layout, Safety, load_layout, load_workspace

__all__ = ["SECTIONS", "Layout", "Safety", "load_layout", "load_workspace"]
