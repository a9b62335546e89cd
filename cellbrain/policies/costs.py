"""What the outcomes of an anticipation decision cost, in seconds, and the file that keeps them.

The ``bayes`` policy weighs three outcomes of a stripe against the oracle (which fetches the
right block at once):

- ``request``: the robot waits to be asked; the stripe is delivered this much later;
- ``wrong``: the robot fetches a wrong block, is refused, and fetches the right one at once;
- ``request_after_wrong``: after a refused fetch, waiting to be asked costs this much more
  than fetching the right block at once;
- ``request_with_intent``: the robot fetches the right block the moment the operator's hand
  sets off to ask (a perfect reading of the moving hand): what is left of ``request`` when
  the intent is known at the reach's start (optional; 0 when not measured);
- ``reactive``: what asking costs when the arm waits at home instead of above the likely
  blocks (the reactive baseline's ``request``; optional, default ``request``).

Each is a pair (first stripe, later stripes): the first stripe is asked for from a standing
start, later ones while the operator places the previous block. The numbers are not typed in:
``cellbrain costs`` measures them in the simulator for a layout and an operator profile
(``cellbrain.sim.cost_calibration``) and writes a costs file (JSON), which
``--costs FILE`` gives to the policy.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from .. import _yaml
from .._validate import Problems
from ..files import write_atomic
from .base import is_number

FORMAT = "cellbrain-costs"
VERSION = 1
OUTCOMES = ("request", "wrong", "request_after_wrong", "request_with_intent", "reactive")
REQUIRED = OUTCOMES[:3]
Pair = tuple[float, float]


@dataclass(frozen=True)
class Costs:
    """Seconds each outcome adds to a stripe, as (first stripe, later stripes)."""

    request: Pair
    wrong: Pair
    request_after_wrong: Pair
    request_with_intent: Pair = (0.0, 0.0)
    reactive: Pair | None = None  # asking in a cell whose arm waits at home (default: request)
    measured: dict[str, Any] = field(default_factory=dict, compare=False)  # how: layout, operator, runs

    def with_intent(self) -> Costs:
        """These costs for a cell that knows the operator's request when the reach starts."""
        return replace(self, request=self.request_with_intent)

    def of(self, outcome: str, stripe: int) -> float:
        """The cost of ``outcome`` at stripe index ``stripe`` (0 is the first)."""
        pair: Pair = getattr(self, outcome) or self.request
        return pair[0] if stripe == 0 else pair[1]

    def to_json(self) -> str:
        doc = {"format": FORMAT, "version": VERSION, **asdict(self)}
        for key in OUTCOMES:
            if doc[key] is None:
                del doc[key]
            else:
                doc[key] = {"first": round(doc[key][0], 4), "next": round(doc[key][1], 4)}
        return json.dumps(doc, indent=1)

    def save(self, path: str | Path) -> None:
        """Write the costs file whole, or not at all (a temporary file is renamed)."""
        write_atomic(Path(path), self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | Path) -> Costs:
        """Read a costs file; every problem at once, each with ``file:line:col``."""
        problems = Problems(path)
        root = _yaml.load(path)  # JSON is YAML: a position for every value
        what = f"a JSON object with 'format': {FORMAT!r} and {', '.join(map(repr, REQUIRED))}"
        if root is None or not isinstance(root.value, dict):
            problems.fail(root or (1, 1), f"expected {what}")
        problems.check_keys(
            root, ("format", "version", *OUTCOMES, "measured"), "the costs file", ("format", *REQUIRED)
        )
        v = root.value
        if "format" in v and v["format"].value != FORMAT:
            problems.add(v["format"], f"expected format {FORMAT!r}, found {v['format'].value!r}")
        if "version" in v and v["version"].value != VERSION:
            problems.add(v["version"], f"expected version {VERSION}, found {v['version'].value!r}")
        pairs: dict[str, Pair] = {}
        for key in (k for k in OUTCOMES if k in v):
            node = v[key]
            entry = node.value if isinstance(node.value, dict) else None
            expected = f"expected {key!r} as {{first: seconds, next: seconds}}, both 0 or more"
            if entry is None:
                problems.add(node, f"{expected}; found {_yaml.describe(node.value)}")
            elif set(entry) != {"first", "next"}:
                problems.add(node, f"{expected}; found the keys {', '.join(sorted(entry)) or 'none'}")
            elif bad := [k for k in ("first", "next") if not _seconds(entry[k].value)]:
                problems.add(
                    entry[bad[0]], f"{expected}; found {bad[0]}: {_yaml.describe(entry[bad[0]].value)}"
                )
            else:
                pairs[key] = (float(entry["first"].value), float(entry["next"].value))
        measured = v["measured"].plain() if "measured" in v else {}
        if not isinstance(measured, dict):
            problems.add(v["measured"], "expected 'measured' as an object")
        problems.raise_if_any()
        return cls(**pairs, measured=measured)


__all__ = ["FORMAT", "OUTCOMES", "Costs"]


def _seconds(value: Any) -> bool:
    """A number of seconds a cost can be: finite, 0 or more (a truth value is none)."""
    return is_number(value) and math.isfinite(value) and value >= 0
