"""Camera perception from frames of any source (OpenCV): cameras, frames and their sources,
colour models, block blobs, hover gestures, the operator's side, the block in the hand.

The names below load lazily (OpenCV is imported only when perception is used).
"""

from __future__ import annotations

from importlib import import_module
from typing import Any

_WHERE = {
    "CameraPerception": "perception",
    "EndOfFrames": "perception",
    "Frame": "frames",
    "FrameSource": "frames",
    "FrameWriter": "recording",
    "LabModel": "lab",
    "OpenCVSource": "sources",
    "PinholeCamera": "camera",
    "RealSenseSource": "sources",
    "RecordedFrames": "recording",
    "load_cameras": "description",
    "open_source": "sources",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
