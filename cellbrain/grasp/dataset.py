"""The thesis's keypoint dataset format: reading, right-hand selection, normalisation, writing.

Layout: ``DIR/hands_keypoints/<object>_user<N>_session<M>.csv`` (one line per video frame:
empty, 21 points or 42 points) and optionally ``DIR/pose_keypoints/<same name>.csv`` (33
pose points per line, aligned). A point is numpy's printed 3-float array, e.g.
``[ 0.461  0.596 -0.009]`` or ``[4.28e-01 5.95e-01 3.82e-08]``; points are separated by
commas; lines end in ``\\r\\n``.

Two-hand lines: with pose files, the hand whose 2-D centroid is nearer the mean of pose
points 16, 18, 20, 22 (right wrist, pinky, index, thumb) than the mean of 15, 17, 19, 21 is
the right hand (as the thesis did). Without pose files the fallback keeps the hand with the
smaller centroid x: facing the camera, the operator's right hand is on the image's left.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError, Problem
from ..files import utf8_text

OBJECTS = ("bottle", "cube", "phone", "screwdriver")
NAME = re.compile(r"(?P<object>[a-z_]+)_user(?P<user>\d+)_session(?P<session>\d+)\.csv\Z")
_POINT = re.compile(r"\[([^\[\]]*)\]")
RIGHT_POSE, LEFT_POSE = (16, 18, 20, 22), (15, 17, 19, 21)
FRAME_RATE = 30.0  # Hz assumed for a recording without timestamps
# A landmark coordinate far beyond any camera's normalised image (or metres of a hand) would
# overflow the features' float32 arithmetic: readers refuse it, the stream takes it as no hand.
LARGEST_COORDINATE = 1e6
THESIS_FRAME_RATE = 10.0  # the thesis recorded its keypoints at 10 fps

Array = NDArray[np.float32]


@dataclass
class GraspDataset:
    """Normalised right-hand keypoints ``x`` (N, 21, 3) with object label, user and session per frame.

    ``users`` index ``user_names``; ``file_ids`` index ``files`` and ``times`` (s) order the
    frames of one recording, so a recording can be replayed as a stream. ``world`` holds
    MediaPipe's metric world landmarks (N, 21, 3) when the source had them. ``session_names``
    maps a session number to the token its files were named with (``rt1``, ``2024-04-09``)
    where that is not the number itself.
    """

    x: Array
    labels: NDArray[np.int64]
    users: NDArray[np.int64]
    sessions: NDArray[np.int64]
    classes: tuple[str, ...] = OBJECTS
    skipped: Counter[str] = field(default_factory=Counter)
    user_names: tuple[str, ...] = ()
    files: tuple[str, ...] = ()
    file_ids: NDArray[np.int64] | None = None
    times: NDArray[np.float64] | None = None
    world: Array | None = None
    session_names: dict[int, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.labels)
        if not self.user_names:
            self.user_names = tuple(str(u) for u in range(int(self.users.max()) + 1 if n else 0))
        if self.file_ids is None:
            self.file_ids = np.zeros(n, dtype=np.int64)
            self.files = self.files or ("<frames>",)
        if self.times is None:
            self.times = np.arange(n, dtype=np.float64) / FRAME_RATE

    def __len__(self) -> int:
        return len(self.labels)

    def subset(self, mask: NDArray[np.bool_] | NDArray[np.int64]) -> GraspDataset:
        assert self.file_ids is not None and self.times is not None
        return GraspDataset(
            self.x[mask],
            self.labels[mask],
            self.users[mask],
            self.sessions[mask],
            self.classes,
            Counter(self.skipped),
            self.user_names,
            self.files,
            self.file_ids[mask],
            self.times[mask],
            None if self.world is None else self.world[mask],
            dict(self.session_names),
        )

    def session_name(self, number: int) -> str:
        """How session ``number`` was named in the file names (the number itself by default)."""
        return self.session_names.get(number, str(number))

    def session_number(self, name: str) -> int | None:
        """The number of the session named ``name`` (``"rt1"``, or ``"3"`` for session 3)."""
        named = {v: k for k, v in self.session_names.items()}
        if name in named:
            return named[name]
        return int(name) if name.isdigit() and int(name) not in self.session_names else None

    def user(self, name: str) -> NDArray[np.bool_]:
        """Mask of the frames of the operator called ``name``."""
        if name not in self.user_names:
            raise KeyError(f"no operator {name!r}; the dataset has {', '.join(self.user_names)}")
        out: NDArray[np.bool_] = self.users == self.user_names.index(name)
        return out

    def recordings(self) -> list[NDArray[np.int64]]:
        """Frame indices of each recording (file), in time order."""
        assert self.file_ids is not None and self.times is not None
        out = []
        for f in np.unique(self.file_ids):
            idx = np.flatnonzero(self.file_ids == f)
            out.append(idx[np.argsort(self.times[idx], kind="stable")])
        return out


def normalise(points: NDArray[np.floating]) -> Array:
    """Thesis normalisation: subtract the centroid, divide by the largest |coordinate|, shift to [0, 1]."""
    p = np.asarray(points, dtype=np.float64)
    centred = p - p.mean(axis=-2, keepdims=True)
    scale = np.abs(centred).max(axis=(-2, -1), keepdims=True)
    scale[scale == 0] = 1.0
    out: Array = ((centred / scale + 1.0) / 2.0).astype(np.float32)
    return out


def mirror(points: NDArray[np.floating]) -> NDArray[np.float64]:
    """A left hand's image landmarks (..., 21, 3) as the right hand they mirror (x -> 1 - x).

    The models know right hands; a left-handed operator's hand, mirrored, is one. In the
    hand's frame a mirror only negates z (:func:`cellbrain.grasp.features.canonical`)."""
    out: NDArray[np.float64] = np.array(points, dtype=np.float64, copy=True)
    out[..., 0] = 1.0 - out[..., 0]
    return out


def parse_points(line: str) -> NDArray[np.float64]:
    """The points of one line as an (n, 3) array; ``ValueError`` if a point is not 3 numbers."""
    found = _POINT.findall(line)
    if not found and line.strip():
        raise ValueError("expected points like [ 0.46  0.59 -0.01]")
    pts = []
    for text in found:
        values = text.split()
        if len(values) != 3:
            raise ValueError(f"expected 3 numbers in a point, found {len(values)}: {_shown(text)}")
        point = [float(v) for v in values]
        if not all(math.isfinite(v) for v in point):
            raise ValueError(f"a coordinate is not a finite number: {_shown(text)}")
        pts.append(point)
    rest = _POINT.sub("", line).replace(",", "").strip()
    if rest:
        raise ValueError(f"unexpected text {rest[:20]!r} between points")
    return np.array(pts, dtype=np.float64).reshape(-1, 3)


def _shown(point: str) -> str:
    """A point's text for a one-line message: bracketed, control characters escaped."""
    inner = point.strip()
    return "[" + (inner if inner.isprintable() else inner.encode("unicode_escape").decode()) + "]"


def _right_hand(hands: NDArray[np.float64], pose: NDArray[np.float64] | None) -> NDArray[np.float64]:
    if len(hands) == 21:
        return hands
    a, b = hands[:21], hands[21:]
    ca, cb = a[:, :2].mean(axis=0), b[:, :2].mean(axis=0)
    if pose is not None and len(pose) == 33:
        right = pose[list(RIGHT_POSE), :2].mean(axis=0)
        left = pose[list(LEFT_POSE), :2].mean(axis=0)
        a_right = np.linalg.norm(ca - right) < np.linalg.norm(ca - left)
        b_right = np.linalg.norm(cb - right) < np.linalg.norm(cb - left)
        if a_right != b_right:
            return a if a_right else b
        return a if np.linalg.norm(ca - right) <= np.linalg.norm(cb - right) else b
    return a if ca[0] <= cb[0] else b


def load_thesis(root: Path, classes: tuple[str, ...]) -> GraspDataset:
    """Read the thesis layout (``hands_keypoints/*.csv``, optional ``pose_keypoints/``)."""
    hands_dir = root / "hands_keypoints"
    if not hands_dir.is_dir():
        raise ConfigError(
            f"no hands_keypoints/ folder in {root}; expected the thesis dataset layout", path=root
        )
    xs, labels, users, sessions, file_ids, times = [], [], [], [], [], []
    skipped: Counter[str] = Counter()
    problems: list[Problem] = []
    files = sorted(hands_dir.glob("*.csv"))
    if not files:
        raise ConfigError("hands_keypoints/ has no <object>_user<N>_session<M>.csv files", path=hands_dir)
    names = sorted({int(m["user"]) for f in files if (m := NAME.match(f.name))})
    for fid, path in enumerate(files):
        m = NAME.match(path.name)
        if m is None or m["object"] not in classes:
            problems.append(
                Problem(
                    str(path),
                    1,
                    1,
                    f"file name must be <object>_user<N>_session<M>.csv with object in {', '.join(classes)}",
                )
            )
            continue
        pose_path = root / "pose_keypoints" / path.name
        pose_lines = _lines(pose_path) if pose_path.is_file() else None
        for i, line in enumerate(_lines(path)):
            try:
                hands = parse_points(line)
                pose = parse_points(pose_lines[i]) if pose_lines is not None and i < len(pose_lines) else None
            except ValueError as exc:
                problems.append(Problem(str(path), i + 1, 1, str(exc)))
                continue
            if len(hands) == 0:
                skipped["no hand"] += 1
                continue
            if len(hands) not in (21, 42):
                problems.append(
                    Problem(str(path), i + 1, 1, f"expected 0, 21 or 42 points, found {len(hands)}")
                )
                continue
            xs.append(normalise(_right_hand(hands, pose)))
            labels.append(classes.index(m["object"]))
            users.append(names.index(int(m["user"])))
            sessions.append(int(m["session"]))
            file_ids.append(fid)
            times.append(i / THESIS_FRAME_RATE)
    if problems:
        raise ConfigError(problems)
    if not xs:
        raise ConfigError("the dataset has no frame with a hand", path=root)
    return GraspDataset(
        np.stack(xs),
        np.array(labels),
        np.array(users),
        np.array(sessions),
        classes,
        skipped,
        tuple(f"user{n}" for n in names),
        tuple(f.name for f in files),
        np.array(file_ids),
        np.array(times),
    )


def _lines(path: Path) -> list[str]:
    text = utf8_text(path.read_bytes(), path)
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [ln.rstrip("\r") for ln in lines]


def format_points(points: NDArray[np.floating], precision: int = 6) -> str:
    """One line of the format: numpy's printed arrays separated by commas."""
    with np.printoptions(precision=precision, suppress=False):
        return ",".join(np.array2string(np.asarray(p, dtype=np.float64)) for p in points)


def write_dataset(
    folder: str | Path, frames: Mapping[tuple[str, int, int], Sequence[NDArray[Any] | None]]
) -> None:
    """Write ``{(object, user, session): [points (21|42, 3) or None per frame]}`` in the thesis format."""
    out = Path(folder) / "hands_keypoints"
    out.mkdir(parents=True, exist_ok=True)
    for (obj, user, session), rows in frames.items():
        lines = ["" if r is None else format_points(r) for r in rows]
        (out / f"{obj}_user{user}_session{session}.csv").write_bytes(("\r\n".join(lines) + "\r\n").encode())
