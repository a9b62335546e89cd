"""Frame sources for real cameras: a video file or a USB camera through OpenCV, an Intel
RealSense through ``pyrealsense2`` (the optional extra ``[realsense]``), and ``open_source``,
which turns ``perception run --source`` text into a source.

A colour-only source (video, USB) delivers frames without depth: perception then skips its
height checks and does not judge the operator's side. Where the camera is (its pose) and its
intrinsics come from a camera file (``--camera FILE``) or the layout's ``top`` camera; a
RealSense reports its own intrinsics and takes only its pose from there.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CellbrainError
from .camera import PinholeCamera
from .frames import Capture, Frame
from .recording import RecordedFrames

Clock = Callable[[], float]


class OpenCVSource:
    """Frames of a video file (capture time from its timestamps) or a camera device (``clock``
    at capture: give the cell's clock so that the hand's capture time is on it; default the
    monotonic seconds since the first frame) through ``cv2.VideoCapture``; one camera, ``name``."""

    def __init__(
        self, target: str | int, camera: PinholeCamera, name: str = "top", clock: Clock | None = None
    ) -> None:
        self.target, self.camera, self.name, self.clock = target, camera, name, clock
        self._cap: Any = None
        self._t0: float | None = None

    @property
    def cameras(self) -> dict[str, PinholeCamera]:
        """The one camera, as described."""
        return {self.name: self.camera}

    def _open(self) -> Any:
        import cv2

        # FFmpeg's own log (read when OpenCV first uses it) printed "[mov,mp4,...] moov atom not
        # found" above our one line for a broken file; set the variable yourself to see it
        os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")
        level = cv2.utils.logging.getLogLevel()
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)  # its warnings: our one line
        try:
            cap = cv2.VideoCapture(self.target)
        finally:
            cv2.utils.logging.setLogLevel(level)
        if not cap.isOpened():
            what = f"camera {self.target}" if isinstance(self.target, int) else f"video {self.target}"
            raise CellbrainError(f"cannot open {what} with OpenCV: not found or not a format it reads")
        return cap

    def read(self) -> Capture | None:
        """The next frame, or ``None`` at the end of a video."""
        import cv2

        if self._cap is None:
            self._cap = self._open()
        ok, bgr = self._cap.read()
        if not ok:
            return None
        h, w = bgr.shape[:2]
        if (w, h) != (self.camera.width, self.camera.height):
            raise CellbrainError(
                f"{self.target}: frames are {w}x{h} but camera {self.name!r} is described as "
                f"{self.camera.width}x{self.camera.height}; give the camera file that matches it "
                "(--camera FILE)"
            )
        if isinstance(self.target, int) and self.clock is not None:
            t = self.clock()
        elif isinstance(self.target, int):
            now = time.monotonic()
            self._t0 = now if self._t0 is None else self._t0
            t = now - self._t0
        else:
            t = float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
        rgb = np.ascontiguousarray(bgr[:, :, ::-1])
        return {self.name: Frame(rgb, None, self.camera, t)}

    def close(self) -> None:
        """Release the video or device."""
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def import_realsense() -> Any:
    """``pyrealsense2``, or a one-line ``CellbrainError`` saying how to install it."""
    try:
        import pyrealsense2  # type: ignore[import-not-found]
    except ImportError:
        raise CellbrainError(
            "--source realsense needs the RealSense SDK's Python package: pip install 'cellbrain[realsense]' "
            "(pyrealsense2)"
        ) from None
    return pyrealsense2


class RealSenseSource:
    """Aligned colour and depth from a RealSense (``pyrealsense2``): intrinsics and depth scale
    from the device, the pose from ``camera`` (a camera file or the layout); capture times on
    ``clock`` when given (the cell's), else the device's clock from the first frame."""

    def __init__(
        self,
        camera: PinholeCamera,
        size: tuple[int, int] = (640, 480),
        fps: int = 30,
        clock: Clock | None = None,
    ) -> None:
        self.pose, self.size, self.fps, self.clock = camera, size, fps, clock
        self._rs: Any = None
        self._pipeline: Any = None
        self._align: Any = None
        self._scale = 0.001
        self._camera: PinholeCamera | None = None
        self._t0: float | None = None

    @property
    def cameras(self) -> dict[str, PinholeCamera]:
        """The camera with the device's intrinsics (starts the device)."""
        if self._camera is None:
            self._start()
        assert self._camera is not None
        return {"top": self._camera}

    def _start(self) -> None:
        rs = self._rs = import_realsense()
        pipeline, config = rs.pipeline(), rs.config()
        w, h = self.size
        config.enable_stream(rs.stream.color, w, h, rs.format.rgb8, self.fps)
        config.enable_stream(rs.stream.depth, w, h, rs.format.z16, self.fps)
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise CellbrainError(f"cannot start the RealSense: {exc}") from None
        self._pipeline, self._align = pipeline, rs.align(rs.stream.color)
        self._scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self._camera = replace(
            self.pose,
            width=int(intr.width),
            height=int(intr.height),
            fx=float(intr.fx),
            fy=float(intr.fy),
            cx=float(intr.ppx),
            cy=float(intr.ppy),
            distortion=tuple(float(c) for c in intr.coeffs),
        )

    def read(self) -> Capture | None:
        """The next aligned colour and depth frame."""
        if self._pipeline is None:
            self._start()
        frames = self._align.process(self._pipeline.wait_for_frames())
        color, depth = frames.get_color_frame(), frames.get_depth_frame()
        if not color or not depth:
            return None
        assert self._camera is not None
        stamp = float(frames.get_timestamp()) / 1000.0  # device clock, ms
        self._t0 = stamp if self._t0 is None else self._t0
        rgb = np.ascontiguousarray(np.asanyarray(color.get_data()))
        metres = (np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(self._scale)).astype(
            np.float32
        )
        t = self.clock() if self.clock is not None else stamp - self._t0
        return {"top": Frame(rgb, metres, self._camera, t)}

    def close(self) -> None:
        """Stop the device."""
        if self._pipeline is not None:
            self._pipeline.stop()
            self._pipeline = None


def open_source(spec: str, camera: PinholeCamera | None, clock: Clock | None = None) -> Any:
    """The source ``perception run --source`` names: a folder of recorded frames, ``opencv:N``
    (camera device N), ``realsense``, or a video file. ``camera`` describes a colour camera's
    intrinsics and pose (and a RealSense's pose); live cameras stamp frames with ``clock``."""
    if spec == "realsense":
        import_realsense()
        if camera is None:
            raise CellbrainError(
                "--source realsense needs the camera's pose: give --camera FILE or a layout with a "
                "'top' camera"
            )
        return RealSenseSource(camera, clock=clock)
    path = Path(spec)
    if path.is_dir():
        return RecordedFrames(path)
    if spec.startswith("opencv:"):
        index = spec.removeprefix("opencv:")
        if not index.isdigit():
            raise CellbrainError(f"--source opencv:N needs a camera number N, found {spec!r}")
        target: str | int = int(index)
    elif path.is_file():
        target = str(path)
    else:
        raise CellbrainError(
            f"--source {spec!r}: no such folder or video file; expected a folder of recorded frames, "
            "a video file, opencv:N or realsense"
        )
    if camera is None:
        raise CellbrainError(f"--source {spec}: a colour camera needs its description: give --camera FILE")
    return OpenCVSource(target, camera, clock=clock if isinstance(target, int) else None)
