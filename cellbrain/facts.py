"""The fact vocabulary of the knowledge engine (Experta facts).

Perception and task-memory facts are synced from snapshots every tick (a fact that stops
being true is retracted); policy facts and decisions are derived during the tick and
retracted after it.

What runs each tick: a rule that matches ``Tick`` is evaluated every tick. When nothing in
working memory changed since the previous tick, the engine returns that tick's decisions
instead of running the network again; it does so only when no rule reads ``Tick``'s values
(``n``, ``t``, or binds the fact), so that skipping cannot change a decision (see
``Engine.skips``). Anticipation rules match ``Situation`` and re-run only when it changes.

Experta matches a pattern by exact class: ``Fetch()`` does not match a subclass of
``Fetch``. Every fact derived during a tick that is an instance of ``Decision`` is handed to
the state machine (subclasses of the built-in decisions included).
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
    """The object the operator holds, as recognised from hand keypoints; ``unsure`` when the
    recogniser sees the hand but has not committed to an object (``object`` is its best guess)."""

    object = Field(str, mandatory=True)
    confidence = Field(float, mandatory=True)
    unsure = Field(bool, default=False)


class Uncertain(Fact):
    """Perception is not sure how many blocks of this colour the stock holds (a slot unseen of late)."""

    color = Field(str, mandatory=True)


class Intent(Fact):
    """The operator's hand is heading to this signal block (before any hover completes)."""

    color = Field(str, mandatory=True)


class InHand(Fact):
    """A block (by colour) is in the operator's hand."""

    color = Field(str, mandatory=True)


class Value(Fact):
    """The current value of a registered condition (``cellbrain.conditions``), by name."""

    name = Field(str, mandatory=True)
    value = Field(object, mandatory=True)


class Safety(Fact):
    """The separation monitor's verdict: ``clear`` is False while the arm must not move.

    Written by ``cellbrain.safety.SeparationMonitor`` before the rules run; no rule can
    change what the cell does about it.
    """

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
    """A colour the operator asked for that is not yet served, declined or superseded."""

    color = Field(str, mandatory=True)


class Robot(Fact):
    """The state machine's state and what that state declares it is.

    ``moving``: carrying out a fetch; ``abortable``: a refusal or another request stops it;
    ``takes_requests``: it may start a fetch now; ``approaching``: heading to the handover
    (a side change re-targets it). ``side`` is the handover side while approaching.
    """

    state = Field(str, mandatory=True)
    fetching = Field(str, default="")
    holding = Field(str, default="")
    side = Field(str, default="")
    moving = Field(bool, default=False)
    abortable = Field(bool, default=False)
    takes_requests = Field(bool, default=False)
    approaching = Field(bool, default=False)


class Anticipate(Fact):
    """Present when the active policy may propose the next stripe now."""


# --- policy ----------------------------------------------------------------------------


class Proposal(Fact):
    """The best eligible proposal for the next colour (one per tick at most)."""

    color = Field(str, mandatory=True)
    score = Field(float, mandatory=True)
    source = Field(str, mandatory=True)
    rank = Field(tuple, mandatory=True)


# --- decisions -------------------------------------------------------------------------


class Decision(Fact):
    """Base of every decision: derived by a rule, handed to the state machine, then retracted.

    Subclass it for a decision of your own; the machine's states receive it in
    ``TickInput.decisions`` (``inp.first(MyDecision)``).
    """


class Fetch(Decision):
    """Decision: fetch a block of ``color``; ``why`` says which rule or request asked."""

    color = Field(str, mandatory=True)
    why = Field(str, mandatory=True)


class Abort(Decision):
    """Decision: stop the current fetch of ``color`` and put the block back."""

    reason = Field(str, mandatory=True)
    color = Field(str, default="")


class Retarget(Decision):
    """Decision: the handover moves to ``side``."""

    side = Field(str, mandatory=True)


class Prepare(Decision):
    """Decision: while waiting, move to where the next block is likely to be fetched from.

    ``colors`` and ``weights``: the likely next colours and how likely each is (the pose that
    minimises the expected squared travel to them is their weighted mean); ``color`` is the
    likeliest; ``why`` who proposed it. The engine makes it from a policy's ``standby()``.
    """

    color = Field(str, mandatory=True)
    colors = Field(tuple, mandatory=True)
    weights = Field(tuple, mandatory=True)
    why = Field(str, mandatory=True)


class Accept(Decision):
    """Decision: record ``color`` as the next accepted stripe (e.g. the operator took it)."""

    color = Field(str, mandatory=True)
    why = Field(str, mandatory=True)


class Ask(Decision):
    """Decision: remember the operator's request for ``color``."""

    color = Field(str, mandatory=True)


class Decline(Decision):
    """Decision: drop the request for ``color`` (e.g. no block of it is left)."""

    color = Field(str, mandatory=True)
    reason = Field(str, mandatory=True)


class Halt(Decision):
    """Decision: hold the arm now (a rule's own stop; safety stops do not need one)."""

    reason = Field(str, mandatory=True)


class Resume(Decision):
    """Decision: a hold asked for by ``Halt`` may end (once the separation monitor agrees)."""


DECISION_FACTS: tuple[type[Decision], ...] = (
    Halt,
    Resume,
    Abort,
    Retarget,
    Accept,
    Ask,
    Decline,
    Fetch,
    Prepare,
)
"""The built-in decisions, in the order the machine receives them (others come last)."""


def decision_order(decision: Fact) -> int:
    """Sort key: a built-in decision's place (a subclass takes its base's), others after them."""
    for i, cls in enumerate(DECISION_FACTS):
        if isinstance(decision, cls):
            return i
    return len(DECISION_FACTS)
