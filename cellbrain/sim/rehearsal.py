"""The rehearsal: the simulated cell stepped against the wall clock (``cellbrain run --arm sim``).

Each tick the cell ticks once and the world (the pybullet UR10e, its controller and the
simulated operator) advances by the wall time since the previous tick, so a slow tick costs
what it would cost a real cell: the arm and the person kept moving meanwhile. Flags follow
one another; between flags the scene is reset (the operator clears the flag and restocks).

Perception runs under a ``PerceptionWatchdog``: the loop holds the world's lock while it
ticks and the watchdog lets it go only while it waits, so perception in its thread never
touches pybullet at the same time as the loop does.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from typing import Any

from ..reload import Definition
from ..watchdog import PerceptionWatchdog
from .config import SimConfig
from .episode import MOVING_SPEED, Episode, Simulation
from .world import PHYSICS_HZ

MAX_STEP = 1.0  # s: the most world time one tick may advance (a stalled loop does not leap)
DECISIONS_KEPT = 500  # the summary's decisions: the last ones only, so a shift stays small


class Rehearsal:
    """A ``cellbrain.runner.Driver`` over a ``Simulation``; ``setup()`` connects to pybullet."""

    def __init__(
        self,
        config: SimConfig,
        *,
        seed: int,
        target: str | None = None,
        budget: float = 0.05,
        timeout: float = 0.5,
    ) -> None:
        self.sim = Simulation(config)
        self.lock = threading.Lock()
        self.sim.perception_lock = self.lock
        self.seed = seed
        self.target = target
        self.budget = budget
        self.timeout = timeout
        self.flags_completed = 0
        self.episode: Episode | None = None
        self.watchdog: PerceptionWatchdog | None = None
        self._index = 0
        self._past_stops = 0
        self._past_stale = 0
        self._past_violations = 0  # judged against the true hand, as simulate judges them
        self._past_margin: float | None = None
        self._failure: str | None = None
        self._carry = 0.0  # physics steps owed to the wall clock (see _steps)
        self._decisions: deque[dict[str, Any]] = deque(maxlen=DECISIONS_KEPT)  # of finished flags

    # -- lifecycle ----------------------------------------------------------------------

    def setup(self) -> None:
        """Connect to pybullet, check the scene and start the first flag."""
        self.sim.setup()
        self.lock.acquire()
        self._start()

    def close(self) -> None:
        """Disconnect (a late perception call is given up and the lock given back first)."""
        if self.watchdog is not None:
            self.watchdog.close()
        if self.lock.locked():
            self.lock.release()
        self.sim.close()

    def _start(self) -> None:
        ep = self.sim.start(self._index, self.seed, self.target)
        self.watchdog = PerceptionWatchdog(
            ep.cell.perception, budget=self.budget, timeout=self.timeout, lock=self.lock
        )
        ep.cell.perception = self.watchdog
        self.episode = ep

    @property
    def cell(self) -> Any:
        """The cell of the flag under way."""
        assert self.episode is not None, "setup() first"
        return self.episode.cell

    # -- the Driver protocol ------------------------------------------------------------

    def tick(self, elapsed: float) -> None:
        """Tick the cell, then advance the world by ``elapsed`` wall seconds."""
        ep = self.episode
        assert ep is not None, "setup() first"
        self.sim.step(ep, self._steps(elapsed))
        if ep.finished_at is not None and ep.failure is None:
            self.flags_completed += 1
            self._past_stops += self._stops(ep)
            self._past_stale += self.watchdog.stale_ticks if self.watchdog else 0
            self._past_violations += ep.separation_violations
            self._past_margin = _least(self._past_margin, ep.min_separation_margin)
            self._decisions.extend({**d, "flag": ep.flag.name} for d in ep.decisions)
            self._index += 1
            self._start()
        elif ep.failure is not None and ep.fault is None and self._failure is None:
            self._failure = ep.failure  # e.g. a block lost: the cell cannot go on
            self.cell.machine.arm.stop("controlled")

    def stop(self) -> None:
        """A controlled stop of the arm."""
        self.sim.arm.stop("controlled")

    def settle(self, elapsed: float) -> bool:
        """Advance the world (not the cell); True once the arm is at rest."""
        self.sim.advance_world(self._steps(elapsed))
        _, velocity = self.sim.arm.tcp_motion()
        return not self.sim.arm.status().busy and math.hypot(*velocity) < MOVING_SPEED

    def _steps(self, elapsed: float) -> int:
        """Physics steps for ``elapsed`` wall seconds (at least one, at most ``MAX_STEP``); the
        fraction left over is carried to the next tick, so the world keeps the wall's pace at
        rates that do not divide the physics rate (100 Hz: 2, 3, 2, 2, 3 ... steps)."""
        self._carry = min(self._carry + elapsed * PHYSICS_HZ, MAX_STEP * PHYSICS_HZ)
        steps = max(1, int(self._carry))
        self._carry -= steps
        return steps

    @staticmethod
    def _stops(ep: Episode) -> int:
        return sum(tr.target == "protective_stop" for tr in ep.cell.machine.transitions)

    def stops(self) -> int:
        """Protective stops over every flag so far."""
        return self._past_stops + (self._stops(self.episode) if self.episode is not None else 0)

    def fault(self) -> str | None:
        """The cell's fault, or the episode failure that ended the rehearsal."""
        ep = self.episode
        return ep.fault if ep is not None and ep.fault is not None else self._failure

    def report(self) -> dict[str, Any]:
        """The perception watchdog's counts, the separation judged against the simulated
        operator's true hand (violation ticks and the least margin, m, as `simulate` reports
        them), how long the flag under way has run, and the last ``DECISIONS_KEPT`` decisions
        (each with its flag; times are from that flag's start)."""
        ep = self.episode
        stale = self._past_stale + (self.watchdog.stale_ticks if self.watchdog else 0)
        decisions = deque(self._decisions, maxlen=DECISIONS_KEPT)
        violations, margin = self._past_violations, self._past_margin
        if ep is not None:
            decisions.extend({**d, "flag": ep.flag.name} for d in ep.decisions)
            violations += ep.separation_violations
            margin = _least(margin, ep.min_separation_margin)
        return {
            "perception_stale_ticks": stale,
            "separation_violations": violations,
            "min_separation_margin_m": round(margin, 3) if margin is not None else None,
            "flag_under_way_s": round(self.sim.world.t, 3),
            "decisions": list(decisions),
        }

    # -- hot reload ---------------------------------------------------------------------

    def swap(self, new: Definition) -> None:
        """Take new flags, rules and plugins (``cellbrain.reload.ReloadTarget``)."""
        self.sim.swap(new, self.episode)


def _least(a: float | None, b: float | None) -> float | None:
    """The smaller of two margins, either of which may not be known yet."""
    return b if a is None else a if b is None else min(a, b)


__all__ = ["Rehearsal"]
