"""Camera perception on rendered frames of the cell."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from cellbrain.flags import parse_flags
from cellbrain.sim.calibrate import calibrate_layout
from cellbrain.sim.layout import load_layout
from cellbrain.sim.operator import Operator, profile
from cellbrain.sim.render import Realism, SceneRenderer
from cellbrain.sim.scoring import PerceptionScore
from cellbrain.sim.world import SimWorld
from cellbrain.vision.perception import CameraPerception


class OnlyFrames:
    """The one thing camera perception may hold of the simulation: a source of frames (and, as
    any source may, the cameras it has; the renderer also takes focus hints)."""

    def __init__(self, renderer: SceneRenderer) -> None:
        self._read, self._focus = renderer.read, renderer.focus
        self.cameras = renderer.cameras

    def read(self):
        return self._read()

    def focus(self, camera, windows, overview):
        self._focus(camera, windows, overview)


def rig(world, flag="Peru", realism=None, rng=None):
    op = Operator(
        world,
        world.flags.flag(flag),
        profile("default"),
        np.random.default_rng(0),
        lambda: "",
        lambda: (0.0, 0.0, 0.5),
    )
    renderer = OnlyFrames(SceneRenderer(world, realism, rng))
    return op, CameraPerception(world.layout, world.flags, renderer)


def scored(world, op, cam, frames=3):
    score = PerceptionScore()
    for i in range(frames):
        obs = cam.observe(i * 0.1)
        score.tick(world, op, cam.last_seen, cam.last_side)
    return obs, score.report([], [])


def test_every_block_of_the_default_palette_is_detected(world):
    op, cam = rig(world)
    obs, report = scored(world, op, cam)
    assert obs.stock == dict(world.flags.inventory) and obs.uncertain == ()
    assert report["block_detection_f1"] == 1.0
    assert {b.color for b in cam.last_blobs} == set(world.flags.inventory)


def test_camera_perception_holds_nothing_of_the_simulation_but_a_frame_source(world):
    import inspect

    from cellbrain.sim.perception import OraclePerception

    assert list(inspect.signature(CameraPerception).parameters) == ["layout", "flags", "source"]
    _op, cam = rig(world)
    cam.observe(0.0)
    forbidden = (SimWorld, Operator, OraclePerception, SceneRenderer)
    held = [name for name, value in vars(cam).items() if isinstance(value, forbidden)]
    assert held == [] and isinstance(cam.source, OnlyFrames)


def test_the_stock_belief_starts_from_the_first_frames(world):
    """Blocks moved before the first frame are counted where the camera sees them, not where
    the layout put them."""
    world.move_body(world.blocks["yellow#1"].body, (3.0, 3.0, -1.0))  # gone before anyone looked
    world.move_body(world.blocks["green#1"].body, world.layout.slot_position(12))  # an empty slot
    _, cam = rig(world)
    first = cam.observe(0.0)
    assert first.stock["yellow"] == 0 and "yellow" in first.uncertain  # not yet sure it is empty
    for i in range(1, 3):
        obs = cam.observe(i * 0.1)
    assert obs.stock["yellow"] == 0 and obs.stock["green"] == 0 and obs.uncertain == ()


def test_a_slot_hidden_for_long_is_uncertain(world):
    _op, cam = rig(world)
    for i in range(3):
        cam.observe(i * 0.1)
    slot = world.blocks["white#1"].slot
    world.move_body(world.hand, (slot.x, slot.y, 0.12))
    seen = [cam.observe(0.3 + i * 0.1) for i in range(25)]
    assert seen[0].uncertain == () and seen[-1].uncertain == ("white",)
    assert seen[-1].stock["white"] == 1  # it keeps what it last saw, and says it is unsure


def test_the_hand_is_where_the_camera_sees_it(world):
    _op, cam = rig(world)
    world.move_body(world.hand, (3.0, 3.0, -1.0))
    assert cam.observe(0.0).hand is None  # not seen: no position, not the true one
    world.move_body(world.hand, (0.9, -0.1, 0.25))
    hand = cam.observe(0.1).hand
    assert hand is not None and np.linalg.norm(np.subtract(hand, (0.9, -0.1, 0.25))) < 0.05


class Painted(OnlyFrames):
    """Frames whose top image is painted (``paint``) at the pixel of ``where``, a cell point,
    while it is set, in ``skin`` colour where the paint is skin."""

    where: tuple[float, float, float] | None = None
    skin: tuple[int, int, int] = (0, 0, 0)

    def paint(self, rgb, depth, u, v):
        raise NotImplementedError

    def read(self):
        capture = dict(self._read())
        if self.where is not None:
            top = capture["top"]
            u, v = (round(float(c)) for c in top.camera.project(np.array([self.where]))[0])
            rgb, depth = top.rgb.copy(), top.depth.copy()
            self.paint(rgb, depth, u, v)
            capture["top"] = dataclasses.replace(top, rgb=rgb, depth=depth)
        return capture


class HandMostlyHidden(Painted):
    """The hand at ``where`` painted blue but for a patch of skin 2 x 4 pixels of the overview
    (what is left of a hand under a dim light: 4 pixels once denoised)."""

    def paint(self, rgb, depth, u, v):
        u, v = u - u % 4, v - v % 4  # the patch is whole overview pixels
        rgb[v - 40 : v + 48, u - 40 : u + 48] = (0, 0, 255)
        rgb[v : v + 8, u - 4 : u + 12] = self.skin
        depth[v : v + 8, u - 4 : u + 12] = depth[v + 4, u + 4]


def test_a_tracked_hand_seen_again_small_where_it_was_is_still_the_hand(world):
    """Issue 21 (close colours, all realism, seed 211): under a dim light the resting hand read as
    4-7 overview pixels, so it was lost every few frames and the monitor held the arm for most of
    the episode. A hand already tracked keeps its track on fewer pixels where it was; a few
    skin-coloured pixels elsewhere, or with no hand tracked, are not a hand."""
    source = HandMostlyHidden(SceneRenderer(world))
    cam = CameraPerception(world.layout, world.flags, source)
    source.skin = skin_rgb(cam)
    world.move_body(world.hand, (0.9, -0.1, 0.25))
    seen = cam.observe(0.0).hand
    assert seen is not None
    source.where = (0.9, -0.1, 0.25)
    kept = cam.observe(0.1).hand
    assert kept is not None and math.dist(kept, seen) < 0.03
    world.move_body(world.hand, (0.9, 0.2, 0.25))  # elsewhere, and as small
    source.where = (0.9, 0.2, 0.25)
    assert cam.observe(0.2).hand is None
    fresh = CameraPerception(world.layout, world.flags, source)
    assert fresh.observe(0.3).hand is None  # a few pixels start no track


def test_an_arm_the_colour_of_skin_is_not_taken_for_the_hand(world):
    """Issue 21 (all realism, seed 211): under a dim light the arm's links read as skin; larger
    than the resting hand, they were taken for it (the track jumped, the hand was lost and the
    arm held). The simulated camera now gives each frame the robot's own pixels, as a real
    cell's self-filter draws them from the arm's model at its measured joints, and they are no
    colour; the episodes' renderer does so."""
    import cv2

    from cellbrain.sim import SimConfig, Simulation

    plain = CameraPerception(world.layout, world.flags, SceneRenderer(world))
    filtered = CameraPerception(world.layout, world.flags, SceneRenderer(world, self_filter=True))
    lab = np.array([[plain.model.colours["skin"].centre]], dtype=np.float32)
    skin = [float(c) for c in cv2.cvtColor(lab, cv2.COLOR_Lab2RGB)[0, 0]]
    for link in range(-1, world.p.getNumJoints(world.robot, physicsClientId=world.client)):
        world.p.changeVisualShape(world.robot, link, rgbaColor=[*skin, 1.0], physicsClientId=world.client)
    world.move_body(world.hand, (1.19, -0.3, 0.2))  # resting, beside the arm
    assert math.dist(plain.observe(0.0).hand, (1.19, -0.3, 0.2)) > 0.3  # the arm, taken for it
    assert math.dist(filtered.observe(0.0).hand, (1.19, -0.3, 0.2)) < 0.05
    with Simulation(SimConfig(flags=world.flags, rules=None, policy="oracle", perception="camera")) as sim:
        ep = sim.start(0, 1)
        sim.step(ep)
        robot = ep.perception.last_capture["top"].robot
    assert robot is not None and robot.sum() > 500


def test_new_colour_names_after_calibration():
    fs = parse_flags(
        "inventory: {teal: 2, mauve: 1, ochre: 2}\nflags:\n  A: [teal, mauve, ochre]\n", "new.yaml"
    )
    layout = load_layout()
    cal = calibrate_layout(layout, fs)
    layout = dataclasses.replace(layout, perception=cal.colours)
    world = SimWorld(layout, fs)
    world.setup()
    try:
        _, cam = rig(world, flag="A")
        for _ in range(3):
            obs = cam.observe(0.0)
        assert obs.stock == {"teal": 2, "mauve": 1, "ochre": 2}
    finally:
        world.close()


def test_missing_colours_are_a_clear_error(flags):
    from cellbrain.vision.description import ColourCalibration

    layout = dataclasses.replace(load_layout(), perception=ColourCalibration())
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


def test_a_block_in_its_slot_that_shows_none_of_the_colours_is_the_colour_it_was_stocked_with(world):
    """Issue 21 (default flags, all realism, held-out seed 9505): a bright light saturated the white
    and yellow blocks, the table's white balance darkened them out of their colours, and the stock
    believed from the first frames had no white and no yellow: the cell never fetched yellow. A block
    standing in its slot (the depth says so) whose face is none of the colours is the colour the
    slot was stocked with; an empty slot stays empty."""
    _, cam = rig(world)
    block = world.blocks["white#1"]
    world.p.changeVisualShape(block.body, -1, rgbaColor=[0.5, 0.5, 0.5, 1], physicsClientId=world.client)
    seen = [cam.observe(0.1 * i) for i in range(3)]
    assert not any(color == "white" for _, color in cam.pool.frames[-1])  # its face is no colour
    assert seen[-1].stock["white"] == 1 and seen[-1].uncertain == ()
    world.move_body(block.body, (3.0, 3.0, -1.0))
    world.move_body(world.hand, (block.slot.x, block.slot.y, 0.12))  # taken, as the robot takes it
    cam.observe(0.3)
    world.move_body(world.hand, (1.2, -0.3, 0.2))
    assert [cam.observe(0.4 + 0.1 * i).stock["white"] for i in range(3)][-1] == 0


def test_a_block_that_vanishes_untouched_stays_counted(world):
    """Only a missed detection can make a block vanish with nothing over its slot: the count
    holds, and after a while the camera says it is unsure."""
    _, cam = rig(world)
    for i in range(3):
        cam.observe(i * 0.1)
    world.move_body(world.blocks["yellow#1"].body, (3.0, 3.0, -1.0))
    seen = [cam.observe(0.3 + i * 0.1) for i in range(25)]
    assert all(obs.stock["yellow"] == 1 for obs in seen)  # the belief holds...
    assert not any(color == "yellow" for _, color in cam.pool.frames[-1])  # ...though nothing is detected
    assert seen[3].uncertain == () and seen[-1].uncertain == ("yellow",)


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


class SkinAt(Painted):
    """A 3 x 3 patch of skin colour at ``where``: what shows of a hand held under something that
    hides the rest of it (5 pixels once denoised)."""

    def paint(self, rgb, depth, u, v):
        rgb[v - 1 : v + 2, u - 1 : u + 2] = self.skin


def skin_rgb(cam) -> tuple[int, int, int]:
    import cv2

    lab = np.array([[cam.model.colours["skin"].centre]], dtype=np.float32)
    return tuple(int(c) for c in (cv2.cvtColor(lab, cv2.COLOR_Lab2RGB)[0, 0] * 255).round())


def test_a_hover_under_the_arm_resting_on_a_signal_block_is_seen_by_the_hand_at_its_edge(world):
    """Issue 21 (default flags, all realism, development seed 212): the operator's other arm rested
    over the green signal block and two beside it; the hand hovered under it, 3-6 pixels of it
    showing at the arm's edge, fewer than the 8 a hand over the board needed, and the hover was
    missed. Over a block something else hides, a few skin pixels over it are the hand."""
    source = SkinAt(SceneRenderer(world))
    cam = CameraPerception(world.layout, world.flags, source)
    source.skin = skin_rgb(cam)
    x, y, _ = world.position(world.signals["green"])
    box = world.p.createVisualShape(
        world.p.GEOM_BOX, halfExtents=(0.05, 0.12, 0.03), rgbaColor=(0.25, 0.35, 0.55, 1),
        physicsClientId=world.client,
    )  # fmt: skip
    arm = world.p.createMultiBody(0, -1, box, basePosition=(x + 0.02, y, 0.12), physicsClientId=world.client)
    t = iter(np.arange(0.0, 10.0, 0.1))

    def frames(n, where=None):
        source.where = where
        return [e.color for _ in range(n) for e in cam.observe(float(next(t))).hovers]

    edge = (x - 0.025, y, 0.15)  # on the arm's top face, at its edge over the green block
    try:
        assert frames(4) == []  # the arm comes to rest over the block
        assert frames(1, edge) + frames(4) == []  # a glimpse is no hover
        assert frames(8, edge) + frames(4) == ["green"]
        neighbour = min(
            (c for c in world.signals if c != "green"),
            key=lambda c: math.dist(world.position(world.signals[c])[:2], (x, y + 0.085)),
        )
        assert frames(8, (x - 0.025, y + 0.085, 0.15)) + frames(4) == [neighbour]  # hidden too
    finally:
        world.p.removeBody(arm, physicsClientId=world.client)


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
    green = world.blocks["green#1"].body
    world.set_kinematic(green, True)
    op.hand = (1.15, -0.2, 0.25)
    world.move_body(world.hand, op.hand)
    # while the stock still shows the (only) green block in its slot, it cannot be in the hand
    world.move_body(green, (op.hand[0], op.hand[1], op.hand[2] - 0.06))
    seen = [cam.observe(0.1) for _ in range(3)]
    assert [o.in_hand for o in seen] == [None] * 3 and seen[-1].stock["green"] == 1
    # taken from the stock as the robot takes it: something over the slot, then the slot empty
    slot = world.blocks["green#1"].slot
    world.move_body(world.hand, (slot.x, slot.y, 0.2))
    world.move_body(green, (3.0, 3.0, -1.0))
    cam.observe(0.3)
    world.move_body(world.hand, op.hand)
    assert [cam.observe(0.3).stock["green"] for _ in range(4)][-1] == 0
    op.carrying = "green#1"
    world.move_body(green, (op.hand[0], op.hand[1], op.hand[2] - 0.06))
    # the block in the hand is the colour seen in most of the last 3 frames: one glimpse is not
    assert [cam.observe(0.4 + 0.1 * i).in_hand for i in range(3)] == [None, "green", "green"]


def test_white_balance_undoes_the_rooms_light(world):
    """Under a changed light the raw colours leave their calibration; balanced on the table they
    are back."""
    from cellbrain.vision.colour_model import apply_gains, denoise, table_gains

    for seed in range(4):
        realism, rng = Realism.parse("lighting,noise"), np.random.default_rng(seed)
        op, cam = rig(world, realism=realism, rng=rng)
        obs, report = scored(world, op, cam)
        assert report["block_detection_f1"] == 1.0 and obs.stock == dict(world.flags.inventory), seed
    u, v = cam._slot_px["white#1"]
    u0, v0 = cam.stock_view.window[:2]
    white = cam.index["white"]
    broken, fixed = [], []
    for seed in range(4):
        frame = SceneRenderer(world, Realism(lighting=True), np.random.default_rng(seed)).frame("top")
        rgb = denoise(frame.rgb)
        patch = (slice(v0 + v - 1, v0 + v + 2), slice(u0 + u - 1, u0 + u + 2))
        broken.append(not (cam.model.classify(rgb[patch]) == white).all())
        gains = table_gains(rgb, cam.top.heights(frame.depth), cam.reference)
        fixed.append(bool((cam.model.classify(apply_gains(rgb, gains)[patch]) == white).all()))
    assert any(broken)  # without the balance, some of these lights take white for another colour
    assert all(fixed)


BRIGHT = {"lightDirection": [-0.98, 0.2, 1.29], "lightAmbientCoeff": 0.76, "lightDiffuseCoeff": 0.77}


def test_blocks_a_bright_light_saturates_keep_their_colours(world, monkeypatch):
    """Issue 21 (default flags, all realism, held-out seed 9505): under a light this bright the
    sensor clips white and yellow at 255 and the table's gains (0.67) darkened them to a grey:
    white was taken for skin, yellow for nothing. A clipped channel is a range, and the blocks
    are seen in their colours again (their faces, not the slot's plan)."""
    import cellbrain.vision.perception as perception
    from cellbrain.vision.colour_model import Balanced

    def blob_colours():
        renderer = SceneRenderer(world)
        renderer.light = dict(BRIGHT)
        cam = CameraPerception(world.layout, world.flags, OnlyFrames(renderer))
        for i in range(3):
            cam.observe(0.1 * i)
        assert cam.gains is not None and (cam.gains < 0.7).all()  # the light is that bright
        return sorted(b.color for b in cam.last_blobs)

    stocked = sorted(b.color for b in world.blocks.values())
    assert blob_colours() == stocked
    # the same frames with every clipped channel taken at its darkened value: both are lost
    plain = perception.white_balance
    monkeypatch.setattr(perception, "white_balance", lambda rgb, gains: Balanced(plain(rgb, gains).rgb))
    lost = blob_colours()
    assert "white" not in lost and "yellow" not in lost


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
    assert load_layout(layout).perception.method == "lab"
    assert set(load_layout(layout).perception.lab) == set(load_layout().perception.lab)


def test_calibrate_names_every_colour_the_layout_cannot_draw_in_the_flag_file(tmp_path):
    """It stopped at the first, without the flag file's place: ``cellbrain: error: unknown
    colour 'zorgon' (valid: ..., violet, ...)``, offering the refusal colour as a block colour."""
    import subprocess
    import sys

    flags = tmp_path / "flags.yaml"
    flags.write_text("inventory: {zorgon: 2, red: 1, crimson: 1}\nflags:\n  Z: [zorgon, red, crimson]\n")
    out = tmp_path / "cell.yaml"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "cellbrain",
            "perception",
            "calibrate",
            "--flags",
            str(flags),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and not out.exists()
    lines = proc.stderr.splitlines()
    assert [line.split(" (valid: ")[0] for line in lines] == [
        f"{flags}:1:13: unknown colour 'zorgon'",
        f"{flags}:1:32: unknown colour 'crimson'",
    ]
    assert all("violet" not in line and "give" in line for line in lines)


def test_calibrate_cli_fails_clearly_for_inseparable_colours(tmp_path):
    import subprocess
    import sys

    from cellbrain.assets import asset

    layout = tmp_path / "cell.yaml"
    text = (
        asset("sim", "cell.yaml")
        .read_text()
        .replace("orange: [0.95, 0.45, 0.05]", "orange: [0.80, 0.085, 0.08]")
    )
    layout.write_text(text)
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "perception", "calibrate", "--layout", str(layout)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    first = proc.stderr.splitlines()[0]
    line = text[: text.index("  red: [")].count("\n") + 1  # at the palette's colour
    assert first.startswith(f"{layout}:{line}:3: colours 'red' and 'orange' overlap: ")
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


FLAGS_GOLD_YELLOW = """inventory: {black: 1, red: 1, gold: 1, yellow: 1, blue: 1, white: 1}
flags:
  Germany: [black, red, gold]
  Estonia: [blue, black, white]
  Colombia: [yellow, blue, red]
"""


@pytest.mark.parametrize(("realism", "target"), [(None, "Germany"), ("lighting,noise,occlusion", "Colombia")])
def test_gold_yellow_black_and_blue_calibrate_and_complete_with_the_camera(tmp_path, write, realism, target):
    import subprocess
    import sys

    from cellbrain.assets import asset
    from cellbrain.flags import load_flags
    from cellbrain.sim import SimConfig, Simulation

    flags_path = write("flags.yaml", FLAGS_GOLD_YELLOW)
    layout_path = tmp_path / "cell.yaml"
    cmd = [sys.executable, "-m", "cellbrain", "perception", "calibrate", "--out", str(layout_path)]
    proc = subprocess.run([*cmd, "--flags", str(flags_path)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert asset("sim", "cell.yaml").read_text() != layout_path.read_text()  # a calibrated copy
    layout = load_layout(layout_path)
    assert {"gold", "yellow", "black", "blue"} <= set(layout.perception.lab)
    assert layout.perception.lab["black"].centre[0] < 10  # dark: told by lightness
    fs = load_flags(flags_path)
    config = SimConfig(
        flags=fs, rules=None, policy="oracle", perception="camera", layout=layout, realism=realism
    )
    with Simulation(config) as sim:
        m = sim.run_episode(0, 3, target=target)
    assert m["completed"], m["failure"]
    assert m["built"] == list(fs.flag(target).stripes)
    # one episode: under all realism the blocks the operator's body and the arm hide count as
    # misses (0.945 measured here); benchmarks/perception.py pools ten seeds against 0.95
    assert m["perception"]["block_detection_f1"] >= (0.95 if realism is None else 0.90)


def test_an_unknown_colour_is_an_error_at_its_place_in_the_flag_file(write):
    from cellbrain.errors import ConfigError
    from cellbrain.flags import load_flags
    from cellbrain.sim import SimConfig, Simulation

    path = write("flags.yaml", "inventory: {black: 1, chartreuse: 1}\nflags:\n  A: [black, chartreuse]\n")
    fs = load_flags(path)
    with pytest.raises(ConfigError) as info, Simulation(SimConfig(flags=fs, rules=None, policy="oracle")):
        pass
    assert str(info.value).startswith(f"{path}:1:23: unknown colour 'chartreuse' (valid: black, blue, brown")
    assert str(info.value).endswith(
        f"; or copy the packaged layout ({load_layout().source}), give 'chartreuse' an RGB in its "
        "palette and pass --layout COPY"
    )


def test_calibrate_never_edits_the_packaged_layout(tmp_path):
    import subprocess
    import sys

    from cellbrain.assets import asset

    packaged = asset("sim", "cell.yaml").read_text()
    base = [sys.executable, "-m", "cellbrain", "perception", "calibrate"]
    proc = subprocess.run(base, capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.strip() == (
        "cellbrain: error: give --layout FILE to calibrate and update that layout, or --out FILE to write a "
        "calibrated copy of the packaged layout (the installed package is never edited)"
    )
    out = tmp_path / "mine.yaml"
    proc = subprocess.run([*base, "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert asset("sim", "cell.yaml").read_text() == packaged
    assert load_layout(out).perception.lab.keys() == load_layout().perception.lab.keys()
    assert load_layout(out).table_rgb is not None
