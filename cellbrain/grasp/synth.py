"""Synthetic MediaPipe-like right-hand keypoints grasping the thesis's four objects.

A kinematic hand (wrist, palm, five 3-joint chains) with adult proportions is posed by a
grasp family derived from each object's shape and size, then turned to a viewpoint and
projected like MediaPipe (x, y normalised image coordinates; z depth relative to the
wrist on the same scale). Nothing here is fitted to the thesis's accuracies.

- Flexion for wrapping a cylinder of diameter D with a finger of length L is about
  L / (D / 2) radians shared by three joints (capped at a fist): bottle D = 70 mm, screwdriver
  handle D = 30 mm. The cube (50 mm) is held with the fingertips around it (precision grasp,
  fingers spread); the phone (70 x 150 x 8 mm) flat between thumb and nearly straight fingers.
- Per user: hand size (sd 6 %) and a grasp style (joint offsets, sd 0.08 rad); per session a
  drift (sd 0.05 rad) and a mean viewpoint; per frame: joint jitter (0.04 rad), viewpoint
  jitter, landmark noise (sd 0.004) and dropped frames (MediaPipe misses, bursty).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .dataset import OBJECTS

# finger: MCP position on the palm (m, hand frame: y along the fingers, x across, z out of the palm)
MCP = {"index": (0.030, 0.090), "middle": (0.008, 0.094), "ring": (-0.013, 0.088), "pinky": (-0.032, 0.078)}
SEGMENTS = {
    "thumb": (0.046, 0.032, 0.027),
    "index": (0.040, 0.025, 0.020),
    "middle": (0.045, 0.028, 0.022),
    "ring": (0.042, 0.026, 0.021),
    "pinky": (0.033, 0.020, 0.018),
}
ASPECT_RATIO = 4 / 3  # image width / height: y is a fraction of the (smaller) height
DEPTH_SCALE = 0.5  # MediaPipe's relative z against x's scale, measured on real frames
ORDER = ("thumb", "index", "middle", "ring", "pinky")  # MediaPipe landmark order after the wrist


def _wrap(diameter: float) -> float:
    """Flexion per joint for wrapping a cylinder of ``diameter`` with a ~85 mm finger."""
    return min(1.45, 0.085 / (diameter / 2) / 3)


@dataclass(frozen=True)
class Grasp:
    flex: tuple[float, float, float]  # MCP, PIP, DIP flexion of the fingers (rad)
    spread: float  # abduction between neighbouring fingers (rad)
    thumb: tuple[float, float, float]  # thumb opposition, MCP and IP flexion (rad)


GRASPS = {
    "bottle": Grasp((_wrap(0.070),) * 3, 0.10, (1.00, 0.45, 0.35)),
    "screwdriver": Grasp((_wrap(0.030), _wrap(0.030), 0.9 * _wrap(0.030)), 0.04, (0.60, 0.70, 0.60)),
    "cube": Grasp((0.55, 0.70, 0.35), 0.22, (1.20, 0.30, 0.25)),
    "phone": Grasp((0.30, 0.25, 0.10), 0.05, (1.35, 0.15, 0.10)),
}


def _rot(axis: str, a: float) -> NDArray[np.float64]:
    c, s = math.cos(a), math.sin(a)
    if axis == "x":
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == "y":
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def hand_points(grasp: Grasp, scale: float, offsets: NDArray[np.float64]) -> NDArray[np.float64]:
    """21 landmarks (m, hand frame): the wrist, then per finger its base (thumb CMC or MCP) and
    the ends of its three segments; ``offsets`` (5, 3) are added to each chain's joint angles."""
    pts = [np.zeros(3)]
    for f, name in enumerate(ORDER):
        lengths = np.array(SEGMENTS[name]) * scale
        off = offsets[f]
        if name == "thumb":
            base = np.array([0.011, 0.012, 0.0]) * scale
            rot = _rot("z", -0.6 - 0.3 * grasp.thumb[0]) @ _rot("y", grasp.thumb[0] + off[0])
            angles = (0.2 + off[0], grasp.thumb[1] + off[1], grasp.thumb[2] + off[2])
        else:
            x, y = MCP[name]
            base = np.array([x, y, 0.0]) * scale
            rot = _rot("z", (1.5 - f) * grasp.spread)
            angles = (grasp.flex[0] + off[0], grasp.flex[1] + off[1], grasp.flex[2] + off[2])
        pts.append(base)
        pos = base
        for seg, ang in zip(lengths, angles, strict=True):
            rot = rot @ _rot("x", -ang)  # flex toward the palm (-z)
            pos = pos + rot @ np.array([0.0, seg, 0.0])
            pts.append(pos)
    return np.array(pts)


def project(points: NDArray[np.float64], view: NDArray[np.float64], distance: float) -> NDArray[np.float64]:
    """MediaPipe-like (x, y, z): x, y perspective image coordinates as fractions of a 4:3 image's
    width and height, z relative to the wrist at about half x's scale (``features.ASPECT``)."""
    p = points @ view.T
    z = distance + p[:, 2]
    f = 1.2  # focal length as a fraction of the image width (a ~45 deg webcam)
    x = 0.5 + f * p[:, 0] / z
    y = 0.5 - f * ASPECT_RATIO * p[:, 1] / z
    rel = DEPTH_SCALE * f * (p[:, 2] - p[0, 2]) / distance
    out: NDArray[np.float64] = np.c_[x, y, rel]
    return out


def generate(
    users: int = 3,
    sessions: int = 4,
    frames: int = 60,
    seed: int = 0,
    drop: float = 0.05,
    style: float = 0.08,
) -> dict[tuple[str, int, int], list[NDArray[np.float64] | None]]:
    """Frames per (object, user, session) in the dataset writer's shape (``None`` = no hand).

    ``style`` is the spread (rad) of each user's own way of holding each object; widen it to
    randomise the domain when training for operators nobody has recorded.
    """
    rng = np.random.default_rng(seed)
    out: dict[tuple[str, int, int], list[NDArray[np.float64] | None]] = {}
    for u in range(1, users + 1):
        scale = rng.normal(1.0, 0.06)
        grip = {o: rng.normal(0, style, (5, 3)) for o in OBJECTS}
        for s in range(1, sessions + 1):
            view_mean = rng.normal(0, [0.25, 0.2, 0.3])
            distance = rng.uniform(0.4, 0.6)
            drift = rng.normal(0, 0.05, (5, 3))
            for obj in OBJECTS:
                rows: list[NDArray[np.float64] | None] = []
                missing = False
                for _ in range(frames):
                    missing = rng.random() < (0.6 if missing else drop)
                    if missing:
                        rows.append(None)
                        continue
                    off = grip[obj] + drift + rng.normal(0, 0.04, (5, 3))
                    pts = hand_points(GRASPS[obj], scale, off)
                    a = view_mean + rng.normal(0, [0.08, 0.08, 0.1])
                    view = _rot("z", a[2]) @ _rot("x", a[1]) @ _rot("y", a[0])
                    kp = project(pts, view, distance) + rng.normal(0, 0.004, (21, 3))
                    rows.append(kp)
                out[(obj, u, s)] = rows
    return out
