"""Import experta on Python >= 3.10.

experta 1.9.4 pins ``frozendict==1.2``, whose class subclasses ``collections.Mapping``
(removed in Python 3.10). The alias exists only while frozendict is first imported,
so experta's own pins stay satisfied and nothing else sees the alias.
"""

from __future__ import annotations

import collections
import collections.abc
import sys


def _import_frozendict() -> None:
    if "frozendict" in sys.modules:
        return
    added = not hasattr(collections, "Mapping")
    if added:
        collections.Mapping = collections.abc.Mapping  # type: ignore[attr-defined]
    try:
        import frozendict  # noqa: F401
    finally:
        if added:
            del collections.Mapping  # type: ignore[attr-defined]


_import_frozendict()

from experta import (  # noqa: E402
    AND,
    AS,
    MATCH,
    NOT,
    OR,
    TEST,
    Fact,
    Field,
    KnowledgeEngine,
    L,
    Rule,
    W,
)
from experta.fact import InitialFact  # noqa: E402
from experta.fieldconstraint import P  # noqa: E402

__all__ = [
    "AND",
    "AS",
    "MATCH",
    "NOT",
    "OR",
    "TEST",
    "Fact",
    "Field",
    "InitialFact",
    "KnowledgeEngine",
    "L",
    "P",
    "Rule",
    "W",
]
