"""Conditions: the keys a YAML rule's ``when:`` may use, registered by name.

One registration adds a key everywhere: rule files accept and validate it (``file:line:col``
and did-you-mean), ``cellbrain schema rules`` describes it, the engine puts its current
value into working memory as a ``Value`` fact each tick (so anticipation re-runs when it
changes) and hands it to table policies as keyword context, and the rule compiler matches
it. In YAML a ``str``, ``bool`` or ``int`` condition matches by equality; a ``float`` one by
a number (equality) or ``{min: a, max: b}`` (either bound may be left out)::

    import cellbrain

    fatigue = cellbrain.Condition(
        "fatigue", lambda observation, memory: observation.extras.get("fatigue", 0.0), float
    )
    cellbrain.register_condition(fatigue)

The built-in keys (``delivered``, ``rejected``, ``grasped``, ``min_confidence``,
``user_side``, ``holding``) are in the same registry; their patterns use the dedicated facts
(``Task``, ``Grasped``, ``UserSide``, ``InHand``).
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from .errors import UnknownNameError, defined_at, described

if TYPE_CHECKING:
    from .memory import TaskMemory
    from .observations import Observation

TYPES: tuple[type, ...] = (str, bool, int, float)
BUILTIN = "built-in"


@dataclass(frozen=True)
class Condition:
    """A ``when:`` key: ``value(observation, memory)`` gives its current value, of ``type``.

    ``value`` may return ``None`` when the value is unknown; then no rule using the key
    matches. ``kind`` is for the built-in keys only (lists of colours and the like).
    """

    name: str
    value: Callable[[Observation, TaskMemory], Any]
    type: type = str
    help: str = ""
    kind: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier() or self.name != self.name.lower():
            raise ValueError(f"a condition name must be a snake_case identifier, found {self.name!r}")
        if not self.kind and self.type not in TYPES:
            names = ", ".join(t.__name__ for t in TYPES)
            raise TypeError(f"condition {self.name!r}: type must be one of {names}, found {self.type!r}")
        if not callable(self.value):
            raise TypeError(f"condition {self.name!r}: value must be callable(observation, memory)")

    @property
    def builtin(self) -> bool:
        """True for the keys cellbrain defines itself."""
        return bool(self.kind)

    def accept(self, value: Any) -> Any:
        """``value`` as the rules see it: of ``type`` (numpy scalars converted), ``None`` when
        unknown (``None``, or a float NaN, which no rule backend compares alike); a value of
        another type is a ``TypeError`` naming this condition and where its function is."""
        if value is None or self.kind:
            return value
        if self.type is bool:
            ok = isinstance(value, bool) or getattr(getattr(value, "dtype", None), "kind", "") == "b"
            converted: Any = bool(value) if ok else None
        elif self.type is str:
            ok, converted = isinstance(value, str), value
        else:
            wanted = numbers.Integral if self.type is int else numbers.Real
            ok = isinstance(value, wanted) and not isinstance(value, bool)
            converted = self.type(value) if ok else None
            if ok and self.type is float and math.isnan(converted):
                return None
        if not ok:
            where = defined_at(self.value)
            raise TypeError(
                f"condition {self.name!r}{f' ({where})' if where else ''}: value() must return a "
                f"{self.type.__name__} or None, found {described(value)}"
            )
        return converted


@dataclass(frozen=True)
class Range:
    """A ``float`` condition's ``{min: a, max: b}`` (``None``: no bound)."""

    min: float | None = None
    max: float | None = None

    def __contains__(self, x: object) -> bool:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            return False
        return (self.min is None or x >= self.min) and (self.max is None or x <= self.max)


RESERVED = {
    "stock": "policies receive the usable stock as candidates(stock=...)",
    "confidence": "policies receive the grasp confidence as candidates(confidence=...)",
}
"""Names a condition may not take: they are keyword arguments of ``Policy.candidates``."""


class ConditionRegistry:
    """Conditions by name, with where each came from."""

    def __init__(self) -> None:
        self._items: dict[str, Condition] = {}
        self.sources: dict[str, str] = {}

    def register(self, condition: Condition, source: str = "") -> Condition:
        """Add ``condition`` (a name is registered once, unless by the same source)."""
        if not isinstance(condition, Condition):
            raise TypeError(f"expected a cellbrain.Condition, found {type(condition).__name__}")
        if condition.name in RESERVED:
            raise ValueError(
                f"condition name {condition.name!r} is reserved ({RESERVED[condition.name]}); "
                "choose another name"
            )
        old = self.sources.get(condition.name)
        if old is not None and old != source:
            raise ValueError(f"condition {condition.name!r} is already registered (by {old})")
        self._items[condition.name] = condition
        self.sources[condition.name] = source or "python"
        return condition

    def unregister(self, name: str) -> None:
        """Remove a condition that is not built-in."""
        if name in self._items and not self._items[name].builtin:
            del self._items[name]
            del self.sources[name]

    def get(self, name: str) -> Condition:
        """The condition called ``name`` (``UnknownNameError`` with a suggestion if none)."""
        try:
            return self._items[name]
        except KeyError:
            raise UnknownNameError("condition", name, self._items) from None

    def names(self) -> list[str]:
        """Every key, built-ins first (in their documented order), then the others sorted."""
        builtin = [n for n, c in self._items.items() if c.builtin]
        return builtin + sorted(n for n, c in self._items.items() if not c.builtin)

    def extras(self) -> list[Condition]:
        """The conditions that are not built-in, by name."""
        return [self._items[n] for n in sorted(self._items) if not self._items[n].builtin]

    def __contains__(self, name: object) -> bool:
        return name in self._items

    def __iter__(self) -> Iterator[Condition]:
        return iter(self._items[n] for n in self.names())


CONDITIONS = ConditionRegistry()


def register_condition(condition: Condition, source: str = "") -> Condition:
    """Make ``condition`` a YAML ``when:`` key (see the module doc)."""
    return CONDITIONS.register(condition, source)


def _grasped(obs: Observation, memory: TaskMemory) -> str | None:
    return obs.grasped.object if obs.grasped and not obs.grasped.unsure else None  # unsure: no object


def _confidence(obs: Observation, memory: TaskMemory) -> float:
    return obs.grasped.confidence if obs.grasped and not obs.grasped.unsure else 0.0


for _c in (
    Condition("delivered", lambda o, m: tuple(m.delivered), tuple, "accepted stripes, in order", "colours"),
    Condition(
        "rejected",
        lambda o, m: tuple(sorted(set(m.rejected))),
        tuple,
        "colours refused since the last accepted stripe (a set)",
        "colour_set",
    ),
    Condition("grasped", _grasped, str, "object the operator holds", "name"),
    Condition("min_confidence", _confidence, float, "least confidence of 'grasped'", "at_least"),
    Condition("user_side", lambda o, m: o.user_side, str, "handover side the operator is at", "side"),
    Condition("holding", lambda o, m: o.in_hand, str, "colour of the block in the operator's hand", "colour"),
):
    CONDITIONS.register(_c, BUILTIN)


def _waited(obs: Observation, memory: TaskMemory) -> float | None:
    """Seconds the oldest pending request has waited (None when none is pending)."""
    pending = memory.pending()
    return round(memory.t - min(r.t for r in pending), 1) if pending else None


# A float key like a plugin's (matched by {min: a, max: b}), so that a rule can decline late requests.
CONDITIONS.register(
    Condition("waited", _waited, float, "seconds the oldest pending request has waited"), "cellbrain"
)
