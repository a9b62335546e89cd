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
import numbers
from dataclasses import dataclass, replace

from .hand_tracking import HandTracker, Zone, finite
from .logs import get_logger

Vec3 = tuple[float, float, float]
log = get_logger("cellbrain.safety")


@dataclass(frozen=True)
class SafetyParams:
    """The terms of the protective separation and how the monitor uses them (s, m, m/s).

    ``reaction_time`` (T_r) and ``stopping_time`` (T_s) of the robot, ``intrusion`` (C) and
    ``uncertainty`` (Z_d + Z_r) as in ISO/TS 15066; none may be below ``MINIMUMS``.
    ``lookahead`` is the monitor's sampling period: it stops while the separation is still
    larger than needed by what both can close in one period. ``resume_after`` is how long the
    separation must allow a tool speed of ``resume_speed`` before the arm may move again.

    The monitor fails closed. A hand not seen (no reading, a non-finite, implausible or
    impossible one, one captured more than ``max_hand_age`` ago, or one stamped more than a
    ``lookahead`` ahead of the cell's clock) may be anywhere within
    ``max_hand_speed`` (ISO 13855's 1.6 m/s) times the time since it was last seen, and is
    taken to approach at that speed. A hand never seen is presumed at the side of the
    monitored ``zone`` nearest the tool; without a zone the arm is held until
    ``SeparationMonitor.clear_cell()``. A hand that is seen may start moving at any moment:
    the speed limit assumes it approaches at least at ``assumed_hand_speed`` (rising to
    ``max_hand_speed`` as the reading ages to ``max_hand_age``: a hand at rest in an old frame
    may have set off since; ``SeparationMonitor.assumed_speed``), or at the fastest speed a
    reach could stay hidden at in the sensor's measured noise for longer than a ``lookahead``,
    if that is faster (``HandTracker.hidden_speed``: a noisy sensor slows the arm; a tool over
    that limit alone is not stopped, and such a sensor's readings are also tested along the
    approach, as they are while the tool closes on the hand when a reach could hide for the
    period less the frame's age), while a stop
    is triggered by its measured speed (from ``velocity_window`` s of readings), looked
    ``hand_lookahead`` s further ahead when it is faster than that. The limit never falls
    below ``creep_speed`` (slower than the 0.05 m/s at which a tool counts as at rest) while
    the hand is seen, so that an arm stopped close to a still hand can always move away from
    it. A stop is triggered early enough for the hand's approach while the tool brakes: for
    ``stopping_time`` from ``stopping_speed`` or faster, proportionally less from a slower tool
    (constant deceleration), allowing it to speed up at that rate for one ``lookahead`` first.
    An arm stopped while the hand was unseen resumes only once the hand is seen farther
    than a hand starting at ``resume_hand_speed`` could close (``resume_separation()``), or
    once it has been seen in every reading for ``velocity_window`` s (its speed measured). A
    tool faster than ``overspeed_factor`` times its limit (plus 0.05 m/s) is stopped: the
    arm's speed limiter may lag behind a limit that falls fast. A tool moving away from a
    seen hand at least as fast as the hand comes, with the separation protective, is not
    stopped: its motion widens the separation, a stop would narrow it.
    """

    reaction_time: float = 0.1
    stopping_time: float = 0.3
    intrusion: float = 0.1
    uncertainty: float = 0.05
    lookahead: float = 0.1
    resume_after: float = 0.5
    resume_speed: float = 0.25
    max_hand_speed: float = 1.6
    max_hand_age: float = 0.3
    assumed_hand_speed: float = 0.3
    hand_lookahead: float = 0.1
    resume_hand_speed: float = 1.0
    stopping_speed: float = 1.0
    velocity_window: float = 0.4
    overspeed_factor: float = 1.2
    creep_speed: float = 0.04
    zone: Zone | None = None

    def problems(self) -> list[tuple[str, str]]:
        """(term, message) for each term that is not a finite number within its plausible
        range (``MINIMUMS``, ``MAXIMUMS``, ``POSITIVE``); empty when all are fine."""
        out = []
        for name, (least, unit, why) in MINIMUMS.items():
            value = getattr(self, name)
            if not (is_finite_number(value) and value >= least):
                out.append(
                    (name, f"safety '{name}' must be at least {least:g} {unit} ({why}), found {value!r}")
                )
        for name, (most, unit, why) in MAXIMUMS.items():
            value = getattr(self, name)
            if is_finite_number(value) and value > most:
                out.append(
                    (name, f"safety '{name}' must be at most {most:g} {unit} ({why}), found {value!r}")
                )
        for name, (unit, why) in POSITIVE.items():
            value = getattr(self, name)
            if not (is_finite_number(value) and value > 0):
                out.append((name, f"safety '{name}' must be more than 0 {unit} ({why}), found {value!r}"))
        zone = self.zone
        if zone is not None and not (
            all(is_finite_number(v) for v in (*zone.low, *zone.high))
            and all(a < b for a, b in zip(zone.low, zone.high, strict=True))
        ):
            out.append(
                (
                    "zone",
                    "safety 'zone' must be a box of finite corners, each coordinate of 'high' above "
                    f"that of 'low' (a hand never seen is presumed at its wall), found {zone!r}",
                )
            )
        return out

    def check(self) -> None:
        """Raise ``ValueError`` naming every term :meth:`problems` finds (a monitor built on
        such terms could take a person for clear)."""
        found = self.problems()
        if found:
            raise ValueError("; ".join(message for _, message in found))

    def at_least_standard(self) -> SafetyParams:
        """These terms, none below the defaults (the standard's worked figures)."""
        base = SafetyParams()
        return replace(self, **{k: max(getattr(self, k), getattr(base, k)) for k in STANDARD_TERMS})


def is_finite_number(value: object) -> bool:
    """A finite real number (numpy's too; not ``True``): what a safety term, or a time, must be."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


STANDARD_TERMS = ("reaction_time", "stopping_time", "intrusion", "uncertainty", "max_hand_speed")
MINIMUMS: dict[str, tuple[float, str, str]] = {
    "reaction_time": (0.02, "s", "no controller reacts faster than its cycle and the sensor's frame"),
    "stopping_time": (0.1, "s", "a UR arm at speed needs 0.16-0.53 s to stop"),
    "intrusion": (0.03, "m", "the reach of a finger past the detected hand"),
    "uncertainty": (0.01, "m", "sensor and robot position uncertainty"),
    "lookahead": (0.01, "s", "the monitor's sampling period"),
    "max_hand_speed": (1.6, "m/s", "ISO 13855's walking speed of a person"),
    "max_hand_age": (0.01, "s", "a reading is always a little old"),
    "assumed_hand_speed": (0.3, "m/s", "a resting hand may set off at least this fast"),
    "resume_after": (0.0, "s", "a hold time cannot be negative"),
    "creep_speed": (0.0, "m/s", "a speed cannot be negative"),
    "hand_lookahead": (0.0, "s", "a time cannot be negative"),
    "resume_hand_speed": (0.3, "m/s", "a resting hand may set off at least this fast"),
}
MAXIMUMS: dict[str, tuple[float, str, str]] = {
    "creep_speed": (0.05, "m/s", "slower than a tool at rest: it must never carry the arm to a person"),
}
POSITIVE: dict[str, tuple[str, str]] = {
    "resume_speed": ("m/s", "the speed the separation must allow before a resume"),
    "stopping_speed": ("m/s", "the speed the stopping time is measured from"),
    "velocity_window": ("s", "a hand's speed is measured over some time"),
    "overspeed_factor": ("times the limit", "a tool over this times its limit is stopped"),
}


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
    return max(0.0, closing_speed(velocity, origin, toward))


def closing_speed(velocity: Vec3, origin: Vec3, toward: Vec3) -> float:
    """The signed part of ``velocity`` (of a point at ``origin``) directed at ``toward``:
    negative when the point moves away (its whole speed toward ``toward`` if they coincide)."""
    d = math.dist(origin, toward)
    if d < 1e-9:
        return math.hypot(*velocity)
    return sum(v * (b - a) / d for v, a, b in zip(velocity, origin, toward, strict=True))


@dataclass(frozen=True)
class SafetyStatus:
    """The monitor's verdict for one tick."""

    clear: bool
    reason: str = ""
    separation: float | None = None  # m, hand to tool (the worst case when the hand is unseen)
    required: float | None = None  # m, protective separation at the speeds used
    hand_speed: float = 0.0  # m/s toward the tool (max_hand_speed when the hand is unseen)
    tool_speed: float = 0.0  # m/s toward the hand
    tripped: bool = False  # True on the tick the monitor commanded the stop
    speed_limit: float | None = None  # m/s (|tool velocity|) the tool may move at now
    hand_seen: bool = True  # False when the verdict is on the worst case of an unseen hand


CLEAR = SafetyStatus(clear=True)


class SeparationMonitor:
    """Compares the separation with the protective separation, tick by tick; fails closed.

    ``update`` takes the perceived hand position (``None`` when not seen) with the time its
    frame was captured (``hand_t``; default ``t``) and the measured tool position and
    velocity. No tool position (or a non-finite one) holds the arm; a velocity not reported
    (or non-finite) is the tool's displacement since the previous update over the time between
    (held on an update without one); an unseen hand is judged at its worst case (see
    ``SafetyParams``). ``time_to_rest`` is when the arm says its motion ends at rest (``None``:
    it cannot tell): a tool coming to rest within ``braking_time`` of its speed, and no sooner
    than it could brake, with the separation protective, is not stopped.
    """

    def __init__(self, params: SafetyParams | None = None) -> None:
        self.params = params or SafetyParams()
        self.params.check()
        self.tracker = HandTracker(
            max_hand_speed=self.params.max_hand_speed,
            zone=self.params.zone,
            velocity_window=self.params.velocity_window,
        )
        self.reset()

    def reset(self) -> None:
        """Forget the hand and any stop (a new episode): the hand is unknown again."""
        self.tracker.reset()
        self._stopped = False
        self._lost_while_stopped = False  # the hand was unseen at some time during this stop
        self._clear_since: float | None = None
        self._cell_clear = False
        self._unseen_reason = ""
        self._seen_since: float | None = None  # the hand seen in every reading since then
        self._last_tool: tuple[float, Vec3] | None = None  # (t, position) at the last update
        self.trips = 0

    def clear_cell(self) -> None:
        """An explicit "cell clear" (no person within reach): a never-seen hand may be presumed away.

        Until a hand is seen, the arm may then move as a hand at the monitored zone's edge
        allows (or freely without a zone); once seen, the hand is tracked as usual.
        """
        self.tracker.reset()
        self._cell_clear = True

    @property
    def stopped(self) -> bool:
        """True while the monitor holds the arm."""
        return self._stopped

    def _admit(self, t: float, hand: object, hand_t: float | None) -> str:
        """Give the tracker a hand reading; why it was refused ("" if trusted)."""
        captured = t if hand_t is None else hand_t
        if isinstance(captured, (int, float)) and captured > t + self.params.lookahead:
            # a frame from the future: the perception's clock is not the cell's, and no age of
            # its readings can be trusted (a frame of long ago would pass as fresh)
            return f"hand reading stamped {captured - t:.2f} s ahead of the cell's clock"
        return self.tracker.add(captured, hand)

    def _worst_case(
        self, t: float, hand: object, hand_t: float | None, tool: Vec3, velocity: Vec3
    ) -> tuple[Vec3 | None, float, float | None, str, float]:
        """(where the hand is judged, distance to the tool, its approach speed or None, why unseen,
        the fastest reach the sensor's noise may hide: ``HandTracker.hidden_speed``, 0 if unseen);
        ``velocity`` is the tool's."""
        p, tr = self.params, self.tracker
        captured = t if hand_t is None else hand_t
        why = "no hand in view" if hand is None else self._admit(t, hand, hand_t)
        if not why and t - captured > p.max_hand_age:
            why = f"hand reading {t - captured:.2f} s old"
        if why and not self._unseen_reason and hand is not None:  # once per loss of sight
            log.warning("hand unseen", t=round(t, 3), reason=why)
        self._unseen_reason = why
        where = tr.position
        if where is None:  # never seen
            if p.zone is not None:
                return None, p.zone.edge_distance(tool), None, why or "no hand seen yet", 0.0
            return None, (math.inf if self._cell_clear else 0.0), None, why or "no hand seen yet", 0.0
        assert tr.captured is not None
        slack = p.max_hand_speed * max(0.0, t - tr.captured)
        d = max(0.0, math.dist(where, tool) - slack)
        if why:
            if tr.suspect is not None and math.dist(tr.suspect, tool) < d:  # maybe another hand
                return tr.suspect, math.dist(tr.suspect, tool), None, why, 0.0
            return where, d, None, why, 0.0
        # a sensor so noisy that a reach faster than assumed_hand_speed can hide in its noise:
        # its readings are also tested along the approach (see HandTracker.velocity); so are
        # they while the tool closes on the hand if such a reach can hide for the period less
        # the frame's age (a frame shows a reach only that long after its capture)
        hidden = tr.hidden_speed(p.lookahead)
        along = hidden > p.assumed_hand_speed or (
            tr.hidden_speed(p.lookahead, t - captured) > p.assumed_hand_speed
            and closing_speed(velocity, tool, where) > p.creep_speed
        )
        v = tr.velocity(toward=tool if along else None)
        return where, d, (approach_speed(v, where, tool) if v is not None else None), "", hidden

    def update(
        self,
        t: float,
        hand: Vec3 | None,
        tool: Vec3 | None,
        tool_velocity: Vec3 | None,
        *,
        hand_t: float | None = None,
        time_to_rest: float | None = None,
    ) -> SafetyStatus:
        """The verdict at time ``t``; ``tripped`` is True when the arm must be stopped now."""
        p = self.params
        if tool is None or not finite(tool):
            self._last_tool = None
            return self._hold(t, "no tool position: the arm does not report where its tool is", hand, hand_t)
        tool = (float(tool[0]), float(tool[1]), float(tool[2]))
        last, self._last_tool = self._last_tool, (t, tool)
        if tool_velocity is not None and finite(tool_velocity):
            velocity: Vec3 = (float(tool_velocity[0]), float(tool_velocity[1]), float(tool_velocity[2]))
        elif last is not None and t - last[0] > 1e-9:  # not reported: from the tool's positions
            (x0, y0, z0), dt = last[1], t - last[0]
            velocity = ((tool[0] - x0) / dt, (tool[1] - y0) / dt, (tool[2] - z0) / dt)
        else:
            reason = "no tool velocity: the arm does not report how fast its tool moves"
            return self._hold(t, reason, hand, hand_t)
        where, d, v_h_seen, unseen, hidden = self._worst_case(t, hand, hand_t, tool, velocity)
        seen = not unseen
        # a hand seen but whose speed is not known yet (first reading, after a gap) is slowed
        # for as if it came at max_hand_speed; the stop waits for a measured speed
        v_h = v_h_seen if v_h_seen is not None else p.max_hand_speed
        v_trip = v_h if not seen or v_h_seen is not None else p.assumed_hand_speed
        speed = math.hypot(*velocity)
        # never seen: the worst case approaches straight at the tool
        closing = speed if where is None else closing_speed(velocity, tool, where)
        v_r = max(0.0, closing)
        required = protective_separation(p, v_trip, v_r)
        # One sampling period ahead, and the hand keeps coming while the arm brakes.
        # a hand coming faster than assumed_hand_speed is looked further ahead: its measured
        # speed lags the true one at the start of a reach (and under noise)
        ahead = p.hand_lookahead if v_trip > p.assumed_hand_speed else 0.0
        braking = self.braking_time(speed)
        trigger = required + (v_trip + v_r) * p.lookahead + v_trip * (braking + ahead)
        v_limit = max(v_h, self.assumed_speed(t) if seen else p.assumed_hand_speed)
        # a reach that may hide in the sensor's noise is slowed for, but a tool over
        # that limit only (the arm's limiter lags a limit that noise moves) is not stopped
        limit = self._limit(d, max(v_limit, hidden), speed, v_r, seen)
        stop_limit = limit if hidden <= v_limit else self._limit(d, v_limit, speed, v_r, seen)
        label = "hand" if seen else f"unseen hand ({unseen}), at worst"
        self._seen_since = (self._seen_since if self._seen_since is not None else t) if seen else None
        if self._stopped and not seen:
            self._lost_while_stopped = True
        elif (
            self._stopped
            and self._seen_since is not None
            and t - self._seen_since >= p.velocity_window - 1e-9
        ):
            # seen again long enough for its speed to be measured: what the hand does is known
            # again, and the usual resume applies (an arm near a hand that rests would wait forever)
            self._lost_while_stopped = False
        # the arm's speed limiter may lag behind a falling limit: well over it, stop
        over = seen and v_h_seen is not None and speed > stop_limit * p.overspeed_factor + 0.05
        # a tool already slower than creep_speed, with a seen hand still beyond the protective
        # separation, is held by its limit rather than stopped: a stop would change nothing but
        # the machine's state (and cost the resume hold)
        resting = seen and speed <= p.creep_speed and d >= required
        # a tool moving away from a seen hand at least as fast as the hand comes, with the
        # separation protective, is not stopped: it widens the separation, a stop would narrow
        # it (a still hand whose noise reads as a reach would otherwise stop every departure)
        receding = (
            seen
            and v_h_seen is not None
            and where is not None
            and speed > p.creep_speed
            and -closing >= v_h
            and d >= required
        )
        # a tool whose motion ends at rest within the time a stop from its speed may take, with
        # the separation protective now, is let to end it: a stop would change nothing but the
        # machine's state (and cost the resume hold). An arm that claims to come to rest sooner
        # than it could brake from its speed is not believed.
        ending = (
            seen
            and v_h_seen is not None
            and time_to_rest is not None
            and self._deceleration_time(speed) <= time_to_rest <= braking
            and d >= required
        )
        if not self._stopped:
            if ((d < trigger and not resting) or over) and not receding and not ending:
                self._stopped, self._clear_since, self._lost_while_stopped = True, None, not seen
                self.trips += 1
                reason = f"{label} {d:.2f} m from the tool, needs {trigger:.2f} m"
                if d >= trigger:
                    reason = (
                        f"tool at {speed:.2f} m/s, over its limit of {limit:.2f} m/s "
                        f"with the {label} {d:.2f} m away"
                    )
                return SafetyStatus(False, reason, d, required, v_h, v_r, True, 0.0, seen)
            return SafetyStatus(True, "", d, required, v_h, v_r, False, limit, seen)
        # Stopped: resume once the separation has allowed resume_speed for resume_after.
        # after a time unseen nobody knows what the hand did: resume only out of its reach
        near = self._lost_while_stopped and d < self.resume_separation()
        if allowed_speed(p, d, v_trip) >= p.resume_speed and not near:
            if self._clear_since is None:
                self._clear_since = t
            if t - self._clear_since >= p.resume_after - 1e-9:
                self._stopped = self._lost_while_stopped = False
                return SafetyStatus(True, "", d, required, v_h, v_r, False, limit, seen)
        else:
            self._clear_since = None
        reason = f"{label} {d:.2f} m from the tool, allows {limit:.2f} m/s (resumes at {p.resume_speed:g})"
        return SafetyStatus(False, reason, d, required, v_h, v_r, False, 0.0, seen)

    def _limit(self, d: float, v_h: float, speed: float, v_r: float, seen: bool) -> float:
        """The tool speed allowed at separation ``d`` from a hand approaching at ``v_h``."""
        p = self.params
        limit = allowed_speed(p, d, v_h)
        if speed > 0.02:  # the limit is on the speed toward the hand: moving away is not slowed
            limit /= max(v_r / speed, 0.3)
        if seen:  # creep is a whole speed, whatever its direction: a hand may set off toward it
            limit = max(p.creep_speed, limit)
        return limit

    def assumed_speed(self, t: float) -> float:
        """The speed a seen hand is presumed able to approach at, unmeasured, at time ``t``:
        ``assumed_hand_speed`` for a reading of now, rising to ``max_hand_speed`` (an unseen
        hand's) as the reading ages to ``max_hand_age`` — a hand at rest in an old frame may be
        moving by now."""
        p, captured = self.params, self.tracker.captured
        age = 0.0 if captured is None else max(0.0, t - captured)
        rise = (p.max_hand_speed - p.assumed_hand_speed) * min(1.0, age / p.max_hand_age)
        return p.assumed_hand_speed + rise

    def braking_time(self, speed: float) -> float:
        """How long (s) a tool at ``speed`` (m/s) may take to stop: ``stopping_time`` from
        ``stopping_speed`` or faster, proportionally less from slower (constant deceleration),
        after speeding up at that rate for one ``lookahead`` (the speed it may have by then)."""
        p = self.params
        return min(p.stopping_time, self._deceleration_time(speed) + p.lookahead)

    def _deceleration_time(self, speed: float) -> float:
        """How long (s) braking from ``speed`` takes at the deceleration of a stop from
        ``stopping_speed`` in ``stopping_time`` (the least time a tool can come to rest in)."""
        p = self.params
        return p.stopping_time * speed / max(p.stopping_speed, 1e-9)

    def resume_separation(self) -> float:
        """After the hand was unseen during a stop: the least separation (m) to move again at,
        so that a hand starting toward the arm at ``resume_hand_speed`` as it moves finds it
        protective."""
        p = self.params
        v = p.resume_hand_speed
        return p.intrusion + p.uncertainty + v * (p.reaction_time + p.stopping_time + p.lookahead)

    def _hold(self, t: float, reason: str, hand: object, hand_t: float | None) -> SafetyStatus:
        if hand is not None:  # still tracked, so that its speed is known when the arm is back
            self._admit(t, hand, hand_t)
        tripped = not self._stopped
        if tripped:
            self.trips += 1
            log.warning("protective hold", t=round(t, 3), reason=reason)
        self._stopped, self._clear_since, self._lost_while_stopped = True, None, True
        return SafetyStatus(False, reason, None, None, 0.0, 0.0, tripped, 0.0, False)
