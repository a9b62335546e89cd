"""Learning anticipation: the flag cell as a Gymnasium environment, and trained agents as
cellbrain policies.

Importing this package registers ``cellbrain/FlagAssembly-v0`` with Gymnasium (its
``entry_point`` is ``cellbrain.gym.env:FlagAssemblyEnv``)::

    import gymnasium
    import cellbrain.gym

    env = gymnasium.make("cellbrain/FlagAssembly-v0", operators=("default", "hasty"))
    obs, info = env.reset(seed=1)

A tabular agent (``TabularAgent``, trained by ``train_tabular``) is saved as JSON and runs
in any cell as ``--policy gym:FILE`` (``load_agent_policy``).
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .agent import AgentPolicy, TabularAgent, load_agent_policy, train_tabular
from .env import FlagAssemblyEnv
from .observation import Encoding, state_key

ENV_ID = "cellbrain/FlagAssembly-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="cellbrain.gym.env:FlagAssemblyEnv", disable_env_checker=False)

__all__ = [
    "ENV_ID",
    "AgentPolicy",
    "Encoding",
    "FlagAssemblyEnv",
    "TabularAgent",
    "load_agent_policy",
    "state_key",
    "train_tabular",
]
