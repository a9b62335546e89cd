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
