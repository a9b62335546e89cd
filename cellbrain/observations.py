"""Observations: what perception reports at one instant (validated, immutable)."""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Protocol, runtime_checkable

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, NonNegativeInt, ValidationError
from pydantic_core import PydanticCustomError

from .errors import shown

Side = Literal["left", "right"]


def _no_truth_value(expected: str, *, finite: bool = False) -> BeforeValidator:
    """Refuse a bool (Python's or numpy's) where ``expected`` is: pydantic would coerce it to 1,
    and a hand at ``(True, False, True)`` is a perception's bug, not a place. ``finite``: refuse
    NaN and infinities too (before any bound is compared with them)."""

    def check(value: Any) -> Any:
        if isinstance(value, bool) or getattr(getattr(value, "dtype", None), "kind", "") == "b":
            raise PydanticCustomError("bool_number", f"Input should be {expected}, not a truth value")
        if finite:
            try:
                number = float(value)
            except (TypeError, ValueError, OverflowError):
                return value  # pydantic says what it is instead
            if not math.isfinite(number):
                raise PydanticCustomError("finite_number", "Input should be a finite number")
        return value

    return BeforeValidator(check)


Number = Annotated[float, _no_truth_value("a number")]
Count = Annotated[NonNegativeInt, _no_truth_value("a whole number")]
Probability = Annotated[float, _no_truth_value("a probability", finite=True), Field(ge=0.0, le=1.0)]


class HoverEvent(BaseModel):
    """One hover gesture over a signal block; ``seq`` numbers gestures so equal ones stay apart."""

    model_config = ConfigDict(frozen=True)
    color: str
    seq: int = Field(ge=0)


class GraspedObject(BaseModel):
    """The object the operator holds and the classifier's confidence.

    ``unsure`` marks a hand that is seen but whose object the recogniser has not committed to
    (``object`` is then only its best guess): rules that name an object do not match it, so
    the cell asks rather than acting on a guess."""

    model_config = ConfigDict(frozen=True)
    object: str
    confidence: Probability
    unsure: bool = False


class Observation(BaseModel):
    """A perception snapshot at time ``t`` (seconds).

    ``hand`` is where perception sees the operator's hand (robot base frame, m), or ``None``
    when it does not, and ``hand_t`` the capture time of the frame it was seen in (default:
    ``t``); the separation monitor reads both, and a hand it cannot trust (non-finite,
    outside the cell, stale) counts as unseen. ``uncertain`` names the colours whose
    ``stock`` count perception is not sure of (a slot it has not seen clearly of late).
    ``extras`` carries named values of a plugin's own perception, read by its conditions.
    """

    model_config = ConfigDict(frozen=True)
    t: float = 0.0
    stock: dict[str, Count] = Field(default_factory=dict)
    uncertain: tuple[str, ...] = ()
    intent: str | None = None  # the signal block the hand is heading to (``cellbrain.intent``)
    intent_evidence: dict[str, Probability] = Field(default_factory=dict)  # P(goal | the reach so far)
    intent_progress: Probability | None = None  # fraction of the reach done toward the likeliest goal
    hovers: tuple[HoverEvent, ...] = ()
    user_side: Side | None = None
    grasped: GraspedObject | None = None
    in_hand: str | None = None
    hand: tuple[Number, Number, Number] | None = None
    hand_t: Number | None = None
    extras: dict[str, Any] = Field(default_factory=dict)


def checked(obs: object) -> Observation:
    """``obs`` as a valid ``Observation``: a perception source's result checked field by field
    (``model_copy(update=...)`` builds one without checking). ``TypeError`` naming what is
    wrong, in one line, otherwise (a cell then stops the arm and faults)."""
    if not isinstance(obs, Observation):
        raise TypeError(f"observe() returned {type(obs).__name__}, not an Observation")
    try:
        return type(obs).model_validate(obs.__dict__)
    except ValidationError as exc:
        wrong = "; ".join(
            f"{'.'.join(str(part) for part in e['loc'])}: {e['msg']} (found {shown(e.get('input'))})"
            for e in exc.errors()
        )
        raise TypeError(f"observe() returned an Observation with {wrong}") from None


@runtime_checkable
class PerceptionSource(Protocol):
    """Anything that can report an ``Observation`` at time ``t``."""

    def observe(self, t: float) -> Observation:
        """The observation at time ``t``."""
