"""Colours in CIE Lab: the most likely calibrated colour within a reject distance."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cellbrain.errors import ConfigError
from cellbrain.vision.colour_model import mean_colour
from cellbrain.vision.lab import REJECT, LabModel, calibrate, fit, to_lab


def noisy(rgb, n=400, sigma=6.0, seed=0):
    rng = np.random.default_rng(seed)
    return np.clip(np.asarray(rgb, float) + rng.normal(0, sigma, (n, 3)), 0, 255).astype(np.uint8)


GOLD, YELLOW, ORANGE = (217, 166, 31), (242, 217, 26), (242, 115, 13)


def test_gold_and_yellow_are_told_apart_where_hsv_boxes_merge_them():
    samples = {"gold": noisy(GOLD), "yellow": noisy(YELLOW, seed=1), "orange": noisy(ORANGE, seed=2)}
    colours, pairs = calibrate(samples)
    model = LabModel(colours)
    fresh = {
        name: noisy(rgb, seed=9) for name, rgb in (("gold", GOLD), ("yellow", YELLOW), ("orange", ORANGE))
    }
    for name, px in fresh.items():
        labels = model.classify(px.reshape(-1, 1, 3))[:, 0]
        assert np.mean(labels == model.names.index(name)) > 0.97, name
    assert all(p.separable for p in pairs)
    assert {(p.a, p.b) for p in pairs} == {(a, b) for a in samples for b in samples if a != b}


def test_a_pixel_far_from_every_colour_is_none_of_them():
    model = LabModel(fit({"gold": noisy(GOLD), "yellow": noisy(YELLOW, seed=1)}))
    grey_arm = np.array([[[128, 128, 128], [20, 90, 200]]], dtype=np.uint8)
    assert model.classify(grey_arm).tolist() == [[-1, -1]]
    assert model.classify(np.array([[GOLD]], dtype=np.uint8)).tolist() == [[0]]


@settings(max_examples=30, deadline=None)
@given(st.tuples(st.integers(0, 255), st.integers(0, 255), st.integers(0, 255)))
def test_the_colour_of_a_pixel_is_the_one_it_is_nearest_in_standard_deviations(rgb):
    model = LabModel(
        fit({"gold": noisy(GOLD), "yellow": noisy(YELLOW, seed=1), "white": noisy((240, 240, 240))})
    )
    lab = to_lab(np.array([[rgb]], dtype=np.uint8)).reshape(-1, 3)
    d2 = model.squared(lab)[0]
    label = int(model.classify(np.array([[rgb]], dtype=np.uint8))[0, 0])
    if label >= 0:
        assert d2[label] <= REJECT**2 + 1e-3
        assert label == int(np.argmin(d2 + model._logdet))
    else:
        best = int(np.argmin(d2 + model._logdet))
        assert d2[best] > REJECT**2 - 1e-3


def test_calibration_refuses_colours_that_really_overlap_and_says_by_how_much():
    red, crimson = noisy((204, 20, 20)), noisy((206, 22, 21), seed=3)
    with pytest.raises(ConfigError) as info:
        calibrate({"red": red, "crimson": crimson, "green": noisy((38, 158, 51), seed=4)}, path="cell.yaml")
    lines = [str(p) for p in info.value.problems]
    assert len(lines) == 2  # both directions; green is fine
    assert lines[0].startswith("cell.yaml:1:1: colours ")
    assert "overlap: " in lines[0] and "(ΔE between them " in lines[0]
    assert lines[0].endswith(
        "at most 2% allowed); make them differ more in the palette, or light the cell more evenly"
    )


def test_a_colour_calibrated_on_clean_pixels_keeps_a_minimum_spread():
    (colour,) = fit({"red": np.array([[204, 20, 20]] * 50, dtype=np.uint8)}).values()
    assert np.allclose(np.diag(colour.covariance), 4.0, atol=1e-6)  # MIN_SPREAD², no zero variance


def test_a_face_whose_noisy_pixels_straddle_two_close_colours_takes_the_colour_of_its_mean():
    model = LabModel(
        fit({"gold": noisy(GOLD), "yellow": noisy(YELLOW, seed=1), "skin": noisy((200, 150, 130))})
    )
    allowed = {"gold": 0, "yellow": 1}
    # a yellow face under a light that moves it half way to gold, with strong sensor noise
    lit = (np.asarray(YELLOW) * 0.55 + np.asarray(GOLD) * 0.45).round()
    face = noisy(lit, n=25, sigma=12.0, seed=5)
    votes = model.classify(face.reshape(-1, 1, 3))[:, 0]
    assert 0.2 < np.mean(votes == 0) < 0.5  # a good share of its pixels read as gold
    assert mean_colour(face, model, allowed) == "yellow"
    # pixels of no allowed colour (a hand over a corner) stay out of the mean
    hand = np.tile(np.array([[200, 150, 130]], dtype=np.uint8), (10, 1))
    assert mean_colour(np.concatenate([face, hand]), model, allowed) == "yellow"
    assert mean_colour(hand, model, allowed) is None
    assert mean_colour(face[:5], model, allowed, min_pixels=8) is None
