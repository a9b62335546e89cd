from __future__ import annotations

import threading

import pytest

from cellbrain.observations import Observation
from cellbrain.watchdog import LockedPerception, PerceptionWatchdog

HAND = (0.4, 0.6, 0.1)


class Gate:
    """A perception source that blocks in ``observe`` until the test opens the gate."""

    def __init__(self) -> None:
        self.open = threading.Event()
        self.open.set()
        self.calls = 0
        self.hand_t: float | None = None
        self.error: Exception | None = None

    def observe(self, t: float) -> Observation:
        self.calls += 1
        self.open.wait()
        if self.error is not None:
            raise self.error
        return Observation(t=t, stock={"red": 2}, hand=HAND, hand_t=self.hand_t)


def test_a_fresh_observation_passes_through():
    gate = Gate()
    dog = PerceptionWatchdog(gate, budget=5.0, timeout=0.5)
    obs = dog.observe(1.0)
    assert obs.hand == HAND and obs.stock == {"red": 2}
    assert dog.stale_ticks == 0


def test_a_hung_source_gives_the_hand_unknown_and_is_not_called_twice():
    gate = Gate()
    dog = PerceptionWatchdog(gate, budget=5.0, timeout=0.5)
    dog.observe(1.0)
    gate.open.clear()  # the camera driver hangs
    dog.budget = 0.01
    for t in (1.1, 1.2, 1.3):
        obs = dog.observe(t)
        assert obs.t == t and obs.hand is None and obs.hand_t is None
        assert obs.stock == {"red": 2} and obs.uncertain == ("red",)  # the last stock, not trusted
    assert gate.calls == 2  # the hung call is waited on, not started again
    assert (dog.stale_ticks, dog.late_calls) == (3, 1)
    dog.budget = 5.0
    gate.open.set()
    assert dog.observe(1.4).hand == HAND  # the hung call's result arrives (t of that call)


def test_a_hand_captured_too_long_ago_is_unknown():
    gate = Gate()
    gate.hand_t = 0.2
    dog = PerceptionWatchdog(gate, budget=5.0, timeout=0.5)
    assert dog.observe(0.6).hand == HAND
    assert dog.observe(0.8).hand is None  # 0.6 s old


def test_an_exception_in_the_source_reaches_the_tick():
    gate = Gate()
    gate.error = RuntimeError("camera unplugged")
    dog = PerceptionWatchdog(gate, budget=5.0, timeout=0.5)
    with pytest.raises(RuntimeError, match="camera unplugged"):
        dog.observe(0.0)


def test_the_loop_lock_is_released_only_while_waiting():
    lock = threading.Lock()
    seen: list[bool] = []

    class Source:
        def observe(self, t: float) -> Observation:
            seen.append(lock.locked())  # LockedPerception holds it: the loop does not
            return Observation(t=t)

    dog = PerceptionWatchdog(LockedPerception(Source(), lock), budget=5.0, timeout=0.5, lock=lock)
    with lock:  # the loop holds the world while it ticks
        dog.observe(0.0)
        assert lock.locked()
    assert seen == [True]


def test_budget_and_timeout_must_be_positive():
    with pytest.raises(ValueError, match="budget and timeout must be > 0 s, not 0 and 1"):
        PerceptionWatchdog(Gate(), budget=0, timeout=1)
