"""Camera perception on rendered frames of the cell."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from cellbrain.flags import parse_flags
from cellbrain.sim.calibrate import calibrate_layout
from cellbrain.sim.camera_perception import CameraPerception, Realism
from cellbrain.sim.layout import load_layout
from cellbrain.sim.operator import Operator, profile
from cellbrain.sim.perception import OraclePerception
from cellbrain.sim.world import SimWorld


def rig(world, flag="Peru", **kw):
    op = Operator(
        world,
        world.flags.flag(flag),
        profile("default"),
        np.random.default_rng(0),
        lambda: "",
        lambda: (0.0, 0.0, 0.5),
    )
    oracle = OraclePerception(world, op, lambda: ((0.05, 0.35, 0.45), (0.0, 0.0, 0.0)))
    return op, CameraPerception(world, op, oracle, **kw)


def test_every_block_of_the_default_palette_is_detected(world):
    _, cam = rig(world)
    for _ in range(3):
        obs = cam.observe(0.0)
    assert obs.stock == dict(world.flags.inventory)
    assert cam.report()["block_detection_f1"] == 1.0
    assert {b.color for b in cam.last_blobs} == set(world.flags.inventory)


def test_new_colour_names_after_calibration():
    fs = parse_flags(
        "inventory: {teal: 2, mauve: 1, ochre: 2}\nflags:\n  A: [teal, mauve, ochre]\n", "new.yaml"
    )
    layout = load_layout()
    layout = dataclasses.replace(layout, hsv=calibrate_layout(layout, fs))
    world = SimWorld(layout, fs)
    world.setup()
    try:
        _, cam = rig(world, flag="A")
        for _ in range(3):
            obs = cam.observe(0.0)
        assert obs.stock == {"teal": 2, "mauve": 1, "ochre": 2}
    finally:
        world.close()


def test_missing_ranges_are_a_clear_error(flags):
    layout = dataclasses.replace(load_layout(), hsv={})
    world = SimWorld(layout, flags)
    world.setup()
    try:
        with pytest.raises(Exception, match="run `cellbrain perception calibrate`"):
            rig(world)
    finally:
        world.close()


def test_removed_block_is_seen_missing_and_handover_block_seen(world):
    _, cam = rig(world)
    slot = world.blocks["white#1"].slot
    world.move_body(world.hand, (slot.x, slot.y, 0.12))  # something reaches over the slot...
    cam.observe(0.0)
    x, y = world.layout.handover["left"]
    world.move_body(
        world.blocks["white#1"].body, (x, y, world.layout.block_size / 2)
    )  # ...and takes the block
    world.move_body(world.hand, (1.2, -0.3, 0.2))
    for _ in range(3):
        obs = cam.observe(0.0)
    assert obs.stock["white"] == 0
    assert ("handover_left", "white") in {(p, c) for p, c in cam.pool.frames[-1]}


def test_a_block_that_vanishes_untouched_stays_counted(world):
    """Only a missed detection can make a block vanish with nothing over its slot."""
    _, cam = rig(world)
    world.move_body(world.blocks["yellow#1"].body, (3.0, 3.0, -1.0))
    for _ in range(3):
        obs = cam.observe(0.0)
    assert obs.stock["yellow"] == 1  # the belief holds...
    assert not any(color == "yellow" for _, color in cam.pool.frames[-1])  # ...though nothing is detected


def _hover(world, op, cam, color, frames):
    x, y, _ = world.position(world.signals[color])
    events = []
    for _ in range(frames):
        op.hand = (x, y, 0.09)
        world.move_body(world.hand, op.hand)
        events += cam.observe(0.0).hovers
    op.hand = op.rest_position()
    world.move_body(world.hand, op.hand)
    for _ in range(2):
        events += cam.observe(0.0).hovers
    return events


def test_hover_events_from_scripted_hand_motion(world):
    op, cam = rig(world)
    assert _hover(world, op, cam, "green", 1) == []  # passing over
    (first,) = _hover(world, op, cam, "green", 6)
    (second,) = _hover(world, op, cam, "violet", 6)
    assert (first.color, second.color) == ("green", "violet")
    assert second.seq > first.seq


def test_side_changes_with_the_operator(world):
    op, cam = rig(world)
    sides = []
    for side in ("right", "left"):
        op.body = op.body_position(side)
        world.move_body(world.body, op.body)
        for _ in range(4):
            sides.append(cam.observe(0.0).user_side)
    assert sides[:4] == ["right"] * 4 and sides[-1] == "left"


def test_block_in_hand_colour(world):
    op, cam = rig(world)
    assert cam.observe(0.0).in_hand is None
    op.carrying = "green#1"
    world.set_kinematic(world.blocks["green#1"].body, True)
    op.hand = (1.15, -0.2, 0.25)
    world.move_body(world.hand, op.hand)
    world.move_body(world.blocks["green#1"].body, (op.hand[0], op.hand[1], op.hand[2] - 0.06))
    assert cam.observe(0.0).in_hand == "green"


def test_realism_lowers_detection(world):
    _, clean = rig(world)
    for _ in range(3):
        clean.observe(0.0)
    f1 = []
    for seed in range(4):
        _, cam = rig(world, realism=Realism.parse("lighting,noise"), rng=np.random.default_rng(seed))
        for _ in range(3):
            cam.observe(0.0)
        f1.append(cam.report()["block_detection_f1"])
    assert clean.report()["block_detection_f1"] == 1.0
    assert np.mean(f1) < 0.97


def test_realism_parse_rejects_unknown_options():
    with pytest.raises(ValueError, match="unknown realism option 'fog'"):
        Realism.parse("noise,fog")


def test_camera_episode_completes(flags, rules):
    from cellbrain.sim import SimConfig, Simulation

    with Simulation(SimConfig(flags=flags, rules=rules, policy="oracle", perception="camera")) as sim:
        m = sim.run_episode(0, 4, target="Italy")
    assert m["completed"], m["failure"]
    assert m["built"] == ["green", "white", "red"]
    for key in ("hover_precision", "hover_recall", "side_accuracy", "block_detection_f1"):
        assert m["perception"][key] >= 0.95, (key, m["perception"])


def test_calibrate_cli_writes_ranges_and_keeps_the_rest(tmp_path):
    import subprocess
    import sys

    from cellbrain.assets import asset

    layout = tmp_path / "cell.yaml"
    original = asset("sim", "cell.yaml").read_text()
    stripped = original[: original.index("perception:")]
    layout.write_text(stripped)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "calibrate", "--layout", str(layout)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    text = layout.read_text()
    assert text.startswith(stripped) and "perception:" in text
    assert load_layout(layout).hsv == load_layout().hsv


def test_calibrate_cli_fails_clearly_for_inseparable_colours(tmp_path):
    import subprocess
    import sys

    from cellbrain.assets import asset

    layout = tmp_path / "cell.yaml"
    text = (
        asset("sim", "cell.yaml")
        .read_text()
        .replace("orange: [0.95, 0.45, 0.05]", "orange: [0.80, 0.09, 0.08]")
    )
    layout.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "calibrate", "--layout", str(layout)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    first = proc.stderr.splitlines()[0]
    assert first.startswith(f"{layout}:1:1: colours 'red' and 'orange' cannot be separated")
    assert "Traceback" not in proc.stderr
    assert layout.read_text() == text  # nothing written


def test_operator_starting_the_flag_is_seen_through_the_front_camera(flags, rules):
    from cellbrain.sim import SimConfig, Simulation

    config = SimConfig(
        flags=flags, rules=rules, policy="reactive", perception="camera", operator=profile("starts_flags")
    )
    with Simulation(config) as sim:
        m = sim.run_episode(0, 2, target="Ireland")
    assert m["completed"], m["failure"]
    assert m["built"] == ["green", "white", "orange"]
    assert m["explicit_requests"] == 2  # the robot fetched only stripes 2 and 3


def test_realism_needs_camera_perception():
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "simulate", "--realism", "noise"], capture_output=True, text=True
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "cellbrain: error: --realism applies to --perception camera"


@pytest.mark.slow
def test_cli_camera_episodes_meet_the_quality_bar():
    import json
    import subprocess
    import sys

    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "simulate",
            "--perception",
            "camera",
            "--episodes",
            "2",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-400:]
    doc = json.loads(proc.stdout)
    assert all(e["completed"] for e in doc["episodes"])
    for key in ("hover_precision", "hover_recall", "side_accuracy", "block_detection_f1"):
        assert doc["summary"]["perception"][key] >= 0.95, key
