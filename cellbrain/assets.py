"""Finds the packaged defaults (flags, rules, sim assets) from a checkout or an installed wheel."""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
ASSET_DIRS = ("flags", "rules", "sim", "models")


def asset_root(kind: str) -> Path:
    """The folder holding ``kind`` assets: inside the wheel if installed, else the checkout's."""
    if kind not in ASSET_DIRS:
        raise ValueError(f"unknown asset kind {kind!r}; expected one of {ASSET_DIRS}")
    bundled = _PACKAGE / "_assets" / kind
    if bundled.is_dir():
        return bundled
    return _PACKAGE.parent / kind


def asset(kind: str, name: str) -> Path:
    """Path of a packaged asset file, e.g. ``asset("flags", "default.yaml")``."""
    return asset_root(kind) / name


def default_flags_path() -> Path:
    """``flags/default.yaml``: the thesis's 14 flags and 10-block inventory."""
    return asset("flags", "default.yaml")


def default_rules_path() -> Path:
    """``rules/default.yaml``: rules covering the default flags."""
    return asset("rules", "default.yaml")


DEFAULTS = {
    "flags": ("flags", "default.yaml"),
    "rules": ("rules", "default.yaml"),
    "layout": ("sim", "cell.yaml"),
    "operators": ("sim", "operators.yaml"),
}


def default_path(name: str) -> Path:
    """A packaged default file by name: ``flags``, ``rules``, ``layout`` or ``operators``.

    Works from any directory, in a checkout or an installed wheel; copy the file to change it.
    """
    if name not in DEFAULTS:
        from .errors import UnknownNameError

        raise UnknownNameError("default file", name, DEFAULTS)
    return asset(*DEFAULTS[name])
