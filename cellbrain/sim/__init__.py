"""The simulated flag cell: pybullet UR10e, ruckig motion, a simulated operator, metrics.

Importing this package is cheap; pybullet and ruckig load when a simulation is set up.
"""

from __future__ import annotations

from ..layout import Layout, load_layout
from .config import SimConfig
from .episode import Simulation
from .operator import Profile, load_profiles, profile
from .summary import run, summarize

__all__ = [
    "Layout",
    "Profile",
    "SimConfig",
    "Simulation",
    "load_layout",
    "load_profiles",
    "profile",
    "run",
    "summarize",
]
