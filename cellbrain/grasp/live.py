"""Live keypoints from MediaPipe's hand landmarker (the ``[mediapipe]`` extra; the user supplies
the ``hand_landmarker.task`` model file). Produces the same (21, 3) stream as the dataset."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ConfigError
from .dataset import mirror


class HandLandmarker:
    """``keypoints(rgb)`` gives the working hand's 21 landmarks (x, y, z) or ``None``.

    ``hand="left"`` is for a left-handed operator: their hand is returned mirrored
    (:func:`cellbrain.grasp.dataset.mirror`), as the right hand the models were trained on.
    Construction does no I/O; ``setup()`` checks the model file and loads MediaPipe.
    """

    def __init__(self, model: str | Path, *, hands: int = 2, hand: str = "right") -> None:
        if hand not in ("left", "right"):
            raise ValueError(f"hand must be 'left' or 'right', found {hand!r}")
        self.model = Path(model)
        self.hands = hands
        self.hand = hand
        self._landmarker: Any = None
        self._mp: Any = None

    def setup(self) -> None:
        if not self.model.is_file():
            raise ConfigError(
                "hand landmarker model not found; download hand_landmarker.task from MediaPipe",
                path=self.model,
            )
        if not zipfile.is_zipfile(self.model):
            raise ConfigError("not a MediaPipe .task model (expected a zip bundle)", path=self.model)
        try:
            import mediapipe as mp
        except ImportError:
            raise ConfigError(
                "MediaPipe is not installed; pip install 'cellbrain[mediapipe]'", path=self.model
            ) from None
        vision = mp.tasks.vision
        options = vision.HandLandmarkerOptions(
            base_options=mp.tasks.BaseOptions(model_asset_path=str(self.model)), num_hands=self.hands
        )
        try:
            self._landmarker = vision.HandLandmarker.create_from_options(options)
        except Exception as exc:  # MediaPipe reports a bad bundle with a RuntimeError/ValueError
            raise ConfigError(
                f"MediaPipe could not load the model: {str(exc).splitlines()[0]}", path=self.model
            ) from None
        self._mp = mp

    def keypoints(self, rgb: NDArray[np.uint8]) -> NDArray[np.float64] | None:
        if self._landmarker is None:
            self.setup()
        mp = self._mp
        image = mp.Image(image_format=mp.ImageFormat.SRGB, data=np.ascontiguousarray(rgb))
        result = self._landmarker.detect(image)
        found = None
        for landmarks, handed in zip(result.hand_landmarks, result.handedness, strict=False):
            if handed and handed[0].category_name.lower() == self.hand:
                found = landmarks
                break
        if found is None and result.hand_landmarks:
            found = result.hand_landmarks[0]
        if found is None:
            return None
        points = np.array([[p.x, p.y, p.z] for p in found], dtype=np.float64)
        return mirror(points) if self.hand == "left" else points
