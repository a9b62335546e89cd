"""Hand features: what they ignore (view, size, place) and what restyling changes."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.grasp.features import ASPECT, CHAINS, SIZE, canonical, features, restyle
from cellbrain.grasp.synth import GRASPS, hand_points


def rotation(a: float, b: float, c: float) -> np.ndarray:
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


HAND = hand_points(GRASPS["cube"], 1.0, np.zeros((5, 3)))


def as_image(points: np.ndarray) -> torch.Tensor:
    """Metric points as landmarks on the image's anisotropic scales (the inverse of ASPECT)."""
    return torch.from_numpy(points / np.array(ASPECT))[None]


@settings(max_examples=50, deadline=None)
@given(
    st.tuples(*[st.floats(-3.1, 3.1)] * 3),
    st.floats(0.2, 5.0),
    st.tuples(*[st.floats(-2, 2)] * 3),
)
def test_features_ignore_the_view_the_size_and_the_place(angles, scale, shift):
    moved = HAND @ rotation(*angles).T * scale + np.array(shift)
    a, b = features(canonical(as_image(HAND))), features(canonical(as_image(moved)))
    assert a.shape == (1, SIZE)
    assert torch.allclose(a, b, atol=1e-6)


def test_the_canonical_frame_puts_the_wrist_at_the_origin_and_the_middle_finger_up():
    q = canonical(as_image(HAND))[0]
    assert torch.allclose(q[0], torch.zeros(3, dtype=q.dtype), atol=1e-9)
    assert torch.allclose(q[9], torch.tensor([0.0, 1.0, 0.0], dtype=q.dtype), atol=1e-9)


def test_different_grasps_have_different_features():
    other = hand_points(GRASPS["bottle"], 1.0, np.zeros((5, 3)))
    assert (features(canonical(as_image(HAND))) - features(canonical(as_image(other)))).abs().max() > 0.1


def test_restyle_bends_fingers_but_keeps_the_palm_and_is_seeded():
    q = canonical(as_image(np.stack([HAND] * 64).reshape(-1, 3)).reshape(64, 21, 3))
    a = restyle(q, torch.Generator().manual_seed(1))
    b = restyle(q, torch.Generator().manual_seed(1))
    assert torch.equal(a, b)
    palm = [0, *[c[1] for c in CHAINS], CHAINS[0][2]]  # wrist, finger bases, thumb MCP
    assert torch.allclose(a[:, palm[:-1]], q[:, palm[:-1]])
    tips = [c[-1] for c in CHAINS]
    assert (a[:, tips] - q[:, tips]).norm(dim=-1).mean() > 0.02
