"""cellbrain: a human-robot collaborative cell run from a rule engine."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .assets import default_path
from .conditions import Condition, register_condition
from .errors import CellbrainError, CellRuntimeError, ConfigError, PluginError, UnknownNameError
from .flags import Flag, FlagSet, load_flags
from .policies import Candidate, Policy, make_policy, register_policy
from .rules import RuleSet, RuleSpec, load_rules

if TYPE_CHECKING:
    from .arm import Arm, ArmStatus, Pose
    from .cell import Cell, ManualClock
    from .engine import Engine
    from .observations import Observation, PerceptionSource
    from .statemachine import StateMachine
    from .workspace import Workspace

__version__ = "0.1.0"

# Imported on first use, so `import cellbrain` and `cellbrain validate` stay fast.
_LAZY = {
    "Arm": "arm",
    "ArmStatus": "arm",
    "Cell": "cell",
    "Engine": "engine",
    "ManualClock": "cell",
    "Observation": "observations",
    "PerceptionSource": "observations",
    "Pose": "arm",
    "StateMachine": "statemachine",
    "Workspace": "workspace",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'cellbrain' has no attribute {name!r}")


__all__ = [
    "Arm",
    "ArmStatus",
    "Candidate",
    "Cell",
    "CellRuntimeError",
    "CellbrainError",
    "Condition",
    "ConfigError",
    "Engine",
    "Flag",
    "FlagSet",
    "ManualClock",
    "Observation",
    "PerceptionSource",
    "PluginError",
    "Policy",
    "Pose",
    "RuleSet",
    "RuleSpec",
    "StateMachine",
    "UnknownNameError",
    "Workspace",
    "__version__",
    "default_path",
    "load_flags",
    "load_rules",
    "make_policy",
    "register_condition",
    "register_policy",
]
