"""Every public class, method and function of the library has a docstring."""

from __future__ import annotations

import importlib
import inspect

import pytest

MODULES = (
    "cellbrain",
    "cellbrain.arm",
    "cellbrain.cell",
    "cellbrain.conditions",
    "cellbrain.engine",
    "cellbrain.errors",
    "cellbrain.facts",
    "cellbrain.flags",
    "cellbrain.memory",
    "cellbrain.observations",
    "cellbrain.orchestration",
    "cellbrain.plugins",
    "cellbrain.policies",
    "cellbrain.policies.base",
    "cellbrain.policies.probability",
    "cellbrain.policies.rulebased",
    "cellbrain.policies.simple",
    "cellbrain.registry",
    "cellbrain.rules",
    "cellbrain.safety",
    "cellbrain.states",
    "cellbrain.statemachine",
    "cellbrain.testing",
    "cellbrain.workspace",
    "cellbrain.realtime",
    "cellbrain.reload",
    "cellbrain.runner",
    "cellbrain.watchdog",
    "cellbrain.live",
    "cellbrain.ur",
    "cellbrain.networks",
    "cellbrain.clips_network",
    "cellbrain.gym",
    "cellbrain.gym.agent",
    "cellbrain.gym.env",
    "cellbrain.gym.observation",
    "cellbrain.grasp.calibration",
    "cellbrain.grasp.inference",
    "cellbrain.grasp.stream",
    "cellbrain.grasp.temporal",
    "cellbrain.sim.config",
    "cellbrain.sim.episode",
    "cellbrain.sim.summary",
    "cellbrain.vision.camera",
    "cellbrain.vision.colour_model",
    "cellbrain.vision.description",
    "cellbrain.vision.frames",
    "cellbrain.vision.lab",
    "cellbrain.vision.perception",
    "cellbrain.vision.recording",
    "cellbrain.vision.sources",
)


def undocumented(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    missing = []
    for name, obj in vars(module).items():
        if name.startswith("_") or getattr(obj, "__module__", None) != module_name:
            continue
        if inspect.isfunction(obj) and not obj.__doc__:
            missing.append(name)
        if inspect.isclass(obj):
            if not obj.__doc__:
                missing.append(name)
            for attr, member in vars(obj).items():
                fn = member.fget if isinstance(member, property) else member
                if attr.startswith("_") or not (inspect.isfunction(fn) or isinstance(member, property)):
                    continue
                if not fn.__doc__ and not any(
                    getattr(b, attr, None).__doc__ for b in obj.__mro__[1:] if hasattr(b, attr)
                ):
                    missing.append(f"{name}.{attr}")
    return missing


@pytest.mark.parametrize("module", MODULES)
def test_public_names_have_docstrings(module):
    assert undocumented(module) == []
