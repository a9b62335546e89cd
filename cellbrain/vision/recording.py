"""A folder of recorded frames: written while a source delivers them, read back as a source.

Layout of the folder (what ``simulate --record DIR --frames`` writes per episode)::

    cameras.yaml             the cameras (cellbrain.vision.description.load_cameras's format)
    frames.jsonl             one line per capture: {"seq": n, "t": {"top": t, "front": t}}
    top/000001.png           RGB (8-bit PNG)
    top/000001_depth.png     metric depth, 16-bit PNG in units of 0.1 mm (0 = unknown)
    top/000001_robot.png     the robot's own pixels (8-bit PNG, 255 = robot), when known
    observations.jsonl       what perception reported for each capture, when written live

PNG is lossless and the depth unit is the one the simulator quantises to, so a recording
replays bit for bit: the same frames give the same observations.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import CellbrainError, ConfigError, Problem
from ..files import utf8_text
from ..observations import Observation
from .camera import PinholeCamera
from .description import dump_cameras, load_cameras
from .frames import DEPTH_UNIT, Capture, Frame, FrameSource, Window, depth_metres, depth_units

CAMERAS_FILE = "cameras.yaml"
INDEX_FILE = "frames.jsonl"
OBSERVATIONS_FILE = "observations.jsonl"


def observation_record(obs: Observation) -> dict[str, Any]:
    """One observation as ``perception run --json`` prints it (and ``observations.jsonl`` holds)."""
    hand = None if obs.hand is None else [round(float(c), 4) for c in obs.hand]
    return {
        "t": round(obs.t, 4),
        "stock": dict(obs.stock),
        "hovers": [h.color for h in obs.hovers],
        "user_side": obs.user_side,
        "hand": hand,
        "hand_t": None if obs.hand_t is None else round(obs.hand_t, 4),
        "uncertain": list(obs.uncertain),
        "in_hand": obs.in_hand,
    }


class FrameWriter:
    """Writes captures into a folder as ``RecordedFrames`` reads them."""

    def __init__(self, folder: Path, cameras: Mapping[str, PinholeCamera]) -> None:
        self.folder = folder
        self.cameras = dict(cameras)
        self.seq = 0
        self._index: Any = None
        self._observations: Any = None

    def open(self) -> None:
        """Create the folder, the camera file and the capture list."""
        import cv2  # noqa: F401  (fail before anything is written if OpenCV is missing)

        self.folder.mkdir(parents=True, exist_ok=True)
        for name in self.cameras:
            (self.folder / name).mkdir(exist_ok=True)
        (self.folder / CAMERAS_FILE).write_text(dump_cameras(self.cameras), encoding="utf-8")
        self._index = (self.folder / INDEX_FILE).open("w", encoding="utf-8")

    def write(self, capture: Capture) -> None:
        """Write one capture's frames and its line in ``frames.jsonl``."""
        import cv2

        if self._index is None:
            self.open()
        self.seq += 1
        times = {}
        for name, frame in capture.items():
            stem = self.folder / name / f"{self.seq:06d}"
            cv2.imwrite(str(stem) + ".png", np.ascontiguousarray(frame.rgb[:, :, ::-1]))
            if frame.depth is not None:
                cv2.imwrite(str(stem) + "_depth.png", depth_units(frame.depth))
            if frame.robot is not None:
                cv2.imwrite(str(stem) + "_robot.png", frame.robot.astype(np.uint8) * 255)
            times[name] = frame.t
        self._index.write(json.dumps({"seq": self.seq, "t": times}) + "\n")
        self._index.flush()

    def observation(self, obs: Observation) -> None:
        """Note what perception reported for the last capture (``observations.jsonl``)."""
        if self._observations is None:
            self._observations = (self.folder / OBSERVATIONS_FILE).open("w", encoding="utf-8")
        self._observations.write(json.dumps(observation_record(obs), sort_keys=True) + "\n")
        self._observations.flush()

    def close(self) -> None:
        """Close the capture list and the observations."""
        for f in (self._index, self._observations):
            if f is not None:
                f.close()
        self._index = self._observations = None


class RecordingSource:
    """A source that passes another's frames through and writes each capture."""

    def __init__(self, source: FrameSource, writer: FrameWriter) -> None:
        self.source, self.writer = source, writer

    @property
    def cameras(self) -> Mapping[str, PinholeCamera]:
        """The wrapped source's cameras."""
        return self.source.cameras

    def focus(self, camera: str, windows: list[Window], overview: int) -> None:
        """Pass the hint on to the wrapped source, if it takes one."""
        focus = getattr(self.source, "focus", None)
        if focus is not None:
            focus(camera, windows, overview)

    def read(self) -> Capture | None:
        """The wrapped source's next capture, written first."""
        capture = self.source.read()
        if capture is not None:
            self.writer.write(capture)
        return capture


class RecordedFrames:
    """A ``FrameSource`` reading a folder ``FrameWriter`` wrote (or a user laid out the same way)."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)
        self._cameras: dict[str, PinholeCamera] | None = None
        self._lines: Iterator[tuple[int, str]] | None = None

    @property
    def cameras(self) -> dict[str, PinholeCamera]:
        """The cameras of ``cameras.yaml``."""
        if self._cameras is None:
            path = self.folder / CAMERAS_FILE
            if not path.is_file():
                raise CellbrainError(
                    f"{self.folder}: not a folder of recorded frames (no {CAMERAS_FILE}); record one with "
                    "`cellbrain simulate --perception camera --record DIR --frames`"
                )
            self._cameras = load_cameras(path)
        return self._cameras

    def read(self) -> Capture | None:
        """The next capture in ``frames.jsonl``, or ``None`` after the last."""
        cameras = self.cameras
        if self._lines is None:
            index = self.folder / INDEX_FILE
            if not index.is_file():
                raise CellbrainError(f"{self.folder}: no {INDEX_FILE} (the list of captures)")
            self._lines = enumerate(utf8_text(index.read_bytes(), index).splitlines(), start=1)
        for line_no, line in self._lines:
            if line.strip():
                return self._capture(line_no, line, cameras)
        return None

    def _capture(self, line_no: int, line: str, cameras: dict[str, PinholeCamera]) -> Capture:
        where = str(self.folder / INDEX_FILE)
        try:
            entry = json.loads(line)
            seq, times = int(entry["seq"]), dict(entry["t"])
        except (ValueError, KeyError, TypeError) as exc:
            raise ConfigError(
                [
                    Problem(
                        where,
                        line_no,
                        1,
                        f'expected {{"seq": N, "t": {{camera: time}}}}, found {line[:60]!r} ({exc})',
                    )
                ]
            ) from None
        out = {}
        for name, t in times.items():
            if name not in cameras:
                raise ConfigError([Problem(where, line_no, 1, f"camera {name!r} is not in {CAMERAS_FILE}")])
            cam = cameras[name]
            stem = self.folder / name / f"{seq:06d}"
            png = Path(f"{stem}.png")
            rgb = read_png(png, "RGB")
            if rgb is None or rgb.shape[:2] != (cam.height, cam.width):
                if rgb is not None:
                    found = f"{rgb.shape[1]}x{rgb.shape[0]}"
                else:
                    found = "nothing readable" if png.exists() else "no such file"
                raise CellbrainError(f"{png}: expected a {cam.width}x{cam.height} image, found {found}")
            depth_path = Path(str(stem) + "_depth.png")
            depth = None
            if depth_path.exists():
                units = read_png(depth_path, "")
                if units is None or units.dtype != np.uint16 or units.shape != (cam.height, cam.width):
                    raise CellbrainError(
                        f"{depth_path}: expected a 16-bit {cam.width}x{cam.height} depth image in units of "
                        f"{DEPTH_UNIT} m"
                    )
                depth = depth_metres(units)
            robot_path = Path(str(stem) + "_robot.png")
            robot = None
            if robot_path.exists():
                mask = read_png(robot_path, "L")
                if mask is None or mask.shape != (cam.height, cam.width):
                    raise CellbrainError(f"{robot_path}: expected an 8-bit {cam.width}x{cam.height} mask")
                robot = mask > 127
            out[name] = Frame(np.ascontiguousarray(rgb), depth, cam, float(t), robot)
        return out


def read_png(path: Path, mode: str) -> NDArray[Any] | None:
    """The image at ``path`` as an array (``mode`` "RGB", "L", or "" for as stored: a depth PNG's
    16 bits), or ``None`` if it is missing or not a readable image. Decoded by Pillow, which
    raises on a corrupt file where OpenCV's libpng writes to stderr (a second line beside the
    one-line error); the pixels are the same."""
    from PIL import Image

    try:
        with Image.open(path) as image:
            image.load()
            return np.asarray(image.convert(mode) if mode else image).copy()
    except (OSError, ValueError, Image.DecompressionBombError):
        return None
