"""Readers for the LARCC recordings' JSON layouts (``lardemua/object-grasping-pattern-recognition``).

- preprocessed: ``<object>_<user>_<session>.json``, a list of ``{"points": [[x, y, z] * 21]}``
  already normalised (entries of another length are skipped, as upstream did);
- raw: the same names, a list of MediaPipe frames ``{"hands": [{"handedness", "hand_landmarks",
  "hand_world_landmarks"}], "pose": {"pose_landmarks", ...}}`` in capture order. The right
  hand is the one whose 2-D centroid is nearer the mean of pose landmarks 16, 18, 20, 22 than
  of 15, 17, 19, 21 (nearest first); a frame without one is skipped, as upstream did, so
  reading a raw file reproduces its preprocessed file.

A frame may carry ``"timestamp"`` (seconds); otherwise frames are taken at 30 Hz.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._yaml import describe
from ..errors import ConfigError, Problem, suggest
from ..files import utf8_text
from ..logs import get_logger
from .dataset import FRAME_RATE, LARGEST_COORDINATE, LEFT_POSE, RIGHT_POSE, GraspDataset, normalise

log = get_logger("cellbrain.grasp")

_DECODER = json.JSONDecoder()
_WS = " \t\n\r"


class _FrameError(ValueError):
    pass


def detect(root: Path) -> str:
    """The layout a folder holds: ``thesis``, ``larcc`` or ``larcc-raw``."""
    if (root / "hands_keypoints").is_dir():
        return "thesis"
    if any((root / "preprocessed").glob("*.json")):
        return "larcc"
    if any(root.glob("*.json")):
        first = sorted(root.glob("*.json"))[0]
        frame = next(_elements(first, _read(first)), None)
        raw = frame is not None and isinstance(frame[1], dict) and "hands" in frame[1]
        return "larcc-raw" if raw else "larcc"
    if any((root / "raw").glob("*.json")):
        return "larcc-raw"
    raise ConfigError(
        "no keypoint dataset here: expected hands_keypoints/*.csv (thesis layout) or "
        "<object>_<user>_<session>.json files (LARCC layout, also under preprocessed/ or raw/)",
        path=root,
    )


def load(root: Path, classes: tuple[str, ...], *, raw: bool) -> GraspDataset:
    """Read every ``<object>_<user>_<session>.json`` of one LARCC layout under ``root``."""
    sub = root / ("raw" if raw else "preprocessed")
    folder = sub if any(sub.glob("*.json")) else root
    files = sorted(folder.glob("*.json"))
    if not files:
        raise ConfigError("no <object>_<user>_<session>.json files", path=folder)
    problems: list[Problem] = []
    named: list[tuple[Path, str, str, str]] = []
    for path in files:
        parts = path.stem.rsplit("_", 2)
        if len(parts) == 3:
            parts[0] = parts[0].lower()  # Bottle_ana_1.json is a bottle too
        if len(parts) != 3 or parts[0] not in classes or not parts[1] or not parts[2]:
            expected = f"file name must be <object>_<user>_<session>.json with object in {', '.join(classes)}"
            if len(parts) == 3 and parts[0] not in classes:
                hint = suggest(parts[0], classes)
                expected += f"; found object {parts[0]!r}" + (f" (did you mean {hint!r}?)" if hint else "")
            problems.append(Problem(str(path), 1, 1, expected))
            continue
        named.append((path, parts[0], parts[1], parts[2]))
    user_names = tuple(sorted({u for _, _, u, _ in named}))
    numbers = session_numbers([token for _, _, _, token in named])
    xs: list[NDArray[np.float32]] = []
    worlds: list[NDArray[np.float32]] = []
    rows: list[tuple[int, int, int, int, float]] = []  # label, user, session number, file, time
    skipped: Counter[str] = Counter()
    for fid, (path, obj, user, session) in enumerate(named):
        text = _read(path)
        before = len(xs)
        try:
            for index, (pos, frame) in enumerate(_elements(path, text)):
                try:
                    got = _raw_frame(frame, skipped) if raw else _points_frame(frame, skipped)
                except _FrameError as exc:
                    line, col = _line_col(text, pos)
                    raise ConfigError([Problem(str(path), line, col, f"frame {index}: {exc}")]) from None
                if got is None:
                    continue
                xs.append(got[0])
                if got[1] is not None:
                    worlds.append(got[1])
                stamp = frame.get("timestamp") if isinstance(frame, dict) else None
                t = float(stamp) if isinstance(stamp, int | float) else index / FRAME_RATE
                rows.append((classes.index(obj), user_names.index(user), numbers[session], fid, t))
        except ConfigError as exc:
            problems.extend(exc.problems)
            continue
        if len(xs) == before:  # said, or the file's object and session would vanish unseen
            log.warning("no frame with a right hand in this file: it is left out", file=str(path))
    if problems:
        raise ConfigError(problems)
    if not xs:  # every file is named: the one place to look is each file
        raise ConfigError(
            [
                Problem(
                    str(path), 1, 1, "no frame with a right hand in this file, nor in any file of the dataset"
                )
                for path, *_ in named
            ]
        )
    table = np.array(rows, dtype=np.float64)
    return GraspDataset(
        np.stack(xs),
        table[:, 0].astype(np.int64),
        table[:, 1].astype(np.int64),
        table[:, 2].astype(np.int64),
        classes,
        skipped,
        user_names,
        tuple(p.name for p, *_ in named),
        table[:, 3].astype(np.int64),
        table[:, 4],
        np.stack(worlds) if raw and len(worlds) == len(xs) else None,
        {n: token for token, n in numbers.items() if token != str(n)},
    )


def _read(path: Path) -> str:
    return utf8_text(path.read_bytes(), path)


def _line_col(text: str, pos: int) -> tuple[int, int]:
    line = text.count("\n", 0, pos) + 1
    return line, pos - (text.rfind("\n", 0, pos) + 1) + 1


def _elements(path: Path, text: str) -> Iterator[tuple[int, Any]]:
    """(offset, value) of each element of the top-level JSON list, so errors can be placed."""

    def fail(pos: int, message: str) -> ConfigError:
        line, col = _line_col(text, pos)
        return ConfigError([Problem(str(path), line, col, message)])

    def skip(pos: int) -> int:
        while pos < len(text) and text[pos] in _WS:
            pos += 1
        return pos

    pos = skip(0)
    if not text.startswith("[", pos):
        raise fail(pos, "expected a JSON list of frames")
    pos = skip(pos + 1)
    if text.startswith("]", pos):
        return
    while True:
        try:
            value, end = _DECODER.raw_decode(text, pos)
        except json.JSONDecodeError as exc:
            raise fail(exc.pos, f"invalid JSON: {exc.msg}") from None
        yield pos, value
        pos = skip(end)
        if text.startswith(",", pos):
            pos = skip(pos + 1)
        elif text.startswith("]", pos):
            if skip(pos + 1) != len(text):
                raise fail(skip(pos + 1), "unexpected text after the list of frames")
            return
        else:
            raise fail(pos, "expected ',' or ']' between frames")


def session_numbers(tokens: list[str]) -> dict[str, int]:
    """Session tokens as numbers: ``3`` is session 3; other tokens (``rt1``, ``morning``) are
    numbered after the largest numeric one, in sorted order."""
    numeric = {t: int(t) for t in tokens if t.isdigit()}
    start = max(numeric.values(), default=0) + 1
    others = sorted(set(tokens) - set(numeric))
    return {**numeric, **{t: start + i for i, t in enumerate(others)}}


def _points(value: Any, n: int | None, what: str) -> NDArray[np.float64]:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise _FrameError(f"{what} must be a list of [x, y, z] numbers") from None
    if arr.ndim != 2 or arr.shape[1] != 3 or (n is not None and len(arr) != n):
        shape = "x".join(map(str, arr.shape)) or "a scalar"
        raise _FrameError(f"{what} must be {n or 'N'} points of 3 numbers, found {shape}")
    if any(isinstance(v, bool) for point in value for v in point):
        raise _FrameError(f"{what} must be a list of [x, y, z] numbers, found true or false")
    if not np.all(np.isfinite(arr)):
        raise _FrameError(f"{what} has a value that is not a finite number")
    largest = float(np.abs(arr).max())
    if largest > LARGEST_COORDINATE:
        raise _FrameError(
            f"{what} has a value of {largest:.3g}, far outside MediaPipe's normalised coordinates "
            f"(expected at most {LARGEST_COORDINATE:.0e} in size)"
        )
    return arr


def _found(frame: Any) -> str:
    """What a frame that is not the expected mapping holds, for the message: its keys or its type."""
    return ", ".join(frame) if isinstance(frame, dict) else type(frame).__name__


def _points_frame(frame: Any, skipped: Counter[str]) -> tuple[NDArray[np.float32], None] | None:
    if not isinstance(frame, dict) or "points" not in frame:
        raise _FrameError(f"expected {{'points': [[x, y, z] * 21]}}, found {_found(frame)}")
    if isinstance(frame["points"], list) and len(frame["points"]) != 21:
        skipped["not 21 points"] += 1
        return None
    return _points(frame["points"], 21, "'points'").astype(np.float32), None


def _raw_frame(
    frame: Any, skipped: Counter[str]
) -> tuple[NDArray[np.float32], NDArray[np.float32] | None] | None:
    if not isinstance(frame, dict) or "hands" not in frame:
        raise _FrameError(
            f"expected a MediaPipe frame {{'hands': [...], 'pose': {{...}}}}, found {_found(frame)}"
        )
    if not isinstance(frame["hands"], list):
        raise _FrameError(f"'hands' must be a list of hands, found {describe(frame['hands'])}")
    hands = frame["hands"]
    if not hands:
        skipped["no hand"] += 1
        return None
    image, world = [], []
    for k, hand in enumerate(hands):
        if not isinstance(hand, dict):
            raise _FrameError(f"hand {k} must be a mapping with 'hand_landmarks'")
        image.append(_points(hand.get("hand_landmarks"), 21, f"hand {k} 'hand_landmarks'"))
        w = hand.get("hand_world_landmarks")
        world.append(None if w is None else _points(w, 21, f"hand {k} 'hand_world_landmarks'"))
    pose = frame.get("pose") or {}
    landmarks = pose.get("pose_landmarks") if isinstance(pose, dict) else None
    if not landmarks:
        skipped["no pose"] += 1
        return None
    body = _points(landmarks, 33, "'pose_landmarks'")
    right, left = body[list(RIGHT_POSE), :2].mean(axis=0), body[list(LEFT_POSE), :2].mean(axis=0)
    best, best_d = -1, np.inf
    for k, pts in enumerate(image):
        c = pts[:, :2].mean(axis=0)
        d_right, d_left = float(np.linalg.norm(c - right)), float(np.linalg.norm(c - left))
        if d_right < d_left and d_right < best_d:
            best, best_d = k, d_right
    if best < 0:
        skipped["no right hand"] += 1
        return None
    w = world[best]
    return normalise(image[best]), None if w is None else w.astype(np.float32)
