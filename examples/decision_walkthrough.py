"""A headless walk-through of the decisions: how each policy guesses the stripes of a flag.

For every stripe after the first, the policy proposes a colour; a wrong guess is refused
(as the operator would with the violet block) and the policy proposes again. The table
shows the guesses per stripe, then the Experta engine makes the same decisions live.
"""

from __future__ import annotations

from typing import Any

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path
from cellbrain.engine import Engine
from cellbrain.facts import Fetch
from cellbrain.memory import TaskMemory
from cellbrain.observations import Observation

FLAGS_SHOWN = ("Peru", "France", "Portugal", "Ireland")


def guesses(policy: cellbrain.Policy, stripes: tuple[str, ...]) -> list[list[str]]:
    """For each stripe after the first: the colours proposed until the right one (or none)."""
    out = []
    for i in range(1, len(stripes)):
        refused: list[str] = []
        tried: list[str] = []
        while True:
            cands = policy.candidates(delivered=stripes[:i], rejected=tuple(refused))
            if not cands:
                break
            tried.append(cands[0].color)
            if cands[0].color == stripes[i]:
                break
            refused.append(cands[0].color)
        out.append(tried)
    return out


def engine_walk(policy: cellbrain.Policy, stripes: tuple[str, ...], stock: dict[str, int]) -> list[str]:
    """The Fetch decisions the knowledge engine makes while the flag is built."""
    engine, memory, fetched = Engine(policy), TaskMemory(delivered=[stripes[0]]), []
    for want in stripes[1:]:
        for _ in range(len(stock) + 1):
            decisions = engine.tick(Observation(stock=stock), memory)
            fetch = next((d for d in decisions if isinstance(d, Fetch)), None)
            if fetch is None:
                fetched.append(f"(asks for {want})")
                break
            fetched.append(fetch["color"])
            if fetch["color"] == want:
                break
            memory.rejected.append(fetch["color"])
        memory.accept(want)
    return fetched


def main() -> dict[str, Any]:
    flags = cellbrain.load_flags(default_flags_path())
    rules = cellbrain.load_rules(default_rules_path(), flags=flags)
    policies = {
        name: cellbrain.make_policy(name, flags=flags, rules=rules) for name in ("probability", "rules")
    }
    report: dict[str, Any] = {}
    print(f"{'flag':<10} {'policy':<12} guesses per stripe (after the operator's first block)")
    for name in FLAGS_SHOWN:
        stripes = flags.flag(name).stripes
        for pname, policy in policies.items():
            g = guesses(policy, stripes)
            report[f"{name}/{pname}"] = g
            shown = "  |  ".join(" -> ".join(t) if t else "(none)" for t in g)
            print(f"{name:<10} {pname:<12} {shown}")
    print()
    stock = dict(flags.inventory)
    for name in FLAGS_SHOWN:
        walk = engine_walk(policies["rules"], flags.flag(name).stripes, stock)
        report[f"{name}/engine"] = walk
        print(f"engine, rules policy, {name}: fetches {' , '.join(walk)}")
    return report


if __name__ == "__main__":
    main()
