"""Experta's rule language, importable on Python 3.11 (the public way to write rules).

Use these to write rules for a cell (see ``cellbrain.facts`` for the fact vocabulary)::

    from cellbrain.experta import MATCH, NOT, Rule
    from cellbrain.facts import Fetch, Request, Robot, Tick

    @Rule(Robot(takes_requests=True), NOT(Request()), Tick())
    def my_rule(engine): ...
"""

from __future__ import annotations

from ._experta import AND, AS, MATCH, NOT, OR, TEST, Fact, Field, KnowledgeEngine, L, P, Rule, W

__all__ = [
    "AND",
    "AS",
    "MATCH",
    "NOT",
    "OR",
    "TEST",
    "Fact",
    "Field",
    "KnowledgeEngine",
    "L",
    "P",
    "Rule",
    "W",
]
