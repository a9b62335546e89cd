"""Trained agents: a tabular agent learned on ``FlagAssembly-v0``, its file, and the cellbrain
policy that runs it in any cell (``--policy gym:FILE``).

The agent file is JSON (``format: cellbrain-gym-agent``, ``version: 2``; version 1 files, which
have no prepare actions, still load): the colours of the flag set it learned on (in action
order), ``prepare`` (whether it also chose among the prepare actions), and per state
(``state_key``: accepted stripes and refused colours) the estimated remaining seconds of each
action, their spread (the sum of squared deviations) and how often it was tried;
``min_visits``: how often an action must have been tried before the agent relies on it. Until
then it does what the flag set's prior says (fetch the likeliest colour).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .. import _yaml
from .._validate import Problems
from ..counts import flag_set_id
from ..files import write_atomic
from ..flags import FlagSet
from ..logs import get_logger
from ..policies.base import Candidate
from .observation import Encoding, state_key

log = get_logger("cellbrain.gym")
FORMAT = "cellbrain-gym-agent"
VERSION = 2
VERSIONS = (1, 2)  # the versions read: 1 is 2 without prepare actions


def legal_actions(observation: Mapping[str, Any], prepare: bool = False) -> list[int]:
    """Wait, and fetching each colour that is in stock and not refused; with ``prepare``, also
    waiting prepared for each of those colours."""
    stock, refused = observation["stock"], observation["refused"]
    usable = [k for k in range(len(stock)) if int(stock[k]) > 0 and not int(refused[k])]
    return [0] + [k + 1 for k in usable] + ([len(stock) + k + 1 for k in usable] if prepare else [])


def prior_action(observation: Mapping[str, Any]) -> int:
    """The probability policy's choice: the likeliest legal colour, or wait if none is likely."""
    prior = observation["prior"]
    best = max(legal_actions(observation)[1:], key=lambda a: (float(prior[a - 1]), -a), default=0)
    return best if best and float(prior[best - 1]) > 0 else 0


@dataclass
class TabularAgent:
    """Remaining-time estimates per (state, action): the mean seconds to the end of the flag,
    their spread and how often each action was tried.

    It acts as the flag set's prior says (``prior_action``) unless another action, tried at
    least ``min_visits`` times, as has the prior's, is faster beyond both estimates' standard
    errors: a few lucky episodes do not make it depart from the prior."""

    colors: tuple[str, ...]
    cost: dict[str, list[float]] = field(default_factory=dict)  # state -> mean seconds to the end
    visits: dict[str, list[int]] = field(default_factory=dict)
    spread: dict[str, list[float]] = field(default_factory=dict)  # sum of squared deviations
    min_visits: int = 3
    prepare: bool = False  # also chooses among the prepare actions (actions C+1..2C)
    flag_sets: tuple[str, ...] = ()  # ``flag_set_id``s of the flag sets it learned on (): not known)

    @property
    def actions(self) -> int:
        """How many actions each state has estimates for."""
        return 1 + len(self.colors) * (2 if self.prepare else 1)

    def error(self, key: str, action: int) -> float:
        """The standard error (s) of the estimate of ``action`` in state ``key``."""
        n = self.visits[key][action]
        return math.sqrt(self.spread[key][action] / (n - 1) / n) if n > 1 else math.inf

    def act(self, observation: Mapping[str, Any]) -> int:
        """The prior's action, or one shown faster than it (see the class doc)."""
        default = prior_action(observation)
        key = state_key(observation)
        tried = self.visits.get(key)
        if tried is None or tried[default] < self.min_visits:
            return default
        cost = self.cost[key]
        known = [a for a in legal_actions(observation, self.prepare) if tried[a] >= self.min_visits]
        best = min(known, key=lambda a: (cost[a], a))
        if best != default and cost[best] + self.error(key, best) + self.error(key, default) < cost[default]:
            return best
        return default

    def update(self, key: str, action: int, seconds: float) -> None:
        """Add one observed remaining time of ``action`` in state ``key`` (Welford's running
        mean and spread)."""
        n = self.actions
        cost = self.cost.setdefault(key, [0.0] * n)
        visits = self.visits.setdefault(key, [0] * n)
        spread = self.spread.setdefault(key, [0.0] * n)
        visits[action] += 1
        delta = seconds - cost[action]
        cost[action] += delta / visits[action]
        spread[action] += delta * (seconds - cost[action])

    # -- the file --------------------------------------------------------------------------

    def to_json(self) -> str:
        """The agent file's text."""
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "colors": list(self.colors),
            "prepare": self.prepare,
            "min_visits": self.min_visits,
            **({"flag_sets": list(self.flag_sets)} if self.flag_sets else {}),
            "states": {
                k: {
                    "seconds": [round(c, 4) for c in self.cost[k]],
                    "spread": [round(c, 4) for c in self.spread.get(k, [0.0] * len(self.cost[k]))],
                    "visits": self.visits[k],
                }
                for k in sorted(self.cost)
            },
        }
        return json.dumps(doc, indent=1)

    def save(self, path: str | Path) -> None:
        """Write the agent file (whole, or not at all: a temporary file is renamed)."""
        write_atomic(Path(path), self.to_json())

    @classmethod
    def load(cls, path: str | Path) -> TabularAgent:
        """Read an agent file; every problem is reported at once, with ``file:line:col``."""
        problems = Problems(path)
        root = _yaml.load(path)  # JSON is YAML: positions for every value
        if root is None or not isinstance(root.value, dict):
            problems.fail(root or (1, 1), "expected a JSON object with 'format', 'colors' and 'states'")
        problems.check_keys(
            root,
            ("format", "version", "colors", "prepare", "min_visits", "flag_sets", "states"),
            "the agent file",
            ("format", "colors", "states"),
        )
        problems.raise_if_any()
        v = root.value
        if v["format"].value != FORMAT:
            problems.add(v["format"], f"expected format {FORMAT!r}, found {v['format'].value!r}")
        if "version" in v and v["version"].value not in VERSIONS:
            problems.add(v["version"], f"expected version {VERSION}, found {v['version'].value!r}")
        colors_node = v["colors"]
        colors = [c.value for c in colors_node.value] if isinstance(colors_node.value, list) else None
        if not colors or not all(isinstance(c, str) for c in colors):
            problems.fail(colors_node, "expected 'colors' as a non-empty list of colour names")
        agent = cls(tuple(colors))
        if "prepare" in v:
            if not isinstance(v["prepare"].value, bool):
                problems.add(
                    v["prepare"], f"expected 'prepare' as true or false, found {v['prepare'].value!r}"
                )
            elif v.get("version") is not None and v["version"].value == 1 and v["prepare"].value:
                problems.add(v["prepare"], "a version 1 agent file has no prepare actions")
            else:
                agent.prepare = v["prepare"].value
        n = agent.actions
        if "min_visits" in v:
            m = v["min_visits"].value
            if isinstance(m, bool) or not isinstance(m, int) or m < 1:
                problems.add(
                    v["min_visits"], f"expected 'min_visits' as a whole number of at least 1, found {m!r}"
                )
            else:
                agent.min_visits = m
        if "flag_sets" in v:
            ids = v["flag_sets"].value
            if not isinstance(ids, list) or not all(isinstance(i.value, str) for i in ids):
                problems.add(v["flag_sets"], "expected 'flag_sets' as a list of flag-set ids (text)")
            else:
                agent.flag_sets = tuple(i.value for i in ids)
        states = v["states"]
        if not isinstance(states.value, dict):
            problems.fail(states, "expected 'states' as an object state -> {seconds, visits}")
        for key, node in states.value.items():
            entry = node.value if isinstance(node.value, dict) else {}
            seconds, visits = entry.get("seconds"), entry.get("visits")
            s = (
                [x.value for x in seconds.value]
                if seconds is not None and isinstance(seconds.value, list)
                else []
            )
            c = (
                [x.value for x in visits.value]
                if visits is not None and isinstance(visits.value, list)
                else []
            )
            if not (
                len(s) == n
                and len(c) == n
                and all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in s
                )
                and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in c)
            ):
                problems.add(
                    node,
                    f"state {key!r}: expected {{seconds: {n} finite numbers, "
                    f"visits: {n} counts of at least 0}}",
                )
                continue
            spread = entry.get("spread")
            d = (
                [x.value for x in spread.value]
                if spread is not None and isinstance(spread.value, list)
                else [0.0] * n
            )
            if len(d) != n or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and x >= 0
                for x in d
            ):
                problems.add(spread or node, f"state {key!r}: expected 'spread' as {n} numbers of at least 0")
                continue
            agent.cost[key] = [float(x) for x in s]
            agent.visits[key] = [int(x) for x in c]
            agent.spread[key] = [float(x) for x in d]
        problems.raise_if_any()
        return agent


class AgentPolicy:
    """A trained agent as a cellbrain policy: it sees what it saw in ``FlagAssembly-v0``."""

    anticipates_first = True

    def __init__(self, agent: TabularAgent, flags: FlagSet, name: str = "gym") -> None:
        self.agent = agent
        self.name = name
        try:
            self.encoding = Encoding.of(flags, colors=agent.colors)
        except ValueError as exc:
            raise ValueError(
                f"the agent learned on other colours: {exc}; train it on this flag set"
            ) from None
        if agent.flag_sets and flag_set_id(flags) not in agent.flag_sets:
            log.warning(
                "the agent learned on other flags: its choices fit their odds, not these; "
                "train it on this flag set (cellbrain learn --flags FILE)",
                agent=name,
                flags=flags.source,
            )

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> list[Candidate]:
        """The agent's action in this situation: one candidate, or none to wait."""
        obs = self.encoding.encode(delivered, rejected, stock, **context)
        color = self.encoding.color_of(self.agent.act(obs))
        return [Candidate(color, 1.0, self.name)] if color else []

    def standby(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Collection[str] = (),
        stock: Mapping[str, int] | None = None,
        **context: Any,
    ) -> dict[str, float]:
        """Where the arm waits when the agent's action is to wait prepared for a colour."""
        obs = self.encoding.encode(delivered, rejected, stock, **context)
        color = self.encoding.prepared_for(self.agent.act(obs))
        return {color: 1.0} if color else {}


def load_agent_policy(path: str | Path, flags: FlagSet) -> AgentPolicy:
    """The policy of ``--policy gym:FILE``: the agent file, checked against ``flags``."""
    from ..errors import ConfigError, Problem

    agent = TabularAgent.load(path)
    try:
        return AgentPolicy(agent, flags, name=f"gym:{Path(path).name}")
    except ValueError as exc:
        raise ConfigError([Problem(str(path), 1, 1, str(exc))]) from None


def train_tabular(
    env: Any,
    episodes: int,
    *,
    seed: int,
    epsilon: float = 0.2,
    agent: TabularAgent | None = None,
    prepare: bool = False,
    on_episode: Callable[[int], object] | None = None,
) -> TabularAgent:
    """Every-visit Monte Carlo control on ``env`` (a ``FlagAssemblyEnv``): ε-greedy episodes,
    each (state, action) credited with the seconds that remained after it (``on_episode(i)``
    after each); with ``prepare`` (for a new agent) the prepare actions are tried too. Seeded:
    the same ``seed`` gives the same agent."""
    agent = agent or TabularAgent(env.encoding.colors, prepare=prepare)
    rng = np.random.default_rng(seed)
    for i in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(2**31 - 1)))
        trail: list[tuple[str, int, float]] = []
        done = False
        while not done:
            legal = legal_actions(obs, agent.prepare)
            action = int(rng.choice(legal)) if rng.random() < epsilon else agent.act(obs)
            key = state_key(obs)
            obs, reward, terminated, truncated, _ = env.step(action)
            trail.append((key, action, -reward))
            done = terminated or truncated
        remaining = 0.0
        for key, action, seconds in reversed(trail):
            remaining += seconds
            agent.update(key, action, remaining)
        if on_episode is not None:
            on_episode(i)
    learned_on = getattr(getattr(env, "unwrapped", env), "flag_sets", ())
    agent.flag_sets = tuple(sorted({*agent.flag_sets, *(flag_set_id(f) for f in learned_on)}))
    return agent


__all__ = [
    "AgentPolicy",
    "TabularAgent",
    "legal_actions",
    "load_agent_policy",
    "prior_action",
    "train_tabular",
]
