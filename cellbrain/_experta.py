"""Import experta on Python >= 3.10, without it configuring logging.

experta 1.9.4 pins ``frozendict==1.2``, whose class subclasses ``collections.Mapping``
(removed in Python 3.10). The alias exists only while frozendict is first imported,
so experta's own pins stay satisfied and nothing else sees the alias.
"""

from __future__ import annotations

import collections
import collections.abc
import logging
import sys
from typing import Any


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

# experta calls logging.basicConfig() on import; a library must not configure the host's
# logging, so the root handlers it adds are taken away again (only if there were none).
_root = logging.getLogger()
_had_handlers = list(_root.handlers)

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
from experta.utils import freeze  # noqa: E402

for _handler in [h for h in _root.handlers if h not in _had_handlers]:
    _root.removeHandler(_handler)


def build_engine(rules: Any) -> Any:
    """An Experta engine whose rules are ``rules`` (a name -> rule mapping; rules cannot be
    added to a live engine, so a new rule set is a new engine class)."""
    cls = type("CellbrainEngine", (KnowledgeEngine,), dict(rules))
    return cls()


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
    "build_engine",
    "freeze",
]
