"""Camera perception's judgements that need no frames."""

from __future__ import annotations

from cellbrain.vision.perception import could_be_held


def test_a_colour_all_of_whose_blocks_are_seen_in_the_stock_is_not_in_the_hand():
    """Issue 21: the front camera read something dark beside the empty hand as a black block while the
    only black block stood in its slot; the cell counted a black stripe placed (close colours,
    all realism, seed 211) and the flag never finished."""
    inventory = {"black": 1, "red": 2}
    assert not could_be_held("black", {"black": 1, "red": 2}, (), inventory)
    assert could_be_held("black", {"black": 0, "red": 2}, (), inventory)  # delivered: it may be held
    assert could_be_held("red", {"black": 1, "red": 1}, (), inventory)  # one of two red is out
    assert could_be_held("black", {"black": 1, "red": 2}, ("black",), inventory)  # unsure of its slot
