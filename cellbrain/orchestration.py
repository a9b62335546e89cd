"""Built-in rules that turn requests, candidates, gestures and safety into decisions.

They are ordinary Experta rules; a cell can replace one by defining a rule of the same
name (``Engine(extra_rules=...)``) or add its own.
"""

from __future__ import annotations

from typing import Any

from ._experta import MATCH, NOT, TEST, P, Rule
from .facts import (
    Abort,
    Accept,
    Anticipate,
    Ask,
    Candidate,
    Decline,
    Fetch,
    Halt,
    Hover,
    InHand,
    Rejected,
    Request,
    Resume,
    Retarget,
    Robot,
    Safety,
    Stock,
    Task,
    Tick,
    UserSide,
)
from .flags import WRONG_BLOCK

MOVING_STATES = ("picking_up", "moving_closer", "putting_down", "stop_side_switch", "protective_stop")
_moving = P(lambda s: s in MOVING_STATES)
_colour_request = P(lambda c: c != WRONG_BLOCK)
_in_stock = P(lambda n: n > 0)


@Rule(
    Safety(clear=False, reason=MATCH.reason),
    Robot(state=P(lambda s: s != "protective_stop")),
    Tick(),
    salience=100,
)
def protective_stop(engine: Any, reason: str) -> None:
    engine.declare(Halt(reason=reason or "separation"))


@Rule(Robot(state="protective_stop"), NOT(Safety(clear=False)), Tick(), salience=99)
def resume_after_stop(engine: Any) -> None:
    engine.declare(Resume())


@Rule(Hover(color=WRONG_BLOCK), Robot(state=_moving, fetching=MATCH.color), Tick(), salience=90)
def wrong_guess(engine: Any, color: str) -> None:
    engine.declare(Abort(reason="wrong_guess", color=color))


@Rule(
    Hover(color=MATCH.asked),
    Robot(state=_moving, fetching=MATCH.color),
    TEST(lambda asked, color: asked not in (color, WRONG_BLOCK)),
    Tick(),
    salience=85,
)
def request_other_while_busy(engine: Any, asked: str, color: str) -> None:
    engine.declare(Abort(reason="operator_requested", color=color), Ask(color=asked))


@Rule(Hover(color=_colour_request & MATCH.color), Robot(state="idle"), Tick(), salience=80)
def note_request(engine: Any, color: str) -> None:
    engine.declare(Ask(color=color), Request(color=color))


@Rule(InHand(color=MATCH.color), Task(delivered=()), Robot(state="idle"), Tick(), salience=70)
def adopt_held_block(engine: Any, color: str) -> None:
    engine.declare(Accept(color=color, why="operator picked it up"))


@Rule(
    Request(color=MATCH.color),
    Robot(state="idle"),
    Stock(color=MATCH.color, count=_in_stock),
    NOT(Fetch()),
    Tick(),
    salience=60,
)
def fetch_request(engine: Any, color: str) -> None:
    engine.declare(Fetch(color=color, why="requested"))


@Rule(Request(color=MATCH.color), NOT(Stock(color=MATCH.color, count=_in_stock)), Tick(), salience=59)
def request_out_of_stock(engine: Any, color: str) -> None:
    engine.declare(Decline(color=color, reason="no block of this colour left"))


@Rule(
    UserSide(side=MATCH.side),
    Robot(state="moving_closer", side=MATCH.target),
    TEST(lambda side, target: side != target),
    Tick(),
    salience=50,
)
def side_switch(engine: Any, side: str) -> None:
    engine.declare(Retarget(side=side))


@Rule(
    Candidate(color=MATCH.color, source=MATCH.source),
    Stock(color=MATCH.color, count=_in_stock),
    NOT(Rejected(color=MATCH.color)),
    Anticipate(),
    Robot(state="idle"),
    NOT(Request()),
    NOT(Fetch()),
    NOT(Accept()),
    Tick(),
    salience=10,
)
def fetch_candidate(engine: Any, color: str, source: str) -> None:
    engine.declare(Fetch(color=color, why=f"anticipated by {source}"))


BUILTIN_RULES: dict[str, Rule] = {
    name: rule
    for name, rule in dict(globals()).items()
    if isinstance(rule, Rule) and not name.startswith("_")
}
"""The built-in orchestration rules by name."""
