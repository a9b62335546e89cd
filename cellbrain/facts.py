"""The fact vocabulary of the knowledge engine (Experta facts).

Perception and task-memory facts are synced from snapshots every tick (a fact that stops
being true is retracted); policy facts and decisions are derived during the tick and
retracted after it. Every rule that should re-evaluate each tick matches ``Tick``.
"""

from __future__ import annotations

from ._experta import Fact, Field

# --- clock -----------------------------------------------------------------------------


class Tick(Fact):
    """The current tick (re-declared every tick, so level-triggered rules fire again)."""

    n = Field(int, mandatory=True)
    t = Field(float, default=0.0)


class Situation(Fact):
    """Re-declared when the task situation changes (stripes, refusals, stock, grasp, side, hand).

    Anticipation rules match it instead of ``Tick``, so they re-evaluate only then.
    """

    n = Field(int, mandatory=True)


# --- perception ------------------------------------------------------------------------


class Stock(Fact):
    """Blocks of one colour left in the robot's stock."""

    color = Field(str, mandatory=True)
    count = Field(int, mandatory=True)


class Hover(Fact):
    """The operator hovered over a signal block (an event; ``seq`` keeps events apart)."""

    color = Field(str, mandatory=True)
    seq = Field(int, mandatory=True)


class UserSide(Fact):
    """Which handover table the operator stands at: ``left`` or ``right``."""

    side = Field(str, mandatory=True)


class Grasped(Fact):
    """The object the operator holds, as recognised from hand keypoints."""

    object = Field(str, mandatory=True)
    confidence = Field(float, mandatory=True)


class InHand(Fact):
    """A block (by colour) is in the operator's hand."""

    color = Field(str, mandatory=True)


class Safety(Fact):
    """Speed-and-separation monitoring: ``clear`` is False while the arm must not move."""

    clear = Field(bool, mandatory=True)
    reason = Field(str, default="")


# --- task memory -----------------------------------------------------------------------


class Task(Fact):
    """The flag in progress: accepted stripes in order, colours refused since the last one."""

    delivered = Field(tuple, mandatory=True)
    rejected = Field(tuple, mandatory=True)  # sorted


class Accepted(Fact):
    """One accepted stripe and its position in the flag."""

    color = Field(str, mandatory=True)
    position = Field(int, mandatory=True)


class Rejected(Fact):
    """A colour refused since the last accepted stripe."""

    color = Field(str, mandatory=True)


class Request(Fact):
    """A colour the operator asked for and has not yet been fetched."""

    color = Field(str, mandatory=True)


class Robot(Fact):
    """The state machine's state, the colour it is fetching, holds and the handover side."""

    state = Field(str, mandatory=True)
    fetching = Field(str, default="")
    holding = Field(str, default="")
    side = Field(str, default="")


class Anticipate(Fact):
    """Present when the active policy may propose the next stripe now."""


# --- policy ----------------------------------------------------------------------------


class Candidate(Fact):
    """The best eligible proposal for the next colour (one per tick at most)."""

    color = Field(str, mandatory=True)
    score = Field(float, mandatory=True)
    source = Field(str, mandatory=True)
    rank = Field(tuple, mandatory=True)


# --- decisions -------------------------------------------------------------------------


class Fetch(Fact):
    """Decision: fetch a block of ``color``; ``why`` says which rule or request asked."""

    color = Field(str, mandatory=True)
    why = Field(str, mandatory=True)


class Abort(Fact):
    """Decision: stop the current fetch of ``color`` and put the block back."""

    reason = Field(str, mandatory=True)
    color = Field(str, default="")


class Retarget(Fact):
    """Decision: the handover moves to ``side``."""

    side = Field(str, mandatory=True)


class Accept(Fact):
    """Decision: record ``color`` as the next accepted stripe (e.g. the operator took it)."""

    color = Field(str, mandatory=True)
    why = Field(str, mandatory=True)


class Ask(Fact):
    """Decision: remember the operator's request for ``color``."""

    color = Field(str, mandatory=True)


class Decline(Fact):
    """Decision: drop the request for ``color`` (e.g. no block of it is left)."""

    color = Field(str, mandatory=True)
    reason = Field(str, mandatory=True)


class Halt(Fact):
    """Decision: protective stop now."""

    reason = Field(str, mandatory=True)


class Resume(Fact):
    """Decision: the protective stop may end."""


DECISION_FACTS: tuple[type[Fact], ...] = (Halt, Resume, Abort, Retarget, Accept, Ask, Decline, Fetch)
