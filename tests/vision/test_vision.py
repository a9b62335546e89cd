from __future__ import annotations

import numpy as np
import pytest

from cellbrain.vision.colors import HsvRange, calibrate, fit_range
from cellbrain.vision.hover import HoverDetector, Pool, SideDetector


def test_hue_wrap_for_red():
    r = HsvRange((173, 100, 100), (7, 255, 255))
    hsv = np.array([[[0, 200, 200], [178, 200, 200], [10, 200, 200], [90, 200, 200]]], dtype=np.uint8)
    assert r.mask(hsv).tolist() == [[True, True, False, False]]


def test_fit_range_for_achromatic_colour_spans_all_hues():
    white = np.array([[0, 3, 240], [90, 5, 235]], dtype=np.uint8)
    r = fit_range(white)
    assert r.lo[0] == 0 and r.hi[0] == 180 and r.hi[1] < 60


def test_calibration_refuses_colours_it_cannot_separate():
    red = np.array([[0, 230, 190]] * 10, dtype=np.uint8)
    crimson = np.array([[1, 228, 185]] * 10, dtype=np.uint8)
    green = np.array([[60, 200, 150]] * 10, dtype=np.uint8)
    assert set(calibrate({"red": red, "green": green})) == {"red", "green"}
    from cellbrain.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        calibrate({"red": red, "crimson": crimson, "green": green}, path="cell.yaml")
    assert str(info.value.problems[0]).startswith(
        "cell.yaml:1:1: colours 'red' and 'crimson' cannot be separated: 100% of 'crimson' pixels"
    )


def test_hover_needs_a_deliberate_cover_then_reveal():
    d = HoverDetector(min_covered=3)
    frames = [1.0, 0.1, 1.0, 1.0]  # a hand passing over for one frame
    assert [d.update(f, True) for f in frames] == [False] * 4
    frames = [1.0, 0.1, 0.0, 0.1, 0.0, 0.4, 0.9, 1.0]  # covered 5 frames, flicker at 0.4, then visible
    assert [d.update(f, True) for f in frames] == [False] * 6 + [True, False]
    # covered by something that is not a hand (the robot): no gesture
    d = HoverDetector()
    assert not any(d.update(f, False) for f in [0.0] * 6 + [1.0])


def test_a_cover_the_hand_only_passed_or_that_rests_too_long_is_no_hover():
    """Issue 21: the resting arm (occlusion) covered a signal block while the hand passed near:
    revealed seconds later, it read as a hover (close colours, precision 0.85)."""
    d = HoverDetector()
    passing = [True, True] + [False] * 8  # the hand near at the start of the cover only
    covered = [0.0] * 10
    assert not any(d.update(f, h) for f, h in zip(covered, passing, strict=True))
    assert not d.update(1.0, False)
    d = HoverDetector(max_covered=30)
    assert not any(d.update(0.0, True) for _ in range(40))  # 4 s under something: resting, not a gesture
    assert not d.update(1.0, True)
    d = HoverDetector()
    held = [True] * 6 + [False] * 4  # the hand there for most of the cover: a hover
    assert not any(d.update(0.0, h) for h in held)
    assert d.update(1.0, False)


def test_a_hover_over_a_block_something_else_already_hides_is_the_hand_held_over_it_then_gone():
    """Issue 21: the operator's other arm rested on the signal block it then hovered; the block
    was never revealed, so the hover was missed (default set, all realism, recall 0.92)."""
    d = HoverDetector()
    hidden = [d.update(0.0, False) for _ in range(5)]  # the resting arm over it, no hand
    held = [d.update(0.0, True, True) for _ in range(8)]  # the hand held over it
    assert not any(hidden + held)
    # the hand gone for three frames, the block still hidden: the hover
    assert [d.update(0.0, False) for _ in range(3)] == [False, False, True]
    assert not any(d.update(0.0, False) for _ in range(10))  # one hover, not one per frame
    # a frame or two in which too little of the hand was seen do not split a hover in two
    dwell = [True] * 4 + [False, False] + [True] * 4 + [False] * 3
    assert [d.update(0.0, h, h) for h in dwell] == [False] * 12 + [True]


def test_over_a_hidden_block_a_passing_hand_or_one_over_its_neighbour_is_no_hover():
    d = HoverDetector()
    for _ in range(5):
        d.update(0.0, False)
    assert not any(d.update(0.0, True, True) for _ in range(2))  # passing: two frames
    assert not any(d.update(0.0, False) for _ in range(3))
    # hovering the next block: near this one, but not over it
    assert not any(d.update(0.0, True, False) for _ in range(8))
    assert not any(d.update(0.0, False) for _ in range(3))
    # something resting and the hand over it for longer than a gesture lasts
    assert not any(d.update(0.0, True, True) for _ in range(40))
    assert not any(d.update(0.0, False) for _ in range(3))


def test_a_hidden_block_shown_again_goes_back_to_covers_and_reveals():
    d = HoverDetector()
    for _ in range(5):
        d.update(0.0, False)
    assert not d.update(1.0, False)  # what hid it went away
    frames = [0.0] * 5 + [1.0]  # then an ordinary hover: covered by the hand, revealed
    assert [d.update(f, True) for f in frames] == [False] * 5 + [True]


def test_side_hysteresis():
    s = SideDetector(margin=0.08, confirm=3)
    seq = [0.4, 0.3, -0.02, -0.05, -0.3, -0.3, -0.3, -0.3]
    assert [s.update(y) for y in seq] == ["left"] * 6 + ["right", "right"]
    assert s.update(None) == "right"


def test_pool_majority():
    pool = Pool(3)
    a, b = ("s1", "red"), ("s2", "red")
    assert pool.update(frozenset({a, b})) == {a, b}
    assert pool.update(frozenset({a})) == {a}  # b in 1 of 2 frames: not a majority
    assert pool.update(frozenset({a, b})) == {a, b}  # b in 2 of 3
    assert pool.update(frozenset({b})) == {a, b}  # a in 2 of the last 3
    assert pool.update(frozenset({b})) == {b}


def test_pool_with_hold_keeps_an_item_through_one_missed_frame():
    pool = Pool(3, hold=True)
    a = ("s1", "red")
    assert pool.update(frozenset({a})) == {a}  # 1 of 1
    assert pool.update(frozenset()) == {a}  # held: seen in 1 of the last 2
    assert pool.update(frozenset()) == {a}  # still in the window of 3
    assert pool.update(frozenset()) == set()  # gone from the window: dropped
    assert pool.update(frozenset({a})) == set()  # 1 of 3 is not enough to come back


@pytest.mark.parametrize(
    ("pixels", "expect"),
    [
        ([[30, 200, 12], [120, 40, 25], [0, 0, 8]], ((0, 0, 0), (180, 255, 94))),  # black: value only
        ([[0, 3, 240], [90, 5, 235]], ((0, 0, 165), (180, 49, 255))),  # white: saturation and value
        ([[10, 8, 128], [100, 6, 126]], ((0, 0, 56), (180, 52, 197))),  # grey
    ],
)
def test_dark_and_unsaturated_colours_are_told_by_value_and_saturation(pixels, expect):
    r = fit_range(np.array(pixels, dtype=np.uint8))
    assert (r.lo, r.hi) == expect


def test_named_colours_and_a_clear_error_for_unknown_ones():
    from cellbrain.errors import UnknownNameError
    from cellbrain.sim.layout import load_layout
    from cellbrain.vision.palette import NAMED_COLOURS

    layout = load_layout()
    assert {"black", "blue", "gold", "purple"} <= set(NAMED_COLOURS)
    assert layout.color("gold") == NAMED_COLOURS["gold"]
    assert layout.color("red") == layout.palette["red"]  # the layout's palette comes first
    with pytest.raises(UnknownNameError) as info:
        layout.color("blak")
    assert str(info.value).startswith(
        "unknown colour 'blak'; did you mean 'black'? (valid: black, blue, brown,"
    )
