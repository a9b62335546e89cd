"""A custom cell as a plugin: a new state, a new condition, a new policy and an extra rule.

Run it in the pybullet cell with the public CLI::

    cellbrain simulate --plugin examples/custom_cell.py --policy fits
    cellbrain simulate --plugin examples/custom_cell.py --policy rules --rules examples/custom_cell_rules.yaml

- ``ReadyMachine`` adds a state ``waiting_ready``: with nothing to fetch, the arm waits
  above the middle of the stock instead of at home, so the next pick starts closer.
- ``reach`` is a ``float`` condition: how far (m) the operator's hand is from the robot's
  base; ``examples/custom_cell_rules.yaml`` uses it as ``reach: {max: 1.2}``.
- ``fits`` is a table policy: once the accepted stripes fit one flag only, its next stripe;
  otherwise the most frequent next stripe among the flags that fit.
- ``hurry_when_close`` is an extra Experta rule: a request made while the operator leans in
  (``reach`` below 1.1 m) is logged as urgent (a decision of the plugin's own kind).

``python examples/custom_cell.py`` runs one episode of each policy in the pybullet cell.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path
from typing import Any

import cellbrain
from cellbrain.experta import MATCH, Field, Rule
from cellbrain.facts import Decision, Hover, Tick, Value
from cellbrain.statemachine import Move, StateMachine, TickInput
from cellbrain.states import state

HERE = Path(__file__).resolve()


class ReadyMachine(StateMachine):
    """The default machine, plus a state that waits above the stock."""

    @state(initial=True, takes_requests=True, to=("picking_up", "waiting_ready"))
    def idle(self, inp: TickInput) -> None:
        """Waiting at home: a Fetch starts a pick, otherwise go and wait above the stock."""
        super().idle(inp)
        if self.state == "idle" and self.plan_done and not inp.arm.busy:
            self.enter(
                "waiting_ready", "nothing to fetch: waiting above the stock", [Move(self.ready_pose())]
            )

    @state(takes_requests=True, to=("picking_up",))
    def waiting_ready(self, inp: TickInput) -> None:
        """Waiting above the stock: a Fetch starts a pick from here."""
        StateMachine.idle(self, inp)

    def ready_pose(self) -> cellbrain.Pose:
        xs = [s.pose.x for s in self.workspace.slots]
        ys = [s.pose.y for s in self.workspace.slots]
        return cellbrain.Pose(sum(xs) / len(xs), sum(ys) / len(ys), self.workspace.home.z)


def reach(observation: cellbrain.Observation, memory: Any) -> float | None:
    """Distance (m) of the operator's hand from the robot's base, if the hand is seen."""
    if observation.hand is None:
        return None
    return round(math.hypot(observation.hand[0], observation.hand[1]), 2)


class FitsPolicy:
    """The next stripe of the flags that still fit the accepted stripes."""

    name = "fits"
    anticipates_first = False

    def __init__(self, flags: cellbrain.FlagSet) -> None:
        self.flags = flags

    def candidates(
        self, *, delivered=(), rejected=(), stock=None, **context: Any
    ) -> list[cellbrain.Candidate]:
        n = len(delivered)
        fits = [
            f for f in self.flags.flags.values() if len(f.stripes) > n and f.stripes[:n] == tuple(delivered)
        ]
        counts = Counter(f.stripes[n] for f in fits)
        total = sum(counts.values()) or 1
        return [cellbrain.Candidate(c, k / total, "fits") for c, k in counts.most_common()]


def fits(flags: cellbrain.FlagSet | None = None, **context: Any) -> FitsPolicy:
    """the next stripe of the flags that still fit (plugin example)"""
    if flags is None:
        raise TypeError("the fits policy needs flags=")
    return FitsPolicy(flags)


class Urgent(Decision):
    """The plugin's own decision: a request made while the operator leans in."""

    color = Field(str, mandatory=True)


@Rule(Hover(color=MATCH.color), Value(name="reach", value=MATCH.reach), Tick())
def hurry_when_close(engine: Any, color: str, reach: float) -> None:
    if reach < 1.1 and color != "violet":
        engine.declare(Urgent(color=color))


machine = ReadyMachine
conditions = [cellbrain.Condition("reach", reach, float, "hand distance from the robot base (m)")]
policies = {"fits": fits}
rules = [hurry_when_close]


def main(episodes: int = 1) -> list[dict[str, Any]]:
    """One episode per policy in the pybullet cell, with this file as the plugin."""
    from cellbrain.plugins import load_plugin
    from cellbrain.sim import SimConfig, Simulation

    plugin = load_plugin(HERE)
    flags = cellbrain.load_flags(cellbrain.default_path("flags"))
    rules_file = HERE.with_name("custom_cell_rules.yaml")
    results = []
    for policy in ("fits", "rules"):
        config = SimConfig(flags=flags, policy=policy, plugins=[plugin], max_time=150)
        sim = Simulation(config)  # registers the plugin's condition and policy
        if policy == "rules":
            config.rules = cellbrain.load_rules(rules_file, flags=flags)
        with sim:
            for i in range(episodes):
                m = sim.run_episode(i, 5)
                assert sim.last_episode is not None
                waits = sum(tr.target == "waiting_ready" for tr in sim.last_episode.cell.machine.transitions)
                results.append(m | {"waiting_ready": waits})
                print(
                    f"{policy:<6} {m['flag']:<12} done={m['completed']!s:<5} {m['makespan_s']:5.1f} s "
                    f"requests={m['explicit_requests']} wrong={m['wrong_fetches']} waiting_ready={waits}"
                )
    return results


if __name__ == "__main__":
    main()
