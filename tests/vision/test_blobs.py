"""Block blobs from a colour-label image: one block, one colour."""

from __future__ import annotations

import numpy as np

from cellbrain.vision.blobs import one_per_block, segment
from cellbrain.vision.camera import PinholeCamera

CAM = PinholeCamera.look_at((0.0, 0.0, 0.5), (0.0, 0.0, 0.0), (-1, 0, 0), 60, (200, 200), 0.1, 4.0)
YELLOW, GOLD = 0, 1
COLOURS = {"yellow": YELLOW, "gold": GOLD}
SIZE = 0.05  # m, a block's side: ~17 px from 0.5 m


def labels_with(*squares: tuple[int, int, int, int, int]) -> np.ndarray:
    """A label image (-1: no colour) with squares (label, u0, v0, u1, v1) painted in order."""
    out = np.full((200, 200), -1, dtype=np.int16)
    for label, u0, v0, u1, v1 in squares:
        out[v0:v1, u0:u1] = label
    return out


def blobs_of(labels: np.ndarray) -> list:
    return segment(labels, COLOURS, None, CAM, band=(0.0, 1.0), min_area=12, top=0.0)


def test_a_block_whose_shaded_edge_reads_as_a_close_colour_is_one_block_of_its_main_colour():
    # a yellow face 17 px wide whose right quarter reads as gold (as under warm light)
    labels = labels_with((YELLOW, 90, 90, 103, 107), (GOLD, 103, 90, 107, 107))
    found = blobs_of(labels)
    assert sorted(b.color for b in found) == ["gold", "yellow"]  # the raw segmentation sees two
    kept = one_per_block(found, SIZE)
    assert [b.color for b in kept] == ["yellow"]


def test_two_blocks_side_by_side_stay_two_blocks():
    # a yellow and a gold block touching: their centres are a whole side apart
    labels = labels_with((YELLOW, 70, 90, 87, 107), (GOLD, 87, 90, 104, 107))
    kept = one_per_block(blobs_of(labels), SIZE)
    assert sorted(b.color for b in kept) == ["gold", "yellow"]
