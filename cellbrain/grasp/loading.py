"""Reading a keypoint dataset folder in any of the layouts cellbrain knows."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from . import larcc
from .dataset import OBJECTS, GraspDataset, load_thesis

LAYOUTS = ("auto", "thesis", "larcc", "larcc-raw")


def load_dataset(
    folder: str | Path, classes: tuple[str, ...] = OBJECTS, *, layout: str = "auto"
) -> GraspDataset:
    """Read a keypoint dataset folder; malformed files are ``ConfigError`` with ``file:line:col``.

    Layouts: ``thesis`` (``hands_keypoints/*.csv``), ``larcc`` (``<object>_<user>_<session>.json``
    lists of normalised points, in the folder or its ``preprocessed/``) and ``larcc-raw``
    (MediaPipe frames with hands and pose, in the folder or its ``raw/``). ``auto`` picks the
    first that the folder holds, in that order.
    """
    root = Path(folder)
    if layout not in LAYOUTS:
        raise ConfigError(f"unknown dataset layout {layout!r}; expected one of {', '.join(LAYOUTS)}")
    if not root.is_dir():
        raise ConfigError("dataset folder not found", path=root)
    if layout == "auto":
        layout = larcc.detect(root)
    if layout == "thesis":
        return load_thesis(root, classes)
    return larcc.load(root, classes, raw=layout == "larcc-raw")
