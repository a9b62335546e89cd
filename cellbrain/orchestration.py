"""Built-in rules that turn requests, candidates and gestures into decisions.

They are ordinary Experta rules matching what states declare (``Robot(abortable=True)``),
never state names, so a machine with states of its own works with them. A cell can replace
one by defining a rule of the same name or add its own. Safety is not among them.
"""

from __future__ import annotations

from typing import Any

from ._experta import MATCH, NOT, TEST, P, Rule
from .facts import (
    Abort,
    Accept,
    Anticipate,
    Ask,
    Decline,
    Fetch,
    Hover,
    InHand,
    Proposal,
    Rejected,
    Request,
    Retarget,
    Robot,
    Safety,
    Stock,
    Task,
    Tick,
    Uncertain,
    UserSide,
)
from .flags import WRONG_BLOCK

_colour_request = P(lambda c: c != WRONG_BLOCK)
_in_stock = P(lambda n: n > 0)

# Safety is not a rule: the cell's SeparationMonitor stops the arm before the rules run.


@Rule(Hover(color=WRONG_BLOCK), Robot(abortable=True, fetching=MATCH.color), Tick(), salience=90)
def wrong_guess(engine: Any, color: str) -> None:
    engine.declare(Abort(reason="wrong_guess", color=color))


@Rule(
    Hover(color=MATCH.asked),
    Stock(color=MATCH.asked),
    Robot(abortable=True, fetching=MATCH.color),
    TEST(lambda asked, color: asked not in (color, WRONG_BLOCK)),
    Tick(),
    salience=85,
)
def request_other_while_busy(engine: Any, asked: str, color: str) -> None:
    engine.declare(Abort(reason="operator_requested", color=color))


@Rule(Hover(color=_colour_request & MATCH.color), Stock(color=MATCH.color), Tick(), salience=80)
def note_request(engine: Any, color: str) -> None:
    """A hover asks for its colour in every state; it waits as a request until it can be served.

    Only a colour the stock knows (a ``Stock`` fact, any count) is a request: a hover over
    anything else is perception's mistake, and must not abort a fetch or supersede a request."""
    engine.declare(Ask(color=color))


@Rule(
    Hover(color=_colour_request & MATCH.color),
    Robot(takes_requests=True),
    Stock(color=MATCH.color, count=_in_stock),
    NOT(Fetch()),
    NOT(Decline(color=MATCH.color)),
    Tick(),
    salience=61,
)
def fetch_asked(engine: Any, color: str) -> None:
    """A request the machine can take at once is fetched in the same tick."""
    engine.declare(Fetch(color=color, why="requested"))


@Rule(
    InHand(color=MATCH.color),
    Stock(color=MATCH.color),
    Task(delivered=()),
    Robot(takes_requests=True),
    Tick(),
    salience=70,
)
def adopt_held_block(engine: Any, color: str) -> None:
    engine.declare(Accept(color=color, why="operator picked it up"))


@Rule(
    Request(color=MATCH.color),
    Robot(takes_requests=True),
    Stock(color=MATCH.color, count=_in_stock),
    NOT(Fetch()),
    NOT(Decline(color=MATCH.color)),
    Tick(),
    salience=60,
)
def fetch_request(engine: Any, color: str) -> None:
    engine.declare(Fetch(color=color, why="requested"))


@Rule(
    Request(color=MATCH.color),
    NOT(Stock(color=MATCH.color, count=_in_stock)),
    NOT(Uncertain(color=MATCH.color)),
    NOT(Robot(fetching=MATCH.color)),
    NOT(Robot(holding=MATCH.color)),
    Tick(),
    salience=59,
)
def request_out_of_stock(engine: Any, color: str) -> None:
    """A request for a colour the stock surely lacks is declined (an unsure count waits)."""
    engine.declare(Decline(color=color, reason="no block of this colour left"))


@Rule(
    UserSide(side=MATCH.side),
    Robot(approaching=True, side=MATCH.target),
    TEST(lambda side, target: side != target),
    Tick(),
    salience=50,
)
def side_switch(engine: Any, side: str) -> None:
    engine.declare(Retarget(side=side))


@Rule(
    Proposal(color=MATCH.color, source=MATCH.source),
    Stock(color=MATCH.color, count=_in_stock),
    NOT(Uncertain(color=MATCH.color)),
    NOT(Rejected(color=MATCH.color)),
    Anticipate(),
    Robot(takes_requests=True),
    NOT(Request()),
    NOT(Hover()),
    NOT(Fetch()),
    NOT(Accept()),
    Safety(clear=True),
    Tick(),
    salience=10,
)
def fetch_candidate(engine: Any, color: str, source: str) -> None:
    """The best candidate is fetched unasked, unless perception is unsure of its stock (then ask)."""
    engine.declare(Fetch(color=color, why=f"anticipated by {source}"))


BUILTIN_RULES: dict[str, Rule] = {
    name: rule
    for name, rule in dict(globals()).items()
    if isinstance(rule, Rule) and not name.startswith("_")
}
"""The built-in orchestration rules by name."""
