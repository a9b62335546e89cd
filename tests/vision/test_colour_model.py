"""White balance of a sensor that clips: a clipped channel is a range, not a value."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.vision.colors import HsvModel, HsvRange
from cellbrain.vision.colour_model import CLIPPED, Balanced, apply_gains, mean_colour, white_balance
from cellbrain.vision.lab import LabModel, fit

WHITE, YELLOW, SKIN, BLUE = (222, 222, 222), (226, 222, 30), (215, 160, 135), (25, 45, 160)
BRIGHTER = 1.5  # a light half as bright again as the calibration's
GAINS = np.full(3, 1 / BRIGHTER, dtype=np.float32)  # what the table's median asks for under it


def noisy(rgb, n=400, sigma=6.0, seed=0, scale=1.0):
    """Pixels of a surface of colour ``rgb`` under a light ``scale`` times the calibration's,
    with sensor noise, clipped as a sensor clips."""
    rng = np.random.default_rng(seed)
    lit = np.asarray(rgb, float) * scale + rng.normal(0, sigma, (n, 3))
    return np.clip(lit, 0, 255).astype(np.uint8).reshape(-1, 1, 3)


def model():
    return LabModel(
        fit(
            {
                "white": noisy(WHITE),
                "yellow": noisy(YELLOW, seed=1),
                "skin": noisy(SKIN, seed=2),
                "blue": noisy(BLUE, seed=3),
            }
        )
    )


def share(labels, m, name):
    return float(np.mean(labels == m.names.index(name)))


def test_a_white_block_clipped_under_a_bright_light_is_white_not_the_grey_its_gains_make_it():
    m = model()
    raw = noisy(WHITE, seed=7, scale=BRIGHTER)
    assert (raw >= 250).mean() > 0.8  # the sensor clipped nearly all of it
    darkened = m.classify(apply_gains(raw, GAINS))
    assert share(darkened, m, "white") < 0.05  # 255 x 0.67: a grey, taken for skin or nothing
    balanced = white_balance(raw, GAINS)
    assert balanced.ceiling is not None
    assert share(balanced.classify(m), m, "white") > 0.95


def test_a_yellow_block_clipped_in_red_and_green_is_yellow_and_its_blue_is_still_measured():
    m = model()
    raw = noisy(YELLOW, seed=8, scale=BRIGHTER)
    assert share(m.classify(apply_gains(raw, GAINS)), m, "yellow") < 0.05
    balanced = white_balance(raw, GAINS)
    assert share(balanced.classify(m), m, "yellow") > 0.95
    # blue was never near clipping: its range is its value alone
    assert balanced.ceiling is not None
    assert (balanced.ceiling[..., 2] == balanced.rgb[..., 2]).all()


def test_nothing_clipped_or_no_darkening_gains_leave_no_range():
    dark = noisy(BLUE, seed=4, scale=1.2)
    assert dark.max() < CLIPPED
    assert white_balance(dark, GAINS).ceiling is None
    bright = noisy(WHITE, seed=5, scale=BRIGHTER)
    assert white_balance(bright, None).ceiling is None
    assert white_balance(bright, np.full(3, 1.2, dtype=np.float32)).ceiling is None
    np.testing.assert_array_equal(white_balance(bright, GAINS).rgb, apply_gains(bright, GAINS))


def test_a_range_never_makes_a_colour_fit_worse_and_a_range_of_one_value_changes_nothing():
    m = model()
    rng = np.random.default_rng(11)
    rgb = rng.integers(0, 256, (300, 3)).astype(np.uint8)
    top = np.maximum(rgb, rng.integers(0, 256, (300, 3))).astype(np.uint8)
    plain = m.squared(m_lab(rgb))
    assert (m.censored(rgb, top) <= plain + 1e-3).all()
    np.testing.assert_allclose(m.censored(rgb, rgb), plain, rtol=1e-5, atol=1e-3)
    np.testing.assert_array_equal(
        m.classify(rgb.reshape(-1, 1, 3), rgb.reshape(-1, 1, 3)), m.classify(rgb.reshape(-1, 1, 3))
    )


def m_lab(rgb):
    from cellbrain.vision.lab import to_lab

    return to_lab(rgb.reshape(-1, 1, 3)).reshape(-1, 3)


@settings(max_examples=40, deadline=None)
@given(st.tuples(*[st.integers(0, 255)] * 3), st.tuples(*[st.integers(0, 255)] * 3))
def test_a_pixel_in_a_range_takes_a_colour_that_fits_some_value_of_that_range(low, high):
    m = model()
    rgb = np.array([[low]], dtype=np.uint8)
    top = np.maximum(rgb, np.array([[high]], dtype=np.uint8))
    label = int(m.classify(rgb, top)[0, 0])
    if label >= 0:  # some value between rgb and top lies within the reject distance of it
        assert m.censored(rgb.reshape(-1, 3), top.reshape(-1, 3))[0, label] <= 25.0 + 1e-3


def test_the_face_of_a_clipped_block_takes_the_colour_of_its_mean_within_the_mean_range():
    m = model()
    allowed = {"white": 0, "yellow": 1}
    face = white_balance(noisy(YELLOW, n=25, sigma=12.0, seed=9, scale=BRIGHTER), GAINS)
    assert mean_colour(face, m, allowed) == "yellow"
    assert mean_colour(face.rgb, m, allowed) is None  # without its range: a dull olive
    assert isinstance(face[2:5], Balanced) and face[2:5].rgb.shape == (3, 1, 3)


def test_the_hsv_model_takes_a_clipped_pixel_at_the_middle_of_its_range():
    hsv = HsvModel({"white": HsvRange((0, 0, 200), (179, 40, 255))})
    rgb = np.array([[[170, 170, 170]]], dtype=np.uint8)
    assert hsv.classify(rgb).tolist() == [[-1]]
    assert hsv.classify(rgb, np.full_like(rgb, 255)).tolist() == [[0]]


def test_close_colours_clipped_in_their_bright_channels_stay_apart():
    """Gold, yellow and orange under a light 1.3x the calibration's: yellow's red and green and
    orange's red clip; darkened, both leave their colours; as ranges all three are read right
    (gold's green, below the clip, still tells it from yellow)."""
    gold, yellow, orange = (217, 166, 31), (242, 217, 26), (242, 115, 13)
    m = LabModel(fit({"gold": noisy(gold), "yellow": noisy(yellow, seed=1), "orange": noisy(orange, seed=2)}))
    gains = np.full(3, 1 / 1.3, dtype=np.float32)
    for name, rgb in (("gold", gold), ("yellow", yellow), ("orange", orange)):
        raw = noisy(rgb, seed=7, scale=1.3)
        assert share(white_balance(raw, gains).classify(m), m, name) > 0.97, name
        if name != "gold":
            assert share(m.classify(apply_gains(raw, gains)), m, name) < 0.05, name
