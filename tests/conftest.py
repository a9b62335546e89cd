from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

import cellbrain
from cellbrain.assets import default_flags_path, default_rules_path

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def flags() -> cellbrain.FlagSet:
    return cellbrain.load_flags(default_flags_path())


@pytest.fixture(scope="session")
def rules(flags: cellbrain.FlagSet) -> cellbrain.RuleSet:
    return cellbrain.load_rules(default_rules_path(), flags=flags)


@pytest.fixture
def write(tmp_path: Path) -> Callable[[str, str], Path]:
    """Write text to a file in tmp_path and return its path."""

    def _write(name: str, text: str) -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return _write


@pytest.fixture(autouse=True)
def _registries_as_they_were():
    """Plugins loaded by one test (the examples register policies) do not leak into the next."""
    from cellbrain.conditions import CONDITIONS
    from cellbrain.policies import POLICIES, POLICY_HELP, POLICY_SOURCES

    saved = (dict(POLICIES._items), dict(POLICY_HELP), dict(POLICY_SOURCES))
    saved_conditions = (dict(CONDITIONS._items), dict(CONDITIONS.sources))
    yield
    for live, before in zip((POLICIES._items, POLICY_HELP, POLICY_SOURCES), saved, strict=True):
        live.clear()
        live.update(before)
    for live, before in zip((CONDITIONS._items, CONDITIONS.sources), saved_conditions, strict=True):
        live.clear()
        live.update(before)
