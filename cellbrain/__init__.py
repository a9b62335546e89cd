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
    from .cell import Cell, Fault, ManualClock
    from .engine import Engine
    from .facts import Decision
    from .hand_tracking import Zone
    from .layout import load_workspace
    from .observations import HoverEvent, Observation, PerceptionSource
    from .safety import SafetyParams, SeparationMonitor
    from .statemachine import Grasp, Move, Release, StateMachine, TickInput, Wait
    from .states import state
    from .workspace import Workspace

__version__ = "0.1.0"

# Imported on first use, so `import cellbrain` and `cellbrain validate` stay fast.
_LAZY = {
    "Arm": "arm",
    "ArmStatus": "arm",
    "Cell": "cell",
    "Decision": "facts",
    "Engine": "engine",
    "Fault": "cell",
    "Grasp": "statemachine",
    "HoverEvent": "observations",
    "ManualClock": "cell",
    "Move": "statemachine",
    "Observation": "observations",
    "PerceptionSource": "observations",
    "Pose": "arm",
    "Release": "statemachine",
    "SafetyParams": "safety",
    "SeparationMonitor": "safety",
    "StateMachine": "statemachine",
    "TickInput": "statemachine",
    "Wait": "statemachine",
    "Workspace": "workspace",
    "Zone": "hand_tracking",
    "load_workspace": "layout",
    "state": "states",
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
    "Decision",
    "Engine",
    "Fault",
    "Flag",
    "FlagSet",
    "Grasp",
    "HoverEvent",
    "ManualClock",
    "Move",
    "Observation",
    "PerceptionSource",
    "PluginError",
    "Policy",
    "Pose",
    "Release",
    "RuleSet",
    "RuleSpec",
    "SafetyParams",
    "SeparationMonitor",
    "StateMachine",
    "TickInput",
    "UnknownNameError",
    "Wait",
    "Workspace",
    "Zone",
    "__version__",
    "default_path",
    "load_flags",
    "load_rules",
    "load_workspace",
    "make_policy",
    "register_condition",
    "register_policy",
    "state",
]
