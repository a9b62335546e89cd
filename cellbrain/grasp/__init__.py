"""Grasp recognition from hand keypoints (thesis chapter 4). torch is imported only by the models."""

from __future__ import annotations

from .dataset import OBJECTS, GraspDataset, normalise, parse_points, write_dataset
from .loading import load_dataset

__all__ = ["OBJECTS", "GraspDataset", "load_dataset", "normalise", "parse_points", "write_dataset"]
