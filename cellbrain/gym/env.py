"""``cellbrain/FlagAssembly-v0``: the kinematic flag cell as a Gymnasium environment.

One step is one decision point: the moment the cell's engine asks its policy what to fetch
(the situation changed: a stripe accepted, a colour refused, the stock, the operator's side
or hand). The agent answers with an action (wait, fetch colour k, or wait with the arm
prepared for colour k: above its slots); the cell then runs —
the real engine, state machine, kinematic UR10e and simulated operator, at 10 Hz of simulated
time — until it asks again or the flag is done. The reward is minus the simulated time that
passed, so an episode's return is minus its makespan, and a wrong fetch costs what it costs in
the cell (the abort, the way back and the request).

The cell runs in a worker thread that hands control back and forth with the caller (one side
waits while the other runs), so episodes are as deterministic as ``cellbrain simulate``: the
same ``reset(seed=)`` and actions give the same observations and rewards.
"""

from __future__ import annotations

import atexit
import queue
import threading
import weakref
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from ..flags import FlagSet, load_flags
from ..layout import Layout, load_layout
from ..policies.base import Candidate
from .observation import Encoding

_STOP = object()  # to the worker: end the episode now
_RUNNING: weakref.WeakSet[FlagAssemblyEnv] = weakref.WeakSet()  # environments with a worker


@atexit.register
def _close_running() -> None:
    """At exit, end the episodes still running: a worker left waiting for an action kept its
    cell alive through the interpreter's shutdown (the ruckig bindings then printed a
    20-line reference-leak report)."""
    for env in list(_RUNNING):
        env.close()


class _Seat:
    """The cell policy the agent sits in: each question goes to the caller of ``step``."""

    name = "gym"
    anticipates_first = True  # the first decision point is the flag's first tick

    def __init__(self, env: FlagAssemblyEnv) -> None:
        self.env = env
        self.stopped = False
        self.prepared: str | None = None  # the colour the last answer waits prepared for

    def candidates(
        self,
        *,
        delivered: Sequence[str] = (),
        rejected: Sequence[str] = (),
        stock: Any = None,
        **context: Any,
    ) -> list[Candidate]:
        if self.stopped:
            return []
        env = self.env
        obs = env.encoding.encode(delivered, rejected, stock, **context)
        env._to_caller.put(("decide", obs, env._sim.world.t))
        action = env._to_worker.get()
        if action is _STOP:
            self.stopped = True
            self.prepared = None
            return []
        self.prepared = env.encoding.prepared_for(action)
        color = env.encoding.color_of(action)
        return [Candidate(color, 1.0, f"gym action {action}")] if color else []

    def standby(self, **situation: Any) -> dict[str, float]:
        """Where the arm waits: the colour of the last answer's prepare action (the engine asks
        right after ``candidates``, in the same situation)."""
        return {self.prepared: 1.0} if self.prepared is not None else {}


class FlagAssemblyEnv(gymnasium.Env[dict[str, Any], np.int64]):
    """The flag cell, one decision point per step (see the module's doc).

    ``flags``: a flag file or ``FlagSet``, or several (one drawn per episode; the colours of
    all of them make the action space), default the packaged flags; ``operators``: operator
    profile names, one drawn per episode; ``max_time``: simulated seconds before
    the episode is truncated; ``engine``: the rules' backend; ``layout``: a cell layout file or
    ``Layout`` (default the packaged one; e.g. one whose palette draws the flags' colours). Every
    episode's flag, operator and randomness come from ``reset(seed=)``.
    """

    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium's own attribute

    def __init__(
        self,
        flags: str | Path | FlagSet | Sequence[str | Path | FlagSet] | None = None,
        operators: Sequence[str] = ("default",),
        max_time: float = 240.0,
        engine: str = "auto",
        layout: str | Path | Layout | None = None,
    ) -> None:
        from ..assets import default_flags_path
        from ..sim import profile

        given: list[Any] = (
            list(flags) if isinstance(flags, (list, tuple)) else [flags or default_flags_path()]
        )
        if not given:
            raise ValueError("expected at least one flag set")
        self.flag_sets: list[FlagSet] = [f if isinstance(f, FlagSet) else load_flags(f) for f in given]
        self.flags = self.flag_sets[0]  # the current episode's flag set
        self.profiles = [profile(name) for name in operators]
        if not self.profiles:
            raise ValueError("expected at least one operator profile")
        self.max_time = float(max_time)
        if not self.max_time > 0 or self.max_time == float("inf"):
            raise ValueError(f"max_time must be a number of seconds above 0, found {max_time!r}")
        self.engine = engine
        self.layout = load_layout(layout) if isinstance(layout, (str, Path)) else layout
        self.encodings = [Encoding.of(f, like=self.flag_sets) for f in self.flag_sets]
        self.encoding = self.encodings[0]  # all share one observation space
        self.action_space = self.encoding.action_space
        self.observation_space = self.encoding.observation_space
        self._sim: Any = None  # the current flag set's simulation
        self._sims: dict[int, Any] = {}
        self._worker: threading.Thread | None = None
        self._seat: _Seat | None = None
        self._to_caller: queue.Queue[tuple[Any, ...]] = queue.Queue()
        self._to_worker: queue.Queue[Any] = queue.Queue()
        self._t = 0.0
        self._episodes = 0
        self.last_metrics: dict[str, Any] | None = None  # the cell's metrics of the last episode

    # -- the cell --------------------------------------------------------------------------

    def _simulation(self, index: int) -> Any:
        if index not in self._sims:
            from ..sim import SimConfig, Simulation

            seat = self

            class _AgentSimulation(Simulation):
                def make_policy(self, flag: Any, config: Any = None) -> Any:
                    assert seat._seat is not None
                    return seat._seat

            config = SimConfig(
                flags=self.flag_sets[index],
                policy="reactive",
                physics="kinematic",
                engine=self.engine,
                max_time=self.max_time,
                layout=self.layout,
            )
            sim = _AgentSimulation(config)
            sim.setup()
            self._sims[index] = sim
        return self._sims[index]

    def _run(self, seed: int) -> None:
        sim = self._sim
        try:
            ep = sim.start(0, seed)
            while ep.failure is None and ep.finished_at is None and sim.world.t < self.max_time:
                sim.step(ep)
                if self._seat is not None and self._seat.stopped:
                    self._to_caller.put(("stopped",))
                    return
            self._to_caller.put(("done", sim.metrics(ep), sim.world.t))
        except BaseException as exc:  # handed to the caller, raised there
            self._to_caller.put(("error", exc))

    def _stop(self) -> None:
        worker = self._worker
        if worker is None:
            return
        if worker.is_alive():
            self._to_worker.put(_STOP)
            while worker.is_alive():
                try:
                    message = self._to_caller.get(timeout=1.0)
                except queue.Empty:
                    continue
                if message[0] == "decide":  # a question asked before the stop arrived
                    self._to_worker.put(_STOP)
                elif message[0] in ("done", "stopped", "error"):
                    break
            worker.join()
        self._worker = None
        self._to_caller = queue.Queue()
        self._to_worker = queue.Queue()

    def _next(self) -> tuple[dict[str, Any], float, bool, bool]:
        """Wait for the cell: (observation, reward, terminated, truncated)."""
        message = self._to_caller.get()
        kind = message[0]
        if kind == "error":
            self._worker = None
            raise message[1]
        if kind == "decide":
            _, obs, t = message
            reward, self._t = self._t - t, t
            return obs, reward, False, False
        _, metrics, t = message
        self.last_metrics = metrics
        end = metrics["makespan_s"] if metrics["completed"] else t
        reward, self._t = self._t - end, end
        assert self._worker is not None
        self._worker.join()
        self._worker = None
        truncated = not metrics["completed"] and t >= self.max_time
        final = self.encoding.encode(metrics.get("built", ()), (), dict(self.flags.inventory))
        return final, reward, not truncated, truncated

    # -- the Gymnasium API ---------------------------------------------------------------

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        if options:  # none are read: a silently ignored option would change no experiment
            raise ValueError(
                f"FlagAssemblyEnv.reset() takes no options, found {', '.join(map(repr, options))}; "
                "choose flags, operators and max_time when making the environment"
            )
        super().reset(seed=seed)
        self._stop()
        index = int(self.np_random.integers(len(self.flag_sets))) if len(self.flag_sets) > 1 else 0
        self.flags, self.encoding = self.flag_sets[index], self.encodings[index]
        sim = self._sim = self._simulation(index)
        sim.profile = self.profiles[int(self.np_random.integers(len(self.profiles)))]
        episode_seed = int(self.np_random.integers(2**31 - 1))
        self._seat = _Seat(self)
        self._t = 0.0
        self.last_metrics = None
        self._worker = threading.Thread(
            target=self._run, args=(episode_seed,), daemon=True, name="cellbrain-gym"
        )
        self._worker.start()
        _RUNNING.add(self)
        obs, _, done, truncated = self._next()
        if done or truncated:  # the flag was over before a first decision (it never is: see _Seat)
            raise RuntimeError("the episode ended before its first decision point")
        self._episodes += 1
        info = {"t": self._t, "seed": episode_seed, "operator": sim.profile.name, "flags": self.flags.source}
        return obs, info

    def step(self, action: Any) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        if self._worker is None:
            raise RuntimeError("call reset() before step(), and again after an episode ends")
        whole = isinstance(action, (int, np.integer)) or (
            isinstance(action, np.ndarray) and action.shape == () and np.issubdtype(action.dtype, np.integer)
        )
        if (
            isinstance(action, (bool, np.bool_))
            or not whole
            or not self.action_space.contains(np.int64(action))
        ):
            found = f"{action!r} ({type(action).__name__})"
            raise ValueError(
                f"expected an action in 0..{2 * len(self.encoding.colors)} (a whole number), found {found}"
            )
        self._to_worker.put(int(action))
        obs, reward, terminated, truncated = self._next()
        info: dict[str, Any] = {"t": self._t}
        if self.last_metrics is not None:
            info["metrics"] = self.last_metrics
        return obs, float(reward), terminated, truncated, info

    def close(self) -> None:
        _RUNNING.discard(self)
        self._stop()
        for sim in self._sims.values():
            sim.close()
        self._sims, self._sim = {}, None
        super().close()


__all__ = ["FlagAssemblyEnv"]
