"""Flag-assembly episodes in the pybullet cell, measured with collaboration metrics.

What to simulate is ``cellbrain.sim.config.SimConfig``; ``cellbrain.sim.summary`` runs
episodes and summarizes them."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import make_policy
from .._validate import Problems
from ..arm import Pose
from ..cell import Cell, new_decisions
from ..counts import MEMORY_STORE, FlagCounts, flag_set_id
from ..engine import Engine
from ..errors import CellRuntimeError, UnknownNameError
from ..faults import FaultyArm, FaultyPerception, faulty_policy
from ..flags import Flag
from ..layout import Layout, load_layout
from ..logs import get_logger
from ..networks import check_backend
from ..plugins import activate, deactivate
from ..policies import GYM_PREFIX, POLICIES
from ..safety import SafetyParams, SeparationMonitor, approach_speed, protective_separation
from ..statemachine import StateMachine
from ..watchdog import LockedPerception
from .arm import PybulletArm, step_world
from .config import (
    LEARNING_POLICIES,
    PERCEPTIONS,
    SimConfig,
    check_colours,
    check_numbers,
    check_types,
    section_node,
    with_plugin_palettes,
)
from .config import simulation_rules as simulation_rules  # its home before sim/config.py
from .kinematic_arm import KinematicArm
from .metrics import fluency, intervals_from_samples
from .operator import Operator, Profile, profile
from .perception import HandNoise, OraclePerception
from .world import PHYSICS_HZ, PHYSICS_MODES, SimWorld

log = get_logger("cellbrain.sim")
TICK = 0.1
STEPS = int(PHYSICS_HZ * TICK)
MOVING_SPEED = 0.05  # m/s: a tool slower than this is at rest (separation metrics)
NOT_SET_UP = "the simulation is not set up: call setup() first (or use `with Simulation(config) as sim:`)"
JUDGE = SafetyParams()  # the standard's terms: the judge of separation never reads the layout


def _xyz(pose: Pose) -> str:
    return f"({pose.x:.3f}, {pose.y:.3f}, {pose.z:.3f})"


@dataclass
class Episode:
    """One running episode: the cell, the operator and what was logged."""

    index: int
    seed: int
    flag: Flag
    cell: Cell
    operator: Operator
    perception: Any
    robot_samples: list[tuple[float, bool]] = field(default_factory=list)
    wrong_fetches: int = 0
    failure: str | None = None
    finished_at: float | None = None
    separation_violations: int = 0
    min_separation_margin: float | None = None
    stop_latency: float = 0.0
    tripped_at: float | None = None
    last_hand: tuple[float, float, float] | None = None
    separation: float = math.inf  # this tick: true hand-tool distance (m)
    margin: float = math.inf  # ... minus the protective separation distance (m)
    tool_speed: float = 0.0  # ... measured tool speed (m/s)
    renderer: Any = None  # camera perception's SceneRenderer
    score: Any = None  # camera perception's PerceptionScore
    at_rest: bool | None = None  # after a fault: did the arm come to rest
    unanswered: int | None = None  # requests passed over, pending when the flag was finished
    decisions: list[dict[str, Any]] = field(default_factory=list)  # each new decision, with its why
    last_decisions: frozenset[Any] = frozenset()
    conserved: tuple[Any, ...] | None = None  # kinematic: the blocks' state last found all in place

    @property
    def fault(self) -> str | None:
        """The cell's fault message, if it faulted."""
        return self.cell.fault.message if self.cell.fault is not None else None


class Simulation:
    """Runs episodes of the flag cell. ``setup()`` connects to pybullet; ``close()`` disconnects."""

    def __init__(self, config: SimConfig) -> None:
        """Check the configuration's names, types and operator flags; no file is read (but to
        place a problem) and nothing is built before ``setup()``."""
        check_types(config)
        known = (*PERCEPTIONS, *config.perception_factories())
        if config.perception not in known:
            raise UnknownNameError("perception", config.perception, known)
        if config.operator is not None and not isinstance(config.operator, Profile):
            raise TypeError(
                f"SimConfig(operator=...) takes an operator Profile, e.g. cellbrain.sim.profile('hasty'); "
                f"found {config.operator!r}"
            )
        if config.physics not in PHYSICS_MODES:
            raise UnknownNameError("physics mode", config.physics, PHYSICS_MODES)
        check_backend(config.engine)
        check_numbers(config)
        activate(config.plugins)
        self._activated = True
        self.config = config
        self._layout: Layout | None = None
        self._profile: Profile | None = config.operator
        self._world: SimWorld | None = None
        self._arm: PybulletArm | KinematicArm | None = None
        self.on_tick: list[Callable[[Episode, Any], None]] = []
        self.perception_lock: threading.Lock | None = None  # see cellbrain.watchdog
        # (episode index, cameras) -> a FrameWriter: camera episodes record their frames
        self.record_frames: Callable[[int, Any], Any] | None = None
        self.last_episode: Episode | None = None
        self._engine: Engine | None = None
        self.counts: FlagCounts | None = None
        self.learned_from: int | None = None  # flags in the store when the run began (learned policy)
        self._plugin_source: Any = None  # the episode's source from a plugin factory, closed after it
        self._check_operator_flags()

    @property
    def layout(self) -> Layout:
        """The cell layout: the configuration's, or the packaged one (read when first asked
        for), with the colours the plugins name."""
        if self._layout is None:
            self._layout = with_plugin_palettes(self.config.layout or load_layout(), self.config.plugins)
        return self._layout

    @property
    def profile(self) -> Profile:
        """The simulated operator: the configuration's, or the packaged ``default``."""
        if self._profile is None:
            self._profile = profile("default")
        return self._profile

    @profile.setter
    def profile(self, value: Profile) -> None:
        self._profile = value

    @property
    def world(self) -> SimWorld:
        """The simulated cell (built by ``setup()``)."""
        if self._world is None:
            raise CellRuntimeError(NOT_SET_UP)
        return self._world

    @property
    def arm(self) -> PybulletArm | KinematicArm:
        """The simulated UR10e (built by ``setup()``)."""
        if self._arm is None:
            raise CellRuntimeError(NOT_SET_UP)
        return self._arm

    def setup(self) -> None:
        """Read the layout, check the colours, connect to pybullet, build the scene, check every
        pose is in reach."""
        cfg = self.config
        self.check_colours()
        if type(self).make_policy is Simulation.make_policy:  # (a subclass chooses its own)
            self._check_policy(cfg)
        if self._world is None:
            self._world = SimWorld(self.layout, cfg.flags, gui=cfg.gui, physics=cfg.physics)
            arm_class = KinematicArm if cfg.physics == "kinematic" else PybulletArm
            self._arm = arm_class(self._world, speed_scale=cfg.speed_scale)
        if cfg.policy in LEARNING_POLICIES:
            self.counts = FlagCounts(cfg.store or MEMORY_STORE)
            self.counts.setup()
            key = flag_set_id(cfg.flags)
            self.learned_from = sum(self.counts.counts(cfg.operator_id, key).values())
        self.world.setup()
        self.arm.setup()
        self.check_reach()

    @staticmethod
    def _check_policy(config: SimConfig) -> None:
        """The policy is built per episode; at ``setup()`` (the configuration may be completed
        after the simulation is made, e.g. rules using a plugin's condition), a name that is
        none (``UnknownNameError``), a ``gym:FILE`` that cannot be read, or a built-in policy
        without what it needs (``rules`` without ``rules=``, ``bayes`` without ``costs=``: its
        factory's ``TypeError``) is said before the scene is built, not at the first episode."""
        if config.policy.startswith(GYM_PREFIX):
            make_policy(config.policy, flags=config.flags)  # reads the agent file, and only that
            return
        POLICIES.get(config.policy)
        if (config.policy == "rules" and config.rules is None) or (
            config.policy == "bayes" and config.costs is None
        ):
            make_policy(config.policy, flags=config.flags, rules=config.rules, costs=config.costs)

    def _check_operator_flags(self) -> None:
        """The operator's own flag file may only weigh flags the robot's flag set has (its file
        is read only to place the problems, if there are any)."""
        own = self.config.operator_flags
        if own is None:
            return
        wrong = []
        for name, flag in own.flags.items():
            mine = self.config.flags.flags.get(name)
            if mine is None or tuple(mine.stripes) != tuple(flag.stripes):
                wrong.append((name, "is not in" if mine is None else "has other stripes than in"))
        if not wrong:
            return
        problems = Problems(own.source)
        node = section_node(own.source, "flags")
        for name, what in wrong:
            problems.add(
                node.key_pos.get(name, (1, 1)) if node is not None else (1, 1),
                f"flag {name!r} {what} {self.config.flags.source}; the operator's flags must be "
                "the robot's flags with other weights",
            )
        problems.raise_if_any()

    def check_colours(self) -> None:
        """Every inventory colour must be a named colour or in the layout's palette (ConfigError)."""
        check_colours(self.config.flags, self.layout)

    def check_reach(self) -> None:
        """Every stock slot and handover pose must have an IK solution (ConfigError if not)."""
        ws = self.world.workspace
        home = self.arm.q.copy()

        def out_of_reach(put: Pose) -> Pose | None:
            """The first of ``put`` and its approach pose with no IK solution."""
            return next((p for p in (put, put.above(ws.approach)) if self.arm.solve(p, home) is None), None)

        flags = self.config.flags
        problems = Problems(flags.source)
        unreachable = [
            (i, slot, pose) for i, slot in enumerate(ws.slots) if (pose := out_of_reach(slot.pose))
        ]
        inventory = (
            section_node(flags.source, "inventory") if unreachable else None
        )  # positions for the messages
        reach = len(ws.slots) - len(unreachable)
        for i, slot, pose in unreachable:
            where = inventory.key_pos.get(slot.color, (1, 1)) if inventory is not None else (1, 1)
            problems.add(
                where,
                f"stock slot {i + 1} ({slot.block}) at {_xyz(pose)} is out of the arm's reach "
                f"(no IK solution); {reach} of the {len(ws.slots)} slots of the stock grid in "
                f"{self.layout.source} are reachable: hold fewer blocks, or give the layout more stock rows",
            )
        for side, put in ws.handover.items():
            pose = out_of_reach(put)
            if pose is not None:
                problems.add(
                    (1, 1),
                    f"the {side} handover pose {_xyz(pose)} of {self.layout.source} is out of the arm's "
                    "reach (no IK solution); move it nearer the robot",
                )
        problems.raise_if_any()

    def close(self) -> None:
        """Disconnect from pybullet (and the flag-count store); the plugins it activated are
        deactivated (their policies and conditions are forgotten unless activated elsewhere)."""
        self._release_plugin_source()
        if self._activated:
            deactivate(self.config.plugins)
            self._activated = False
        if self._world is not None:
            self._world.close()
        if self.counts is not None:
            self.counts.close()

    def _release_plugin_source(self) -> None:
        """Close the last episode's plugin perception source (its ``close()``, if it has one):
        each episode builds its own, and a camera or file it holds must not outlive it."""
        source, self._plugin_source = self._plugin_source, None
        close = getattr(source, "close", None)
        if callable(close):
            try:
                close()
            except Exception as exc:  # the plugin's defect; the run goes on
                log.warning(
                    "a perception source failed to close",
                    source=type(source).__name__,
                    error=f"{type(exc).__name__}: {exc}",
                )

    def __enter__(self) -> Simulation:
        self.setup()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- one episode --------------------------------------------------------------------

    def choose_flag(self, rng: np.random.Generator, target: str | None) -> Flag:
        """The flag to build: ``target``, else one drawn by the flag weights."""
        flags = self.config.flags
        if target is not None:
            return flags.flag(target)
        own = self.config.operator_flags or flags  # the operator's habits, which the robot may not know
        names = list(own.flags)
        weights = np.array([own.flags[n].weight for n in names], dtype=float)
        return flags.flags[names[int(rng.choice(len(names), p=weights / weights.sum()))]]

    def start(self, index: int, seed: int, target: str | None = None) -> Episode:
        """Reset the scene and build the cell and operator of one episode."""
        if self._world is None or self._world.client < 0:
            raise CellRuntimeError(NOT_SET_UP)
        for what, value in (("seed", seed), ("episode index", index)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"the {what} must be a whole number, 0 or more; found {value!r}")
        rng = np.random.default_rng([seed, index])
        flag = self.choose_flag(rng, target)
        self.world.reset()
        self.arm.setup()
        cfg = self.config
        policy = self.make_policy(flag)
        faults = cfg.faults
        arm: Any = self.arm
        if faults is not None and faults.arm_fails_at is not None:
            arm = FaultyArm(self.arm, faults, self.world)
        machine = cfg.machine(arm, self.world.workspace)

        cells: list[Cell] = []  # the machine is the cell's, which a hot reload may replace

        def intent() -> str:
            # what the robot is fetching, also while a protective stop holds the fetch
            m = cells[0].machine if cells else machine
            f = m.fetching
            return f.color if f is not None and m.snapshot().moving else ""

        operator = Operator(self.world, flag, self.profile, rng, intent, self._tcp_position)
        if self.profile.pick_first_probability > 0 and rng.random() < self.profile.pick_first_probability:
            self._hand_over_first_block(flag, operator.side, machine)
        oracle = OraclePerception(self.world, operator, noise=HandNoise() if cfg.noise else None, rng=rng)
        source: Any = oracle
        renderer = score = None
        factories = cfg.perception_factories()
        if cfg.perception in factories:
            self._release_plugin_source()  # the previous episode's
            source = self._plugin_source = factories[cfg.perception](
                world=self.world,
                operator=operator,
                oracle=oracle,
                rng=np.random.default_rng([seed, index, 7]),
            )
        elif cfg.perception == "camera":
            from ..vision.perception import CameraPerception
            from .render import Realism, SceneRenderer
            from .scoring import PerceptionScore

            # the robot's own pixels come with each frame, as a real cell's self-filter draws
            # them from the arm's model at its measured joints: an arm is never a hand
            renderer = SceneRenderer(
                self.world,
                Realism.parse(cfg.realism),
                rng=np.random.default_rng([seed, index, 7]),
                self_filter=True,
            )
            frames: Any = renderer
            if self.record_frames is not None:
                from ..vision.recording import RecordingSource

                frames = RecordingSource(renderer, self.record_frames(index, renderer.cameras))
            source = CameraPerception(self.layout, cfg.flags, frames)
            score = PerceptionScore()
        lock = self.perception_lock
        if lock is not None:  # perception in a watchdog's thread shares pybullet with the loop
            source = LockedPerception(source, lock)
        if faults is not None and faults.touches_perception:

            def tool() -> Any:
                with lock if lock is not None else contextlib.nullcontext():
                    return arm.status().tool

            source = FaultyPerception(source, faults, np.random.default_rng([seed, index, 11]), tool=tool)
        if self._engine is None:
            self._engine = Engine(policy, extra_rules=cfg.extra_rules(), backend=cfg.engine)
        else:  # the same rules every episode: keep the Rete network, forget the facts
            self._engine.restart(policy)
        cell = Cell(
            engine=self._engine,
            machine=machine,
            perception=source,
            clock=self.world,
            monitor=SeparationMonitor(self.layout.safety),
        )
        cell.keep_records = False
        cell.setup()
        cells.append(cell)
        episode = Episode(
            index, seed, flag, cell, operator, source, last_hand=operator.hand, renderer=renderer, score=score
        )
        self.last_episode = episode
        return episode

    def make_policy(self, flag: Flag, config: SimConfig | None = None) -> Any:
        """The policy of an episode building ``flag`` (with ``config``'s flags and rules;
        default: this simulation's), with the configured policy faults."""
        cfg = config or self.config
        policy = make_policy(
            cfg.policy,
            flags=cfg.flags,
            rules=cfg.rules,
            target=flag.name,
            store=self.counts,
            operator_id=cfg.operator_id,
            prior_strength=cfg.prior_strength,
            timing=self._timing(),
            costs=cfg.costs,
            # only when asked: every other run calls the factory as before
            **({"anticipate_first": True} if cfg.anticipate_first else {}),
        )
        if cfg.faults is not None and cfg.faults.crashes("policy"):
            policy = faulty_policy(policy, cfg.faults, self.world)
        return policy

    def swap(self, new: Any, episode: Episode | None = None) -> None:
        """Take new flags, rules and plugins (a ``cellbrain.reload.Definition``) into
        ``episode`` (default: the last one started) and every episode after it, keeping the
        cell's memory and state; ``CellRuntimeError`` (and nothing changed) if they cannot be."""
        from ..reload import check_inventory, swap_into

        old = self.config
        config = dataclasses.replace(old, flags=new.flags, rules=new.rules, plugins=new.plugins)
        ep = episode or self.last_episode
        if ep is not None:
            flag = ep.flag

            def build() -> Any:
                return self.make_policy(flag, config)

            swap_into(ep.cell, new, old_flags=old.flags, policy_name=config.policy, build_policy=build)
        else:
            check_inventory(old.flags, new.flags)
            if self._engine is not None:
                self._engine.extra_rules = dict(new.extra_rules)
        self.config = config

    def _hand_over_first_block(self, flag: Flag, side: str, machine: StateMachine) -> None:
        """The operator starts the flag with a block of its first stripe, left on their table."""
        slot = machine.ledger.choose(flag.stripes[0])
        if slot is None:
            return
        x, y = self.layout.handover[side]
        self.world.move_body(self.world.blocks[slot.block].body, (x, y, self.layout.block_size / 2))
        machine.ledger.take(slot.block)

    def _timing(self) -> Any:
        """What the expected policy weighs: this operator profile's mean timings."""
        from ..policies.expected import Timing

        p = self.profile
        return Timing(patience=p.patience[0], hover_time=p.hover_time[0], reaction_time=p.reaction_time[0])

    def _tcp_position(self) -> tuple[float, float, float]:
        pos, _ = self.arm.tcp_pose()
        return (float(pos[0]), float(pos[1]), float(pos[2]))

    def _separation(self, ep: Episode, tripped: bool, dt: float = TICK) -> None:
        """Judge the true separation after this tick's physics (for the safety metrics).

        The judge uses the true hand and the standard's terms (``JUDGE``), whatever the
        monitor was configured with and whatever perception reported.
        """
        t = self.world.t
        hand = ep.operator.hand
        prev = ep.last_hand or hand
        ep.last_hand = hand
        hand_velocity = tuple((b - a) / dt for a, b in zip(prev, hand, strict=True))
        tool, velocity = self.arm.tcp_motion()
        speed = math.hypot(*velocity)
        v_h = approach_speed(hand_velocity, hand, tool)  # type: ignore[arg-type]
        v_r = approach_speed(velocity, tool, hand)
        ep.separation, ep.tool_speed = math.dist(hand, tool), speed
        margin = ep.margin = ep.separation - protective_separation(JUDGE, v_h, v_r)
        if tripped and ep.tripped_at is None:
            ep.tripped_at = t - dt  # the stop was commanded at the start of this tick
        if speed > MOVING_SPEED:
            if margin < 0:
                ep.separation_violations += 1
            if ep.min_separation_margin is None or margin < ep.min_separation_margin:
                ep.min_separation_margin = margin
        elif ep.tripped_at is not None:
            ep.stop_latency = max(ep.stop_latency, t - ep.tripped_at)
            ep.tripped_at = None

    @staticmethod
    def _note_decisions(ep: Episode, record: Any) -> None:
        """Keep each decision the engine made that it had not made the tick before."""
        entries, ep.last_decisions = new_decisions(record, ep.last_decisions)
        ep.decisions.extend(entries)

    @staticmethod
    def _perception_report(ep: Episode) -> dict[str, float]:
        """The perception's own report, and its scores against the truth when it was scored."""
        out: dict[str, float] = dict(ep.perception.report())
        if ep.score is not None:
            gestures = [(g.t, g.color) for g in ep.operator.gestures]
            out = ep.score.report(gestures, ep.perception.detections) | out
        return out

    def step(self, ep: Episode, steps: int = STEPS) -> None:
        """One control tick: perceive, decide, act; then the operator and ``steps`` physics
        steps (24: the 0.1 s of a simulated tick; ``cellbrain run`` passes the wall time)."""
        machine = ep.cell.machine
        before = len(machine.transitions)
        position = len(ep.cell.memory.delivered)
        if ep.renderer is not None:
            ep.renderer.update(self.world.t)
        record = ep.cell.tick()
        self._note_decisions(ep, record)
        if ep.fault is not None and ep.failure is None:
            ep.failure = ep.fault
        if ep.score is not None:
            ep.score.tick(self.world, ep.operator, ep.perception.last_seen, ep.perception.last_side)
        for tr in machine.transitions[before:]:
            if tr.source == "idle" and tr.target == "picking_up" and machine.fetching is not None:
                stripes = ep.flag.stripes
                if position >= len(stripes) or machine.fetching.color != stripes[position]:
                    ep.wrong_fetches += 1
        t = self.world.t
        dt = steps / PHYSICS_HZ
        ep.operator.update(t, dt)
        ep.robot_samples.append((t, self.arm.status().busy))
        self.advance_world(steps)
        self._separation(ep, record.safety.tripped, dt)
        for hook in self.on_tick:
            hook(ep, record)
        ep.failure = ep.failure or self.misplaced_block(ep)
        if ep.operator.done and ep.finished_at is None:
            ep.finished_at = ep.operator.placed_times[-1]
            ep.cell.memory.t = self.world.t
            ep.cell.count_completed_flag()  # before finish_flag clears what was delivered
            ep.unanswered = len(ep.cell.memory.unanswered())  # before finish_flag closes them
            ep.cell.memory.finish_flag()

    def misplaced_block(self, ep: Episode) -> str | None:
        """The block-conservation invariant: every block is in exactly one known place.

        In kinematic mode blocks move only when put somewhere: while none was, and the arm
        and the operator hold and have placed the same blocks, the last answer stands."""
        w, op = self.world, ep.operator
        key = (w.placements, self.arm.holding, op.carrying, tuple(op.on_flag)) if w.kinematic else None
        if key is not None and key == ep.conserved:
            return None
        found = next(iter(self.misplaced_blocks(ep)), None)
        ep.conserved = key if found is None else None
        return found

    def misplaced_blocks(self, ep: Episode) -> Iterator[str]:
        """A description of each block that is not in a known place."""
        w, op = self.world, ep.operator
        for name, block in w.blocks.items():
            if name in (self.arm.holding, op.carrying) or w.in_stock(name):
                continue
            x, y, z = w.position(block.body)
            if name in op.on_flag:
                i = op.on_flag.index(name)
                if math.dist((x, y, z), w.layout.flag_position(i, len(ep.flag.stripes))) < 0.02:
                    continue
                yield f"{name} moved off the flag to ({x:.2f}, {y:.2f}, {z:.2f})"
                continue
            if w.handover_side((x, y, z)) is not None:
                continue
            if z < -0.05:
                yield f"{name} fell off the table"
                continue
            other = next(
                (
                    o
                    for o in w.blocks.values()
                    if o.name != name and math.dist((x, y, z), (o.slot.x, o.slot.y, o.slot.z)) < 0.03
                ),
                None,
            )
            if other is not None:
                yield f"{name} is in the stock slot of {other.name}"
            else:
                yield f"{name} was left at ({x:.2f}, {y:.2f}, {z:.2f})"

    def run_episode(self, index: int, seed: int, target: str | None = None) -> dict[str, Any]:
        """Run one episode to completion (or failure, or ``max_time``); return its metrics."""
        ep = self.last_episode = self.start(index, seed, target)
        while ep.failure is None and ep.finished_at is None and self.world.t < self.config.max_time:
            self.step(ep)
        if ep.fault is not None:
            ep.at_rest = self.settle()
        return self.metrics(ep)

    def settle(self, limit: float = 5.0) -> bool:
        """Step the world (no cell ticks) until the arm is at rest; False if it is not in ``limit`` s."""
        waited = 0.0
        while waited <= limit:
            _, velocity = self.arm.tcp_motion()
            if not self.arm.status().busy and math.hypot(*velocity) < MOVING_SPEED:
                return True
            self.advance_world()
            waited += TICK
        return False

    def advance_world(self, steps: int = STEPS) -> None:
        """One control tick of the world: the arm's controller and ``steps`` physics steps (or,
        in kinematic mode, the clock and the arm set on its trajectory)."""
        step_world(self.arm, steps)

    def metrics(self, ep: Episode) -> dict[str, Any]:
        """The episode's metrics (the JSON of ``cellbrain simulate``)."""
        machine = ep.cell.machine
        states = [tr.target for tr in machine.transitions]
        completed = ep.finished_at is not None and ep.failure is None
        makespan = ep.finished_at if ep.finished_at is not None else self.world.t
        human = [(s, e) for s, e, _ in ep.operator.activity]
        robot = intervals_from_samples(ep.robot_samples, TICK)
        fl = fluency(human, robot, makespan)
        failure = ep.failure or (None if completed else f"not finished within {self.config.max_time:g} s")
        return {
            "episode": ep.index,
            "seed": ep.seed,
            "flag": ep.flag.name,
            "policy": self.config.policy,
            "completed": completed,
            "failure": failure,
            "makespan_s": round(makespan, 3),
            "explicit_requests": ep.cell.memory.explicit_requests,
            "wrong_fetches": ep.wrong_fetches,
            "aborts": states.count("stop_wrong_guess"),
            "side_switches": states.count("stop_side_switch"),
            "safety_stops": states.count("protective_stop"),
            "requests_unanswered": ep.unanswered
            if ep.unanswered is not None
            else len(ep.cell.memory.pending()),
            "max_request_wait_s": round(ep.cell.memory.longest_wait(self.world.t), 3),
            "lost_blocks": len(list(self.misplaced_blocks(ep))),
            "separation_violations": ep.separation_violations,
            "min_separation_margin_m": (
                round(ep.min_separation_margin, 3) if ep.min_separation_margin is not None else None
            ),
            "stop_latency_s": round(ep.stop_latency, 3),
            "operator_walks": ep.operator.walks,
            "fault": ep.fault,
            **({"arm_at_rest_after_fault": ep.at_rest} if ep.fault is not None else {}),
            **fl,
            "built": ep.operator.placed,
            "decisions": ep.decisions,
            **({"perception": self._perception_report(ep)} if hasattr(ep.perception, "report") else {}),
        }


__all__ = ["JUDGE", "MOVING_SPEED", "STEPS", "TICK", "Episode", "Simulation"]
