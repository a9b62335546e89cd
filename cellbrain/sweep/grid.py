"""A sweep's grid: every combination of policies, operators, flag files, perceptions and seeds."""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field
from itertools import product
from pathlib import Path
from typing import Any

from ..counts import MEMORY_STORE
from ..errors import CellbrainError
from ..files import why_not_readable


def _digest(path: str | None) -> str:
    """The first 16 hex digits of a file's SHA-256 ("" for the packaged default)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16] if path else ""


@dataclass(frozen=True)
class Run:
    """One episode of a sweep: everything that decides its result."""

    policy: str
    operator: str
    flags: str  # a flag file, or "" for the packaged default
    perception: str
    seed: int
    episode: int = 0  # the episode index under the seed (as in ``simulate --seed S --episodes K``)
    physics: str = "physics"
    rules: str = ""  # a rule file, or "" for the default (packaged, or generated from ``flags``)
    max_time: float = 240.0
    noise: bool = False
    realism: str = ""
    plugins: tuple[str, ...] = ()
    faults: str = ""  # a --faults spec
    digests: tuple[str, ...] = field(default=(), compare=False)  # of flags, rules, plugin files, layout
    layout: str = ""  # a cell layout file, or "" for the packaged one

    def config(self) -> dict[str, Any]:
        """The run's configuration (file contents by digest, and the cellbrain version that runs
        it): what its key is made from."""
        from .. import __version__

        doc = asdict(self)
        if not self.layout:  # the packaged layout: the keys of runs stored before it was an option
            del doc["layout"]
        doc["plugins"] = list(self.plugins)
        doc["digests"] = list(self.digests)
        doc["cellbrain"] = __version__
        return doc

    @property
    def key(self) -> str:
        """A stable id of the configuration: the same run always has the same key."""
        text = json.dumps(self.config(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    @property
    def group(self) -> tuple[Any, ...]:
        """Everything but the seed and episode: runs of one group share a simulation in a worker."""
        doc = self.config()
        doc.pop("seed")
        doc.pop("episode")
        return tuple(sorted((k, json.dumps(v)) for k, v in doc.items()))


@dataclass(frozen=True)
class Grid:
    """The cross product of the axes, ``episodes`` episodes per seed; ``runs()`` lists it,
    grouped so that seeds and episodes vary fastest."""

    policies: Sequence[str] = ("rules",)
    operators: Sequence[str] = ("default",)
    flags: Sequence[str] = ("",)
    perceptions: Sequence[str] = ("oracle",)
    seeds: Sequence[int] = (0,)
    episodes: int = 1
    physics: str = "physics"
    rules: str = ""
    max_time: float = 240.0
    noise: bool = False
    realism: str = ""
    plugins: Sequence[str] = ()
    faults: str = ""
    layout: str = ""

    def runs(self) -> Iterator[Run]:
        plugins = tuple(self.plugins)
        common = (_digest(self.rules or None), *(_digest(p) if p.endswith(".py") else p for p in plugins))
        if self.layout:
            common += (_digest(self.layout),)
        digests = {f: (_digest(f or None), *common) for f in self.flags}
        for policy, operator, flags, perception, seed, episode in product(
            self.policies, self.operators, self.flags, self.perceptions, self.seeds, range(self.episodes)
        ):
            yield Run(
                policy=policy,
                operator=operator,
                flags=flags,
                perception=perception,
                seed=seed,
                episode=episode,
                physics=self.physics,
                rules=self.rules,
                max_time=self.max_time,
                noise=self.noise,
                realism=self.realism,
                plugins=plugins,
                faults=self.faults,
                digests=digests[flags],
                layout=self.layout,
            )

    def validate(self) -> None:
        """Load every file and check every name (all problems before anything runs)."""
        from ..assets import default_flags_path
        from ..flags import load_flags
        from ..layout import load_layout
        from ..plugins import activate, load_plugin
        from ..policies import POLICIES
        from ..rules import load_rules
        from ..sim import profile
        from ..sim.config import PERCEPTIONS, check_colours, with_plugin_palettes
        from ..sim.world import PHYSICS_MODES

        plugins = activate([load_plugin(p) for p in self.plugins])
        for name in self.policies:
            POLICIES.get(name)
        for name in self.operators:
            profile(name)
        known = (*PERCEPTIONS, *(k for p in plugins for k in p.perception))
        for name in self.perceptions:
            if name not in known:
                from ..errors import UnknownNameError

                raise UnknownNameError("perception", name, known)
        from ..sim.render import check_realism

        check_realism(self.realism, self.perceptions)
        from ..faults import parse_faults

        parse_faults(self.faults)
        if self.physics not in PHYSICS_MODES:
            raise CellbrainError(f"--physics must be one of {', '.join(PHYSICS_MODES)}, not {self.physics!r}")
        for path in self.flags:
            if path and not Path(path).is_file():
                raise CellbrainError(f"flag file {path} {why_not_readable(Path(path))}")
        if self.rules and not Path(self.rules).is_file():
            raise CellbrainError(f"rule file {self.rules} {why_not_readable(Path(self.rules))}")
        layout = with_plugin_palettes(load_layout(self.layout or None), plugins)
        for path in self.flags:
            flags = load_flags(path or default_flags_path())
            check_colours(flags, layout)  # a colour the cell cannot draw fails every run of it
            if self.rules:  # against each flag set it runs with (the packaged one too)
                load_rules(self.rules, flags=flags)


def sim_config(run: Run) -> Any:
    """The ``SimConfig`` of a run (loads its files; as ``cellbrain simulate`` would).

    Runs are independent of each other and of the order they run in: the learning policies
    count flags in a store of their own (in memory), so each run starts from the prior.
    """
    from ..assets import default_flags_path
    from ..faults import parse_faults
    from ..flags import load_flags
    from ..plugins import activate, load_plugin
    from ..sim import SimConfig, load_layout, profile
    from ..sim.config import simulation_rules

    plugins = activate([load_plugin(p) for p in run.plugins])
    flags = load_flags(run.flags or default_flags_path())
    rules = simulation_rules(flags, flags_file=run.flags, rules_file=run.rules, policy=run.policy)
    config = SimConfig(
        flags=flags,
        rules=rules,
        policy=run.policy,
        perception=run.perception,
        layout=load_layout(run.layout) if run.layout else None,
        operator=profile(run.operator),
        noise=run.noise,
        max_time=run.max_time,
        realism=run.realism or None,
        plugins=plugins,
        physics=run.physics,
        store=MEMORY_STORE,
        faults=parse_faults(run.faults) if run.faults else None,
    )
    if run.policy == "bayes":  # measured once per cell in a worker process
        from ..sim.cost_calibration import measured_costs

        config = dataclasses.replace(config, costs=measured_costs(config))
    return config
