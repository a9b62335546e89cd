"""The ``clips`` backend: a cell's rules as CLIPS 6.4 rules, run by ``clipspy``.

Only rules cellbrain writes itself can run here: the built-in orchestration rules
(``cellbrain.orchestration``, written again below in CLIPS) and YAML rule files (compiled
from their ``RuleSpec`` data, never from text a user wrote: names and colours are quoted as
CLIPS strings). Python rules of a plugin need the ``experta`` backend.

The two backends decide the same, tick for tick (``tests/test_clips_network.py`` replays
recorded episodes through both). Where experta chooses between activations of equal
salience, it takes the one whose facts are the most recent (``DepthStrategy``: fact ids,
newest first, compared as lists). The rules for which that choice changes a decision (one
fetch among several asked-for colours) declare their options here, with the same key made of
CLIPS fact indices, and a chooser rule takes the greatest: facts are declared in the same
order in both backends, so the two orders agree.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection, Iterable
from typing import Any

from ._experta import Fact
from .conditions import Range
from .facts import (
    DECISION_FACTS,
    Accepted,
    Anticipate,
    Decision,
    Grasped,
    Hover,
    InHand,
    Intent,
    Proposal,
    Rejected,
    Request,
    Robot,
    Safety,
    Situation,
    Stock,
    Task,
    Tick,
    Uncertain,
    UserSide,
    Value,
)
from .flags import WRONG_BLOCK
from .rules import RuleSet, RuleSpec

VOCABULARY: tuple[type[Fact], ...] = (
    Tick,
    Situation,
    Stock,
    Hover,
    UserSide,
    Grasped,
    Uncertain,
    Intent,
    InHand,
    Value,
    Safety,
    Task,
    Accepted,
    Rejected,
    Request,
    Robot,
    Anticipate,
    Proposal,
    *DECISION_FACTS,
)
DECISIONS = {cls.__name__: cls for cls in DECISION_FACTS}
KEPT = frozenset({"Situation", "Proposal"})
MAX_YAML_RULES = 9000  # CLIPS saliences lie in -10000..10000; YAML rules take 1000..9999
BUILTIN_SCALE = 10  # built-in salience s is 10 s here, leaving room for the choosers between


# NUL ends a CLIPS string; a backspace eats what precedes it
UNQUOTABLE = {"\x00": "U+0000", "\x08": "U+0008"}


def quote(text: str) -> str:
    """``text`` as a CLIPS string literal; ``ValueError`` for a character CLIPS cannot hold."""
    for char, code in UNQUOTABLE.items():
        if char in text:
            raise ValueError(f"CLIPS strings cannot hold the character {code} (in {text!r})")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def literal(value: Any) -> str:
    """A Python value as a CLIPS constant (strings quoted, booleans as TRUE/FALSE)."""
    if isinstance(value, bool):
        return "TRUE" if value else "FALSE"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"a CLIPS rule cannot hold the number {value!r}")
        return repr(value)
    if isinstance(value, str):
        return quote(value)
    raise TypeError(f"a CLIPS rule cannot hold a {type(value).__name__}")


def encode(values: tuple[Any, ...]) -> str:
    """A tuple field's CLIPS value: its JSON text. (No multislots: CLIPS 6.4 keeps 32 bytes
    of every retracted fact with one and reports them, on stdout, when the environment goes.)"""
    return json.dumps(list(values))


def deftemplate(cls: type[Fact]) -> str:
    """The CLIPS template of a fact class (a ``tuple`` field holds ``encode``'s string)."""
    slots = []
    for name, field in cls.__fields__.items():
        default = "" if field.default is field.NODEFAULT else f" (default {literal(field.default)})"
        slots.append(f"(slot {name}{default})")
    return f"(deftemplate {cls.__name__} {' '.join(slots)})"


# experta's key of an activation (its fact ids, newest first), compared as lists
FUNCTIONS = """
(deffunction key-greater (?a1 ?a2 ?a3 ?a4 ?b1 ?b2 ?b3 ?b4)
  (if (<> ?a1 ?b1) then (return (> ?a1 ?b1)))
  (if (<> ?a2 ?b2) then (return (> ?a2 ?b2)))
  (if (<> ?a3 ?b3) then (return (> ?a3 ?b3)))
  (> ?a4 ?b4))
"""
W = quote(WRONG_BLOCK)
# the rest of fetch_asked / fetch_request after their first pattern (?e, the hover or request),
# and the rule choosing among their options
FETCH_OPTION = """ ?r <- (Robot (takes_requests TRUE))
  ?s <- (Stock (color ?color) (count ?n&:(> ?n 0)))
  (not (Fetch)) (not (Decline (color ?color))) ?k <- (Tick)
  => (bind ?key (sort < (fact-index ?e) (fact-index ?r) (fact-index ?s) (fact-index ?k)))
     (assert (FetchOption (level {level}) (color ?color)
       (k1 (nth$ 1 ?key)) (k2 (nth$ 2 ?key)) (k3 (nth$ 3 ?key)) (k4 (nth$ 4 ?key)))))
(defrule {chooser} (declare (salience {salience}))
  (FetchOption (level {level}) (color ?color) (k1 ?a1) (k2 ?a2) (k3 ?a3) (k4 ?a4))
  (not (FetchOption (level {level}) (k1 ?b1) (k2 ?b2) (k3 ?b3)
         (k4 ?b4&:(key-greater ?b1 ?b2 ?b3 ?b4 ?a1 ?a2 ?a3 ?a4))))
  (not (Fetch))
  => (assert (Fetch (color ?color) (why "requested"))))"""
BUILTIN_RULES: dict[str, str] = {
    "wrong_guess": f"""
(defrule wrong_guess (declare (salience 900))
  (Hover (color {W})) (Robot (abortable TRUE) (fetching ?color)) (Tick)
  => (assert (Abort (reason "wrong_guess") (color ?color))))""",
    "request_other_while_busy": f"""
(defrule request_other_while_busy (declare (salience 850))
  (Hover (color ?asked)) (Stock (color ?asked)) (Robot (abortable TRUE) (fetching ?color))
  (test (and (neq ?asked ?color) (neq ?asked {W}))) (Tick)
  => (assert (Abort (reason "operator_requested") (color ?color))))""",
    "note_request": f"""
(defrule note_request (declare (salience 800))
  (Hover (color ?color&~{W})) (Stock (color ?color)) (Tick)
  => (assert (Ask (color ?color))))""",
    # fetch_asked and fetch_request: every option is declared with experta's key, then the
    # greatest is fetched (see the module's doc)
    "fetch_asked": f"""
(defrule fetch_asked (declare (salience 610))
  ?e <- (Hover (color ?color&~{W}))"""
    + FETCH_OPTION.format(level=61, chooser="fetch_asked_choose", salience=605),
    "adopt_held_block": """
(defrule adopt_held_block (declare (salience 700))
  (InHand (color ?color)) (Stock (color ?color)) (Task (delivered "[]")) (Robot (takes_requests TRUE))
  (Tick)
  => (assert (Accept (color ?color) (why "operator picked it up"))))""",
    "fetch_request": """
(defrule fetch_request (declare (salience 600))
  ?e <- (Request (color ?color))"""
    + FETCH_OPTION.format(level=60, chooser="fetch_request_choose", salience=595),
    "request_out_of_stock": """
(defrule request_out_of_stock (declare (salience 590))
  (Request (color ?color))
  (not (Stock (color ?color) (count ?n&:(> ?n 0))))
  (not (Uncertain (color ?color)))
  (not (Robot (fetching ?color)))
  (not (Robot (holding ?color)))
  (Tick)
  => (assert (Decline (color ?color) (reason "no block of this colour left"))))""",
    "side_switch": """
(defrule side_switch (declare (salience 500))
  (UserSide (side ?side)) (Robot (approaching TRUE) (side ?target))
  (test (neq ?side ?target)) (Tick)
  => (assert (Retarget (side ?side))))""",
    "fetch_candidate": """
(defrule fetch_candidate (declare (salience 100))
  (Proposal (color ?color) (source ?source))
  (Stock (color ?color) (count ?n&:(> ?n 0)))
  (not (Uncertain (color ?color)))
  (not (Rejected (color ?color)))
  (Anticipate)
  (Robot (takes_requests TRUE))
  (not (Request)) (not (Hover)) (not (Fetch)) (not (Accept))
  (Safety (clear TRUE))
  (Tick)
  => (assert (Fetch (color ?color) (why (str-cat "anticipated by " ?source)))))""",
}
"""The built-in orchestration rules (``cellbrain.orchestration``) in CLIPS, by the same names."""


# --- YAML rules -----------------------------------------------------------------------


def _when(spec: RuleSpec) -> list[str]:
    """The CLIPS patterns of a rule's ``when`` (as ``rulebased._when_patterns`` for experta)."""
    when = spec.when
    out: list[str] = []
    task = []
    if when.delivered is not None:
        task.append(f"(delivered {quote(encode(when.delivered))})")
    if when.rejected is not None:
        task.append(f"(rejected {quote(encode(when.rejected))})")
    if task:
        out.append(f"(Task {' '.join(task)})")
    if when.grasped is not None:
        threshold = float(when.min_confidence or 0.0)
        least, name = literal(threshold), quote(when.grasped)
        out.append(f"(Grasped (object {name}) (confidence ?c&:(>= ?c {least})) (unsure FALSE))")
    if when.user_side is not None:
        out.append(f"(UserSide (side {quote(when.user_side)}))")
    if when.holding is not None:
        out.append(f"(InHand (color {quote(when.holding)}))")
    for i, (name, value) in enumerate(when.extra):
        v = f"?v{i}"
        if isinstance(value, Range):
            bounds = [f"(>= {v} {literal(float(value.min))})"] if value.min is not None else []
            bounds += [f"(<= {v} {literal(float(value.max))})"] if value.max is not None else []
            test = f"{v}&:(and (numberp {v}) {' '.join(bounds)})"
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            test = f"{v}&:(and (numberp {v}) (= {v} {literal(value)}))"
        else:
            test = literal(value)
        out.append(f"(Value (name {quote(name)}) (value {test}))")
    return out


def yaml_rule(spec: RuleSpec, index: int, salience: int) -> str:
    """One YAML rule as a CLIPS rule (see ``policies.rulebased.compile_rule``)."""
    patterns = _when(spec)
    head = f"(defrule yaml_rule_{index} (declare (salience {salience}))"
    if spec.decline:
        body = [*patterns, "(Request (color ?color))", "(Situation)"]
        action = f"(assert (Decline (color ?color) (reason {quote(spec.decline)})))"
    else:
        if not spec.holds_back:
            body = [*patterns, f"(Stock (color {quote(spec.fetch)}) (count ?n&:(> ?n 0)))"]
            body.append(f"(not (Rejected (color {quote(spec.fetch)})))")
        else:
            body = list(patterns)
        body += ["(not (Proposal))", "(Situation)"]
        action = (
            f"(assert (Proposal (color {quote(spec.fetch)}) (score {literal(float(spec.salience))})"
            f" (source {quote('rule:' + spec.name)}) (rank {quote(encode((-spec.salience, index)))})))"
        )
    return f"{head}\n  {' '.join(body)}\n  => {action})"


def yaml_rules(rules: RuleSet) -> list[str]:
    """A rule file's rules, their saliences in the order experta gives them (YAML salience,
    then file order), all above the built-in rules."""
    if len(rules) > MAX_YAML_RULES:
        raise ValueError(f"the clips backend runs at most {MAX_YAML_RULES} YAML rules, found {len(rules)}")
    order = sorted(range(len(rules.rules)), key=lambda i: (-rules.rules[i].salience, i))
    salience = {i: 9999 - rank for rank, i in enumerate(order)}
    return [yaml_rule(r, i, salience[i]) for i, r in enumerate(rules.rules)]


def program(rules: RuleSet | None, builtin: Iterable[str] = BUILTIN_RULES) -> list[str]:
    """The whole CLIPS program, construct by construct: templates, helper functions, built-in
    and YAML rules."""
    parts = [deftemplate(cls) for cls in VOCABULARY]
    parts.append(
        "(deftemplate FetchOption (slot level) (slot color) (slot k1) (slot k2) (slot k3) (slot k4))"
    )
    parts.append(FUNCTIONS)
    for name in builtin:  # a few hold two rules: build takes one construct at a time
        first, *more = BUILTIN_RULES[name].strip().split("\n(defrule ")
        parts += [first, *("(defrule " + c for c in more)]
    if rules is not None:
        parts += yaml_rules(rules)
    return parts


# --- the network -----------------------------------------------------------------------


def _clips_value(value: Any, symbol: Any) -> Any:
    if isinstance(value, bool):
        return symbol("TRUE" if value else "FALSE")
    if isinstance(value, (str, int, float)):
        return value
    if isinstance(value, tuple):
        return encode(value)
    if value is None:
        return symbol("nil")
    try:
        return float(value)  # numpy numbers and the like
    except (TypeError, ValueError):
        return repr(value)


def _python_value(value: Any) -> Any:
    if type(value).__name__ == "Symbol":
        return {"TRUE": True, "FALSE": False, "nil": None}.get(str(value), str(value))
    return value


class ClipsNetwork:
    """A CLIPS environment holding the built-in rules (``builtin``) and a YAML rule set."""

    backend = "clips"

    def __init__(self, rules: RuleSet | None = None, builtin: Iterable[str] = BUILTIN_RULES) -> None:
        import clips  # imported only when this backend is used

        self._held: dict[int, Any] = {}  # index -> clipspy fact, of the facts declared
        self._derived: list[Any] = []  # the Situation and the candidates derived from it

        self._symbol = clips.Symbol
        self._program = list(program(rules, builtin))
        self._build(built_before=False)

    def _build(self, *, built_before: bool) -> None:
        """A new CLIPS environment holding the program. ``built_before``: the same program was
        built once already, so it cannot fail: CLIPS's error router, a Python call for every
        character CLIPS reads, is switched off while it builds (11 ms -> 1.6 ms for the default
        rules)."""
        import clips

        env = self._env = clips.Environment()
        quiet = [r for r in env.routers() if r.name == "python-error-router"] if built_before else []
        for router in quiet:
            router.deactivate()
        try:
            for construct in self._program:  # build takes one construct at a time
                env.build(construct)
        finally:
            for router in quiet:
                router.activate()
        self._templates = {cls.__name__: self._env.find_template(cls.__name__) for cls in VOCABULARY}
        self._top = 0  # the greatest fact index handed out: a new fact's is greater

    def reset(self) -> None:
        """Empty working memory: a new environment with the same rules. (An environment
        emptied by CLIPS's own ``reset`` ran slower with every episode: the same 10 episodes at
        201 simulated s per wall s, then 66 after 160 episodes; rebuilt, they stay at 130-181.)"""
        self._held.clear()
        self._derived.clear()
        self._templates = {}
        self._build(built_before=True)

    def declare(self, cls: type[Fact], items: tuple[tuple[str, Any], ...]) -> object | None:
        """Add a fact; its handle, or ``None`` when an equal fact is already there."""
        symbol = self._symbol
        fact = self._templates[cls.__name__].assert_fact(**{k: _clips_value(v, symbol) for k, v in items})
        index = fact.index
        if index <= self._top:  # CLIPS hands back the equal fact already there
            return None
        self._top = index
        self._held[index] = fact
        return int(index)

    def retract(self, handle: object) -> None:
        """Take a declared fact away again."""
        self._held.pop(handle).retract()  # type: ignore[call-overload]

    def __del__(self) -> None:
        # Handles are fact indices: the fact objects die here, before their environment.
        self._held.clear()
        self._derived.clear()

    def new_situation(self, n: int, keep: Collection[object]) -> None:
        """Retract the last ``Situation`` and its derived candidates; declare ``Situation(n=n)``."""
        for fact in self._derived:  # the last Situation and the candidates derived from it
            fact.retract()
        situation = self._templates["Situation"].assert_fact(n=n)
        self._top = max(self._top, situation.index)
        self._derived = [situation]

    def fire(self, tick: Fact, keep: Collection[object]) -> tuple[list[Decision], list[str]]:
        """Declare ``tick`` and run; the decisions derived, and other derived classes' names."""
        self._templates["Tick"].assert_fact(n=tick["n"], t=float(tick["t"]))
        self._env.run()
        before = top = self._top
        decisions: list[Decision] = []
        facts = list(self._env.facts())
        try:
            for fact in facts:
                index = fact.index
                if index <= before:  # synced, or a situation's, declared before this tick
                    continue
                top = max(top, index)
                name = fact.template.name
                if name in KEPT:
                    self._derived.append(fact)
                    continue
                cls = DECISIONS.get(name)
                if cls is not None:
                    decisions.append(cls(**{k: _python_value(v) for k, v in dict(fact).items()}))
                fact.retract()
        finally:  # no fact object may outlive its environment (a traceback keeps frames)
            del facts
            fact = None
        self._top = top
        return decisions, []


__all__ = ["BUILTIN_RULES", "ClipsNetwork", "program", "yaml_rule"]
