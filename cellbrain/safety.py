"""Speed-and-separation monitoring (ISO/TS 15066): the interlock the rules cannot switch off.

The cell runs a ``SeparationMonitor`` every tick *before* the knowledge engine. The monitor
gives the tool speed at which the measured separation would still be protective, and the
cell caps the arm's speed at it (``Arm.limit_speed``), so the arm slows near a person. When
the separation falls below the protective separation anyway (the person moves in), the
cell commands a controlled stop through the ``Arm`` and the state machine holds until the
separation has allowed ``resume_speed`` for ``resume_after`` seconds. Rules only see the
verdict as a ``Safety`` fact; no rule file or rule name can remove the monitor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Vec3 = tuple[float, float, float]


@dataclass(frozen=True)
class SafetyParams:
    """The terms of the protective separation and how the monitor uses them (s, m, m/s).

    ``reaction_time`` (T_r) and ``stopping_time`` (T_s) of the robot, ``intrusion`` (C) and
    ``uncertainty`` (Z_d + Z_r) as in ISO/TS 15066. ``lookahead`` is the monitor's sampling
    period: it stops while the separation is still larger than needed by what both can close
    in one period. ``resume_after`` is how long the separation must allow a tool speed of
    ``resume_speed`` before the arm may move again. An unseen hand is assumed where it was
    last seen for ``hand_timeout`` seconds, then to approach at ``max_hand_speed``. A hand
    may start moving at any moment: the speed limit assumes it approaches at least at
    ``assumed_hand_speed``, so that the arm near a still hand is slow enough to stop in time,
    while a stop is triggered by the measured speed only. The limit never falls below
    ``creep_speed`` (slower than the 0.05 m/s at which a tool counts as at rest), so that an arm
    stopped close to a still hand can always move away from it.
    """

    reaction_time: float = 0.1
    stopping_time: float = 0.3
    intrusion: float = 0.1
    uncertainty: float = 0.05
    lookahead: float = 0.1
    resume_after: float = 0.5
    resume_speed: float = 0.25
    hand_timeout: float = 1.0
    max_hand_speed: float = 2.0
    assumed_hand_speed: float = 0.3
    creep_speed: float = 0.04


def protective_separation(params: SafetyParams, v_h: float, v_r: float) -> float:
    """S_p = v_h (T_r + T_s) + v_r T_r + v_r T_s / 2 + C + Z (speeds toward each other, m/s)."""
    p = params
    return (
        v_h * (p.reaction_time + p.stopping_time)
        + v_r * p.reaction_time
        + v_r * p.stopping_time / 2
        + p.intrusion
        + p.uncertainty
    )


def allowed_speed(params: SafetyParams, d: float, v_h: float) -> float:
    """The highest tool speed at which ``d`` stays protective one period ahead and while braking."""
    p = params
    room = d - p.intrusion - p.uncertainty - v_h * (p.reaction_time + 2 * p.stopping_time + p.lookahead)
    return max(0.0, room / (p.reaction_time + p.stopping_time / 2 + p.lookahead))


def approach_speed(velocity: Vec3, origin: Vec3, toward: Vec3) -> float:
    """The part of ``velocity`` (of a point at ``origin``) directed at ``toward``; 0 if moving away."""
    d = math.dist(origin, toward)
    if d < 1e-9:
        return math.hypot(*velocity)
    return max(0.0, sum(v * (b - a) / d for v, a, b in zip(velocity, origin, toward, strict=True)))


@dataclass(frozen=True)
class SafetyStatus:
    """The monitor's verdict for one tick."""

    clear: bool
    reason: str = ""
    separation: float | None = None  # m, hand to tool
    required: float | None = None  # m, protective separation at the measured speeds
    hand_speed: float = 0.0  # m/s toward the tool
    tool_speed: float = 0.0  # m/s toward the hand
    tripped: bool = False  # True on the tick the monitor commanded the stop
    speed_limit: float | None = None  # m/s (|tool velocity|) the tool may move at now; None: no hand


CLEAR = SafetyStatus(clear=True)


class SeparationMonitor:
    """Compares the measured separation with the protective separation, tick by tick.

    ``update`` takes the perceived hand position (``None`` when not seen) and the measured
    tool position and velocity (``None`` when the arm does not report them; then the monitor
    cannot judge and stays clear).
    """

    def __init__(self, params: SafetyParams | None = None) -> None:
        self.params = params or SafetyParams()
        self.reset()

    def reset(self) -> None:
        """Forget the hand and any stop (a new episode)."""
        self._hand: Vec3 | None = None
        self._hand_t = 0.0
        self._hand_v: Vec3 = (0.0, 0.0, 0.0)
        self._stopped = False
        self._clear_since: float | None = None
        self.trips = 0

    @property
    def stopped(self) -> bool:
        """True while the monitor holds the arm."""
        return self._stopped

    def _track(self, t: float, hand: Vec3 | None) -> tuple[Vec3 | None, float]:
        """Where the hand is taken to be, and the extra distance it may have covered unseen."""
        if hand is not None:
            if self._hand is not None and t > self._hand_t:
                dt = t - self._hand_t
                self._hand_v = tuple((b - a) / dt for a, b in zip(self._hand, hand, strict=True))  # type: ignore[assignment]
            self._hand, self._hand_t = hand, t
            return hand, 0.0
        if self._hand is None:
            return None, 0.0
        unseen = t - self._hand_t
        return self._hand, max(0.0, unseen - self.params.hand_timeout) * self.params.max_hand_speed

    def update(
        self, t: float, hand: Vec3 | None, tool: Vec3 | None, tool_velocity: Vec3 | None
    ) -> SafetyStatus:
        """The verdict at time ``t``; ``tripped`` is True when the arm must be stopped now."""
        where, slack = self._track(t, hand)
        if where is None or tool is None:
            return SafetyStatus(clear=not self._stopped, reason="holding" if self._stopped else "")
        p = self.params
        d = max(0.0, math.dist(where, tool) - slack)
        v_h = approach_speed(self._hand_v, where, tool)
        v_r = approach_speed(tool_velocity or (0.0, 0.0, 0.0), tool, where)
        required = protective_separation(p, v_h, v_r)
        # One sampling period ahead, and the hand keeps coming while the arm brakes.
        trigger = required + (v_h + v_r) * p.lookahead + v_h * p.stopping_time
        limit = max(p.creep_speed, allowed_speed(p, d, max(v_h, p.assumed_hand_speed)))
        speed = math.hypot(*(tool_velocity or (0.0, 0.0, 0.0)))
        if speed > 0.02:  # the limit is on the speed toward the hand: moving away is not slowed
            limit /= max(v_r / speed, 0.3)
        if not self._stopped:
            if d < trigger:
                self._stopped, self._clear_since = True, None
                self.trips += 1
                reason = f"hand {d:.2f} m from the tool, needs {trigger:.2f} m"
                return SafetyStatus(False, reason, d, required, v_h, v_r, True, 0.0)
            return SafetyStatus(True, "", d, required, v_h, v_r, False, limit)
        # Stopped: resume once the separation has allowed resume_speed for resume_after.
        if allowed_speed(p, d, v_h) >= p.resume_speed:
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= p.resume_after - 1e-9:
                self._stopped = False
                return SafetyStatus(True, "", d, required, v_h, v_r, False, limit)
        else:
            self._clear_since = None
        reason = f"hand {d:.2f} m from the tool, allows {limit:.2f} m/s (resumes at {p.resume_speed:g})"
        return SafetyStatus(False, reason, d, required, v_h, v_r, False, 0.0)
