"""The simulated operator: a seeded behaviour model that builds one flag with the robot."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _yaml
from .._validate import Problems
from ..assets import asset
from ..errors import UnknownNameError
from ..flags import WRONG_BLOCK, Flag
from .world import SimWorld

Vec3 = tuple[float, float, float]
TIMINGS = ("reaction_time", "patience", "hover_time", "grip_time")
SCALARS = ("hand_speed", "walk_speed", "walk_probability", "clearance")
OPTIONAL = {
    "pick_first_probability": 0.0,
    "random_hover_rate": 0.0,
    "change_mind_probability": 0.0,
    "intrude_probability": 0.0,
    "reach_curvature": 0.0,
    "reach_variability": 0.0,
}
PROBABILITIES = (
    "walk_probability",
    "pick_first_probability",
    "change_mind_probability",
    "intrude_probability",
)
INTRUDE_RANGE = 1.1  # m: the operator reaches into the arm's path when the tool comes this close
INTRUDE_SHORT = 0.2  # m: the hand stops this far short of the tool
GRIP_BELOW = 0.06  # m: a carried block's centre is this far below the hand
CARRY_CLEARANCE = 0.01  # m: a carried block passes this far above the blocks on the table


@dataclass(frozen=True)
class Profile:
    """Operator timings ((mean, sd) seconds) and speeds; see ``sim/operators.yaml``."""

    name: str
    reaction_time: tuple[float, float]
    patience: tuple[float, float]
    hover_time: tuple[float, float]
    grip_time: tuple[float, float]
    hand_speed: float
    walk_speed: float
    walk_probability: float
    clearance: float
    pick_first_probability: float = 0.0
    random_hover_rate: float = 0.0  # per second: hovers over a random signal block (erratic)
    change_mind_probability: float = 0.0  # after a random hover, asks for what it needs at once
    intrude_probability: float = 0.0  # per fetch: reaches into the arm's path (intruder)
    reach_curvature: float = 0.0  # sd of a reach's sideways bow, as a fraction of its length
    reach_variability: float = 0.0  # sd of a reach's duration, as a fraction of its mean

    @property
    def human_reaches(self) -> bool:
        """Reaches with a bell-shaped speed profile (minimum jerk), bowed and varying in
        duration, instead of straight lines at constant speed."""
        return self.reach_curvature > 0 or self.reach_variability > 0


def load_profiles(path: str | Path | None = None) -> dict[str, Profile]:
    """All profiles of an operator file (default: the packaged ``sim/operators.yaml``)."""
    path = Path(path) if path is not None else asset("sim", "operators.yaml")
    problems = Problems(path)
    root = _yaml.load(path)
    if root is None or not isinstance(root.value, dict):
        problems.fail(root or (1, 1), "expected a mapping with 'profiles'")
    problems.check_keys(root, ("profiles",), "the operator file", required=("profiles",))
    out: dict[str, Profile] = {}
    node = root.value.get("profiles")
    if node is None or not isinstance(node.value, dict):
        problems.raise_if_any()
        problems.fail(node or root, "expected 'profiles' as a mapping name -> profile")
    for name, spec in node.value.items():
        if not isinstance(spec.value, dict):
            problems.add(spec, f"expected profile {name!r} as a mapping, found {spec.type_name()}")
            continue
        problems.check_keys(
            spec, TIMINGS + SCALARS + tuple(OPTIONAL), f"profile {name!r}", required=TIMINGS + SCALARS
        )
        values: dict[str, Any] = {}
        for key in TIMINGS:
            t = spec.value.get(key)
            ok = t is not None and isinstance(t.value, dict) and set(t.value) == {"mean", "sd"}
            nums = [t.value[k].value for k in ("mean", "sd")] if ok and t is not None else []
            if t is not None and (
                not ok or any(isinstance(v, bool) or not isinstance(v, (int, float)) or v < 0 for v in nums)
            ):
                problems.add(t, f"expected {key!r} as {{mean: seconds, sd: seconds}}, found {t.type_name()}")
            elif nums:
                values[key] = (float(nums[0]), float(nums[1]))
        for key in SCALARS + tuple(OPTIONAL):
            v = spec.value.get(key)
            if v is not None and (
                isinstance(v.value, bool) or not isinstance(v.value, (int, float)) or v.value < 0
            ):
                problems.add(v, f"expected {key!r} as a number of at least 0, found {v.type_name()}")
            elif v is not None:
                values[key] = float(v.value)
        for key in PROBABILITIES:
            if values.get(key, 0) > 1:
                problems.add(spec.value[key], f"{key!r} must be at most 1")
        if all(k in values for k in TIMINGS + SCALARS):
            out[name] = Profile(name=name, **values)
    problems.raise_if_any()
    return out


def profile(name: str, path: str | Path | None = None) -> Profile:
    profiles = load_profiles(path)
    if name not in profiles:
        raise UnknownNameError("operator profile", name, profiles)
    return profiles[name]


@dataclass
class Reach:
    """A human-like reach: minimum-jerk timing (the bell-shaped speed of human point-to-point
    movements, Flash & Hogan 1985) along a path bowed sideways, its duration drawn around
    distance / ``hand_speed`` (so the mean speed stays the profile's)."""

    start: Vec3
    target: Vec3
    duration: float
    bow: tuple[float, float]  # the path's sideways offset at its middle (m, in the table plane)
    elapsed: float = 0.0

    @classmethod
    def plan(cls, start: Vec3, target: Vec3, profile: Profile, rng: np.random.Generator) -> Reach:
        d = math.dist(start, target)
        mean = d / profile.hand_speed if profile.hand_speed > 0 else 0.0
        duration = mean * math.exp(float(rng.normal(0.0, profile.reach_variability)))
        dx, dy = target[0] - start[0], target[1] - start[1]
        flat = math.hypot(dx, dy)
        side = float(rng.normal(0.0, profile.reach_curvature)) * d
        bow = (-dy / flat * side, dx / flat * side) if flat > 1e-9 else (0.0, 0.0)
        return cls(start, target, max(duration, 1e-3), bow)

    @property
    def done(self) -> bool:
        return self.elapsed >= self.duration

    def at(self, tau: float) -> Vec3:
        s = tau**3 * (10 - 15 * tau + 6 * tau**2)  # minimum-jerk progress, 0 -> 1
        b = 4 * s * (1 - s)
        a, z = self.start, self.target
        return (
            a[0] + (z[0] - a[0]) * s + self.bow[0] * b,
            a[1] + (z[1] - a[1]) * s + self.bow[1] * b,
            a[2] + (z[2] - a[2]) * s,
        )

    def advance(self, budget: float) -> tuple[Vec3, float]:
        """Move on by up to ``budget`` seconds: the new hand position and the time left over."""
        used = min(budget, self.duration - self.elapsed)
        self.elapsed += used
        return (self.target if self.done else self.at(self.elapsed / self.duration)), budget - used


@dataclass
class HoverGesture:
    color: str
    t: float


@dataclass
class Operator:
    """Builds ``flag``: asks by hovering, refuses wrong blocks, takes deliveries, walks sometimes.

    ``robot_intent()`` returns the colour of the block the robot is fetching ("" if none):
    what a person sees of where the arm reaches. Active intervals feed the fluency metrics.
    """

    world: SimWorld
    flag: Flag
    profile: Profile
    rng: np.random.Generator
    robot_intent: Callable[[], str]
    tcp_position: Callable[[], Vec3]
    side: str = "right"
    placed: list[str] = field(default_factory=list)
    on_flag: list[str] = field(default_factory=list)  # block names, in order
    carrying: str | None = None
    gestures: list[HoverGesture] = field(default_factory=list)
    activity: list[tuple[float, float, str]] = field(default_factory=list)  # (start, end, what)
    walks: int = 0
    intrusions: int = 0
    random_hovers: int = 0
    placed_times: list[float] = field(default_factory=list)
    _task: list[Any] = field(default_factory=list)
    _task_name: str = ""
    _task_start: float = 0.0
    _idle_since: float = 0.0
    _patience: float = 0.0
    _seen: tuple[str, float] | None = None
    _signalled: str = ""
    _reaction: float = 0.0
    _intruded_for: str = ""

    def __post_init__(self) -> None:
        self._patience = self.draw(self.profile.patience)
        self.hand = self.rest_position()
        self.body = self.body_position(self.side)

    # -- geometry ----------------------------------------------------------------------

    def body_position(self, side: str) -> Vec3:
        x, y = self.world.layout.operator[side]
        return (x + 0.05, y, 0.45)

    def rest_position(self) -> Vec3:
        (x, y), (dx, dy, z) = self.world.layout.operator[self.side], self.world.layout.hand_rest
        return (x - dx, y + dy, z)

    def draw(self, spec: tuple[float, float]) -> float:
        mean, sd = spec
        return float(max(0.1 * mean, self.rng.normal(mean, sd)))

    @property
    def done(self) -> bool:
        return len(self.placed) == len(self.flag.stripes)

    @property
    def busy(self) -> bool:
        return bool(self._task)

    @property
    def doing(self) -> str:
        """The task under way (e.g. ``hover``, ``take``), or "" when idle."""
        return self._task_name if self._task else ""

    def needed(self) -> str | None:
        return None if self.done else self.flag.stripes[len(self.placed)]

    # -- behaviour ----------------------------------------------------------------------

    def update(self, t: float, dt: float) -> None:
        """Advance the operator by ``dt`` seconds of simulated time."""
        if self._task:
            self._run_task(t, dt)
        else:
            self._decide(t, dt)
            if self._task:
                self._idle_since = t
                self._run_task(t, dt)
        self.world.move_body(self.world.hand, self.hand)
        self.world.move_body(self.world.body, self.body)
        if self.carrying is not None:
            self.world.move_body(
                self.world.blocks[self.carrying].body, (self.hand[0], self.hand[1], self.hand[2] - GRIP_BELOW)
            )

    def _decide(self, t: float, dt: float = 0.1) -> None:
        need = self.needed()
        if need is None:
            return
        intent = self.robot_intent()
        if self._erratic(t, dt, need, intent):
            return
        if intent:
            self._idle_since = t
            if self._seen is None or self._seen[0] != intent:
                self._seen = (intent, t)
                self._reaction = self.draw(self.profile.reaction_time)
            if intent != need and self._signalled != intent and t - self._seen[1] >= self._reaction:
                self._signalled = intent
                self._start_hover(t, WRONG_BLOCK)
                return
        else:
            self._seen, self._signalled = None, ""
        delivered = self._block_on_handover()
        if delivered is not None:
            name, side = delivered
            self._idle_since = t
            if math.dist(self.tcp_position()[:2], self.world.layout.handover[side]) > self.profile.clearance:
                self._start_take(t, name, side)
            return
        if not intent and t - self._idle_since >= self._patience:
            self._patience = self.draw(self.profile.patience)
            self._start_hover(t, need)

    def _erratic(self, t: float, dt: float, need: str, intent: str) -> bool:
        """The erratic and intruder profiles' extra behaviour; True if a task was started."""
        p = self.profile
        if p.intrude_probability > 0 and intent and intent != self._intruded_for:
            tool = self.tcp_position()
            if math.dist(tool, self.hand) < INTRUDE_RANGE:
                self._intruded_for = intent
                if self.rng.random() < p.intrude_probability:
                    self._start_intrusion(t, tool)
                    return True
        if not intent:
            self._intruded_for = ""
        if p.random_hover_rate <= 0 or self.carrying is not None or self._block_on_handover() is not None:
            return False
        if self.rng.random() >= 1 - math.exp(-p.random_hover_rate * dt):
            return False
        colors = self.world.layout.signal_colors(self.world.flags)
        color = colors[int(self.rng.integers(len(colors)))]
        x, y, _ = self.world.layout.signal_position(colors.index(color))
        if math.dist(self.tcp_position()[:2], (x, y)) < p.clearance:
            return False  # like a take: a cooperative person keeps clear of a nearby arm
        self.random_hovers += 1
        then = need if color != need and self.rng.random() < p.change_mind_probability else None
        self._start_hover(t, color, then=then)
        return True

    def _start_intrusion(self, t: float, tool: Vec3) -> None:
        """Reach toward the tool (into the arm's path), hold, withdraw."""
        d = math.dist(self.hand, tool)
        f = max(0.0, (d - INTRUDE_SHORT) / d) if d > 1e-6 else 0.0
        target = tuple(h + (c - h) * f for h, c in zip(self.hand, tool, strict=True))
        self.intrusions += 1
        self._begin(
            t,
            "intrude",
            [("reach", target), ("wait", self.draw(self.profile.grip_time)), ("reach", self.rest_position())],
        )

    def _block_on_handover(self) -> tuple[str, str] | None:
        """The first block (in block order) on the first mat (in layout order) that has one."""
        w = self.world
        first: dict[str, str] = {}
        for name, block in w.blocks.items():
            if name != self.carrying:
                side = w.handover_side(w.position(block.body))
                if side is not None:
                    first.setdefault(side, name)
        return next(((first[side], side) for side in w.layout.handover if side in first), None)

    def _hover_steps(self, color: str) -> list[Any]:
        i = self.world.layout.signal_colors(self.world.flags).index(color)
        x, y, _ = self.world.layout.signal_position(i)
        above = (x, y, self.world.layout.signal_size + 0.06)
        return [("reach", above), ("wait", self.draw(self.profile.hover_time)), ("gesture", color)]

    def _start_hover(self, t: float, color: str, then: str | None = None) -> None:
        steps = self._hover_steps(color)
        if then is not None:  # changes its mind: asks for another colour straight after
            steps += self._hover_steps(then)
        self._begin(t, f"hover {color}", [*steps, ("reach", self.rest_position())])

    def _start_take(self, t: float, name: str, side: str) -> None:
        steps: list[Any] = []
        if side != self.side:
            steps.append(("walk", side))
        x, y = self.world.layout.handover[side]
        i = len(self.placed)
        fx, fy, fz = self.world.layout.flag_position(i, len(self.flag.stripes))
        # lifted, then carried over the stripes already placed (a block on the table is
        # block_size tall) and lowered onto its place: a bowed reach cannot sweep it through them
        size = self.world.layout.block_size
        carry = size + CARRY_CLEARANCE + size / 2 + GRIP_BELOW
        steps += [
            ("reach", (x, y, 0.09)),
            ("wait", self.draw(self.profile.grip_time)),
            ("take", name),
            ("reach", (x, y, carry)),
            ("reach", (fx, fy, carry)),
            ("reach", (fx, fy, fz + GRIP_BELOW)),
            ("wait", self.draw(self.profile.grip_time)),
            ("place", (name, (fx, fy, fz))),
            ("reach", None),
        ]
        if self.rng.random() < self.profile.walk_probability and i + 1 < len(self.flag.stripes):
            steps.append(("walk", "left" if side == "right" else "right"))
        self._begin(t, f"take {name}", steps)

    def _begin(self, t: float, name: str, steps: list[Any]) -> None:
        self._task, self._task_name, self._task_start = steps, name, t

    def _run_task(self, t: float, dt: float) -> None:
        budget = dt
        while self._task and budget > 1e-9:
            kind, arg = self._task[0]
            if kind == "reach" and self.profile.human_reaches:
                target = arg if arg is not None else self.rest_position()
                self._task[0] = ("path", Reach.plan(self.hand, target, self.profile, self.rng))
            elif kind == "reach":
                target = arg if arg is not None else self.rest_position()
                budget = self._travel("hand", target, self.profile.hand_speed, budget)
                if self.hand == target:
                    self._task.pop(0)
            elif kind == "path":
                self.hand, budget = arg.advance(budget)
                if arg.done:
                    self._task.pop(0)
            elif kind == "walk":
                target = self.body_position(arg)
                budget = self._travel("body", target, self.profile.walk_speed, budget)
                self.hand = (self.body[0] - 0.21, self.body[1], self.world.layout.hand_rest[2])
                if self.body == target:
                    self.side = arg
                    self.walks += 1
                    self.hand = self.rest_position()
                    self._task.pop(0)
            elif kind == "wait":
                used = min(arg, budget)
                budget -= used
                self._task[0] = ("wait", arg - used)
                if arg - used <= 1e-9:
                    self._task.pop(0)
            elif kind == "gesture":
                self.gestures.append(HoverGesture(arg, t + dt - budget))
                self._task.pop(0)
            elif kind == "take":
                self.carrying = arg
                self.world.set_kinematic(self.world.blocks[arg].body, True)  # held: no gravity
                self._task.pop(0)
            elif kind == "place":
                name, pos = arg
                self.world.move_body(self.world.blocks[name].body, pos)
                self.world.set_kinematic(self.world.blocks[name].body, False)
                self.carrying = None
                self.on_flag.append(name)
                self.placed.append(self.world.blocks[name].color)
                self.placed_times.append(t + dt - budget)
                self._task.pop(0)
        if not self._task:
            end = t + dt - budget
            self.activity.append((self._task_start, end, self._task_name))
            self._idle_since = end

    def _travel(self, what: str, target: Vec3, speed: float, budget: float) -> float:
        pos = self.hand if what == "hand" else self.body
        d = math.dist(pos, target)
        step = speed * budget
        if d <= step:
            new, used = target, d / speed if speed > 0 else budget
        else:
            f = step / d
            new, used = (
                (
                    pos[0] + (target[0] - pos[0]) * f,
                    pos[1] + (target[1] - pos[1]) * f,
                    pos[2] + (target[2] - pos[2]) * f,
                ),
                budget,
            )
        if what == "hand":
            self.hand = new
        else:
            self.body = new
        return budget - used
