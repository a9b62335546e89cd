"""What an agent sees at a decision point, as Gymnasium spaces: the one encoding shared by
``FlagAssembly-v0`` and a trained agent running as a cellbrain policy (``--policy gym:FILE``),
so that the agent sees in the cell exactly what it saw while it learned."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from ..flags import FlagSet
from ..policies.probability import ProbabilityTable

SIDES = ("left", "right")  # user_side: 0 unknown, 1 left, 2 right


@dataclass(frozen=True)
class Encoding:
    """The observation and action spaces of a flag set.

    Actions: ``0`` waits to be asked; ``k`` (1..C) fetches colour ``colors[k - 1]``; ``C + k``
    waits to be asked with the arm prepared for colour ``colors[k - 1]`` (above its slots: the
    cell's ``Prepare``, carried out when the arm is free and nothing is asked).
    Observation (a ``Dict``): ``delivered`` (the accepted stripes, ``k`` = colour ``k - 1``,
    0 = none yet), ``refused`` (colours refused since the last stripe), ``stock`` (usable
    blocks per colour, capped at ``max_stock``), ``user_side``, ``hand`` (the colour in the
    operator's hand + 1, 0 = none) and ``prior`` (P(next colour | accepted stripes) from the
    flag set's weights, refused colours left out).
    """

    colors: tuple[str, ...]
    max_stripes: int
    max_stock: int
    table: ProbabilityTable

    @classmethod
    def of(
        cls, flags: FlagSet, colors: Sequence[str] | None = None, like: Sequence[FlagSet] = ()
    ) -> Encoding:
        """The encoding of a flag set: its colours sorted by name, or ``colors`` (which must
        hold them all); with ``like``, array sizes that fit every one of those flag sets too
        (several flag sets, one observation space)."""
        every = [flags, *like]
        if colors is None:
            colors = sorted({c for f in every for c in f.colors})
        missing = sorted(set(flags.colors) - set(colors))
        if missing:
            raise ValueError(f"colours {', '.join(missing)} are not among {', '.join(colors)}")
        longest = max((len(fl.stripes) for f in every for fl in f.flags.values()), default=1)
        most = max((n for f in every for n in f.inventory.values()), default=1)
        return cls(tuple(colors), longest, most, ProbabilityTable(flags))

    @property
    def action_space(self) -> spaces.Discrete:
        """Wait, fetch one of the colours, or wait prepared for one of them."""
        return spaces.Discrete(1 + 2 * len(self.colors))

    @property
    def observation_space(self) -> spaces.Dict:
        """The ``Dict`` space of ``encode``'s observations."""
        c = len(self.colors)
        return spaces.Dict(
            {
                "delivered": spaces.MultiDiscrete([c + 1] * self.max_stripes),
                "refused": spaces.MultiBinary(c),
                "stock": spaces.MultiDiscrete([self.max_stock + 1] * c),
                "user_side": spaces.Discrete(1 + len(SIDES)),
                "hand": spaces.Discrete(c + 1),
                "prior": spaces.Box(0.0, 1.0, shape=(c,), dtype=np.float32),
            }
        )

    def decode(self, action: int) -> tuple[str, str | None]:
        """What an action does: ``("wait", None)``, ``("fetch", colour)`` or ``("prepare", colour)``."""
        action, c = int(action), len(self.colors)
        if not 0 <= action <= 2 * c:
            raise ValueError(f"expected an action in 0..{2 * c}, found {action}")
        if action == 0:
            return "wait", None
        return ("fetch", self.colors[action - 1]) if action <= c else ("prepare", self.colors[action - c - 1])

    def color_of(self, action: int) -> str | None:
        """The colour an action fetches (``None``: it waits, prepared or not)."""
        kind, color = self.decode(action)
        return color if kind == "fetch" else None

    def prepared_for(self, action: int) -> str | None:
        """The colour an action waits prepared for (``None``: it waits at home or fetches)."""
        kind, color = self.decode(action)
        return color if kind == "prepare" else None

    def encode(
        self,
        delivered: Sequence[str],
        rejected: Collection[str],
        stock: Mapping[str, int] | None,
        user_side: str | None = None,
        holding: str | None = None,
        **context: Any,
    ) -> dict[str, Any]:
        """The observation of a decision point, from what ``Policy.candidates`` is given (its
        other context keys are not observed)."""
        index = {c: i for i, c in enumerate(self.colors)}
        shown = [index[c] + 1 for c in delivered if c in index][: self.max_stripes]
        prior = self.table.distribution(delivered, exclude=rejected)
        return {
            "delivered": np.array(shown + [0] * (self.max_stripes - len(shown)), dtype=np.int64),
            "refused": np.array([int(c in rejected) for c in self.colors], dtype=np.int8),
            "stock": np.array(
                [min(max(int((stock or {}).get(c, 0)), 0), self.max_stock) for c in self.colors],
                dtype=np.int64,
            ),
            "user_side": SIDES.index(user_side) + 1 if user_side in SIDES else 0,
            "hand": index[holding] + 1 if holding in index else 0,
            "prior": np.array([prior.get(c, 0.0) for c in self.colors], dtype=np.float32),
        }


def state_key(observation: Mapping[str, Any]) -> str:
    """A tabular agent's state: the accepted stripes and the refused colours (``"1.3|0010"``)."""
    stripes = ".".join(str(int(k)) for k in observation["delivered"] if int(k))
    refused = "".join(str(int(b)) for b in observation["refused"])
    return f"{stripes}|{refused}"


__all__ = ["SIDES", "Encoding", "state_key"]
