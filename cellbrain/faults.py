"""Fault injection: test a cell the way it will fail (``--faults SPEC``).

A spec is a comma-separated list of faults, each ``kind:value``:

| fault | value | what happens |
|---|---|---|
| ``dropout:LOST/EVERY`` | seconds | the hand is unseen for LOST s in every EVERY s (random phase) |
| ``flicker:P`` | 0..1 | each frame loses the hand with probability P |
| ``occlusion:R`` | m | the hand is not seen while within R m of the tool (the arm hides it) |
| ``noise:SIGMA`` | m | Gaussian noise of SIGMA per axis on the hand position |
| ``latency:S`` | s | every frame is S s old (the hand as it was, with its capture time; interpolated) |
| ``crash:STAGE@T`` | stage, s | from T s on, ``perception`` or ``policy`` raises ``InjectedFault`` |
| ``arm@T`` | s | from T s on, every arm command raises ``InjectedFault`` (a lost connection) |
| ``hang:perception@T`` | s | from T s on, ``observe`` never returns (``cellbrain run`` only: its watchdog) |

Example: ``--faults dropout:1/2.5,noise:0.01``. ``FaultyPerception``, ``FaultyPolicy`` and
``FaultyArm`` wrap any perception source, policy and arm; every random choice comes from the
generator they are given.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from .arm import ArmStatus, Pose, StopKind
from .errors import CellbrainError, PolicyError
from .observations import Observation

Vec3 = tuple[float, float, float]
STAGES = ("perception", "policy")
KINDS = ("dropout", "flicker", "occlusion", "noise", "latency", "crash", "hang", "arm")


class InjectedFault(RuntimeError):
    """The exception an injected crash raises."""


@dataclass(frozen=True)
class FaultSpec:
    """The faults to inject (all off by default)."""

    dropout: tuple[float, float] | None = None  # (lost s, every s)
    flicker: float = 0.0
    occlusion: float = 0.0
    noise: float = 0.0
    latency: float = 0.0
    crash: tuple[str, float] | None = None  # (stage, t)
    arm_fails_at: float | None = None
    hang_at: float | None = None  # perception stops returning (a hung camera driver)

    def crashes(self, stage: str, t: float = math.inf) -> bool:
        """True if ``stage`` has crashed by time ``t`` (by default: ever does)."""
        return self.crash is not None and self.crash[0] == stage and t >= self.crash[1] - 1e-9

    @property
    def touches_perception(self) -> bool:
        """True if perception is wrapped at all (hand faults, its crash or its hang)."""
        return self.touches_hand or self.crashes("perception") or self.hang_at is not None

    @property
    def touches_hand(self) -> bool:
        """True if perception's hand readings are altered."""
        return bool(self.dropout or self.flicker or self.occlusion or self.noise or self.latency)

    def __str__(self) -> str:
        """The spec as ``--faults`` takes it; ``parse_faults(str(spec)) == spec``."""
        parts = []
        if self.dropout:
            parts.append(f"dropout:{_shown(self.dropout[0])}/{_shown(self.dropout[1])}")
        for name in ("flicker", "occlusion", "noise", "latency"):
            if getattr(self, name):
                parts.append(f"{name}:{_shown(getattr(self, name))}")
        if self.crash:
            parts.append(f"crash:{self.crash[0]}@{_shown(self.crash[1])}")
        if self.hang_at is not None:
            parts.append(f"hang:perception@{_shown(self.hang_at)}")
        if self.arm_fails_at is not None:
            parts.append(f"arm@{_shown(self.arm_fails_at)}")
        return ",".join(parts)


def _shown(value: float) -> str:
    """``8`` or ``0.033`` where that is the number, else every digit (``0.1234567``, not ``0.123457``)."""
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


def _number(text: str, what: str, item: str, *, low: float = 0.0, high: float = math.inf) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and low <= value <= high):
        where = f"in [{low:g}, {high:g}]" if math.isfinite(high) else f"of at least {low:g} (finite)"
        raise CellbrainError(f"--faults: {item!r}: expected {what} as a number {where}, found {text!r}")
    return value


def parse_faults(spec: str | None) -> FaultSpec:
    """Parse a ``--faults`` spec (``CellbrainError`` naming the bad item; see the module doc)."""
    if not spec:
        return FaultSpec()
    from .errors import suggest

    out: dict[str, Any] = {}
    given: dict[str, str] = {}  # fault kind -> its item: a second one would replace the first
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        kind = "arm" if item.startswith("arm@") else item.partition(":")[0]
        if kind in given:
            raise CellbrainError(f"--faults: {item!r} repeats {given[kind]!r}: give each fault once")
        given[kind] = item
        if item.startswith("arm@"):
            out["arm_fails_at"] = _number(item[4:], "the time", item)
            continue
        kind, sep, value = item.partition(":")
        if kind not in KINDS or kind == "arm":
            hint = suggest(kind, KINDS)
            tip = f"did you mean {hint!r}?" if hint else f"faults: {', '.join(KINDS)}"
            raise CellbrainError(f"--faults: unknown fault {kind!r} in {item!r}; {tip}")
        if not sep:
            raise CellbrainError(f"--faults: {item!r} needs a value ({kind}:VALUE; see --help)")
        if kind == "dropout":
            lost, slash, every = value.partition("/")
            if not slash:
                raise CellbrainError(f"--faults: {item!r}: expected dropout:LOST/EVERY in seconds")
            e = _number(every, "EVERY", item, low=0.01, high=1e6)
            out["dropout"] = (_number(lost, "LOST", item, high=e), e)
        elif kind == "flicker":
            out["flicker"] = _number(value, "a probability", item, high=1.0)
        elif kind in ("occlusion", "noise", "latency"):
            out[kind] = _number(value, "metres" if kind != "latency" else "seconds", item, high=10.0)
        elif kind == "hang":
            stage, at, t = value.partition("@")
            if stage != "perception" or not at:
                raise CellbrainError(f"--faults: {item!r}: expected hang:perception@T")
            out["hang_at"] = _number(t, "the time", item)
        else:  # crash
            stage, at, t = value.partition("@")
            if stage not in STAGES or not at:
                raise CellbrainError(
                    f"--faults: {item!r}: expected crash:STAGE@T with STAGE one of {', '.join(STAGES)}"
                )
            out["crash"] = (stage, _number(t, "the time", item))
    return FaultSpec(**out)


class FaultyPerception:
    """A perception source with the spec's hand faults and perception crash applied."""

    def __init__(self, source: Any, spec: FaultSpec, rng: np.random.Generator, tool: Any = None) -> None:
        self.source = source
        self.spec = spec
        self.rng = rng
        self.tool = tool  # callable -> the tool position (occlusion), or None
        self.phase = float(rng.uniform(0, spec.dropout[1])) if spec.dropout else 0.0
        self._past: deque[tuple[float, Vec3 | None]] = deque()
        self.hidden = 0  # frames whose hand was hidden by a fault
        self.hung = threading.Event()  # set: a hung observe() returns (tests and shutdown)

    def __getattr__(self, name: str) -> Any:  # report(), detections, ... of the source
        return getattr(self.source, name)

    def release_hang(self) -> None:
        """Let a hung ``observe`` return (it then raises): at shutdown, so that its thread ends
        instead of holding the cell through the interpreter's exit."""
        self.hung.set()

    def observe(self, t: float) -> Observation:
        """The source's observation, with the faults applied."""
        spec = self.spec
        if spec.crashes("perception", t):
            raise InjectedFault("perception crashed (injected)")
        if spec.hang_at is not None and t >= spec.hang_at - 1e-9:
            self.hung.wait()  # never returns unless released: only a watchdog gets past this
            raise InjectedFault("perception hung (injected)")
        obs: Observation = self.source.observe(t)
        if not spec.touches_hand:
            return obs
        hand, hand_t = obs.hand, obs.hand_t if obs.hand_t is not None else t
        if spec.latency:
            hand_t, hand = self._delayed(t - spec.latency, hand_t, hand)
        if hand is not None and spec.noise:
            n = self.rng.normal(0.0, spec.noise, 3)
            hand = (hand[0] + float(n[0]), hand[1] + float(n[1]), hand[2] + float(n[2]))
        lost = False
        if spec.dropout:
            lost_s, every = spec.dropout
            lost = (t + self.phase) % every < lost_s
        if spec.flicker and self.rng.random() < spec.flicker:
            lost = True
        if spec.occlusion and hand is not None and self.tool is not None:
            tool = self.tool()
            lost = lost or (tool is not None and math.dist(tool, hand) < spec.occlusion)
        if lost and hand is not None:
            self.hidden += 1
            hand = None
        return obs.model_copy(update={"hand": hand, "hand_t": hand_t if hand is not None else None})

    def _delayed(self, captured: float, now_t: float, now: Vec3 | None) -> tuple[float, Vec3 | None]:
        """The hand as it was at ``captured`` (and that time), from the source's readings so far.

        Between two readings that both saw the hand it is interpolated (the hand moved between
        them at the speed their difference gives), so a latency shorter than the time between
        readings is that latency, not the previous reading's age; with no reading that old yet,
        the oldest; next to a reading that did not see the hand, the older reading as it was."""
        past = self._past
        past.append((now_t, now))
        while len(past) > 1 and past[1][0] <= captured + 1e-9:
            past.popleft()
        t0, a = past[0]
        if len(past) < 2 or t0 > captured - 1e-9 or a is None:
            return t0, a
        t1, b = past[1]
        if b is None or t1 - t0 <= 1e-9:
            return t0, a
        f = (captured - t0) / (t1 - t0)
        return captured, (a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, a[2] + (b[2] - a[2]) * f)


class FaultyPolicy:
    """A policy whose ``candidates`` raises from the spec's crash time on (``crash:policy@T``)."""

    def __init__(self, policy: Any, spec: FaultSpec, clock: Any) -> None:
        self.policy = policy
        self.spec = spec
        self.clock = clock

    def __getattr__(self, name: str) -> Any:
        return getattr(self.policy, name)

    def candidates(self, **context: Any) -> Any:
        """The wrapped policy's candidates, until the crash."""
        if self.spec.crashes("policy", self.clock.now()):
            raise InjectedFault("policy crashed (injected)")
        return self.policy.candidates(**context)


class FaultyRulePolicy(FaultyPolicy):
    """A rule-compiled policy (the ``rules`` policy) with ``crash:policy@T``: its rules run
    inside the cell's engine, not through ``candidates``, so the crash is one more rule of the
    policy's, firing on every tick from T on."""

    def __init__(self, policy: Any, spec: FaultSpec, clock: Any) -> None:
        super().__init__(policy, spec, clock)
        from ._experta import P, Rule
        from .facts import Tick

        at = spec.crash[1] - 1e-9 if spec.crash is not None else math.inf

        @Rule(Tick(t=P(lambda t: t >= at)), salience=1000)  # type: ignore[untyped-decorator]
        def injected_policy_crash(engine: Any) -> None:
            try:  # one of the policy's own rules failing: the fault names the policy
                raise InjectedFault("policy crashed (injected)")
            except InjectedFault as exc:
                raise PolicyError(f"policy {policy.name!r}: InjectedFault: {exc}") from exc

        self._crash_rule = injected_policy_crash

    def engine_rules(self) -> dict[str, Any]:
        """The wrapped policy's rules and the crash."""
        return {**self.policy.engine_rules(), "injected_policy_crash": self._crash_rule}


def faulty_policy(policy: Any, spec: FaultSpec, clock: Any) -> FaultyPolicy:
    """``policy`` with the spec's policy crash, however the policy decides."""
    from .policies.base import RuleCompiledPolicy

    kind = FaultyRulePolicy if isinstance(policy, RuleCompiledPolicy) else FaultyPolicy
    return kind(policy, spec, clock)


class FaultyArm:
    """An arm whose commands raise from ``arm@T`` on; ``stop()`` still reaches the arm.

    Stops are passed through (a real controller's protective stop is a separate channel).
    """

    def __init__(self, arm: Any, spec: FaultSpec, clock: Any) -> None:
        self.arm = arm
        self.spec = spec
        self.clock = clock

    def __getattr__(self, name: str) -> Any:
        return getattr(self.arm, name)

    def _check(self, what: str) -> None:
        at = self.spec.arm_fails_at
        if at is not None and self.clock.now() >= at - 1e-9:
            raise InjectedFault(f"arm command {what} failed: no answer from the controller (injected)")

    def move(self, pose: Pose) -> None:
        """Start a move (raises after the failure time)."""
        self._check("move")
        self.arm.move(pose)

    def grasp(self) -> None:
        """Close the gripper (raises after the failure time)."""
        self._check("grasp")
        self.arm.grasp()

    def release(self) -> None:
        """Open the gripper (raises after the failure time)."""
        self._check("release")
        self.arm.release()

    def stop(self, kind: StopKind = "smooth") -> None:
        """Stop (always passed through)."""
        self.arm.stop(kind)

    def limit_speed(self, speed: float | None) -> None:
        """Limit the speed (always passed through)."""
        self.arm.limit_speed(speed)

    def status(self) -> ArmStatus:
        """The arm's status."""
        status: ArmStatus = self.arm.status()
        return status
