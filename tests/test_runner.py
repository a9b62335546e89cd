from __future__ import annotations

from typing import Any

from cellbrain.realtime import ShutdownSignals
from cellbrain.reload import Definition, HotReload
from cellbrain.runner import run_cell

from .test_realtime import FakeTime


class Driver:
    """A driver whose arm takes ``rest_after`` settle calls to stop; events on chosen ticks."""

    def __init__(self, clock: FakeTime, *, work: float = 0.01, rest_after: int = 3) -> None:
        self.clock = clock
        self.work = work
        self.rest_after = rest_after
        self.flags_completed = 0
        self.ticks = 0
        self.stop_calls = 0
        self.settles = 0
        self.elapsed: list[float] = []
        self.on: dict[int, Any] = {}
        self._fault: str | None = None

    def tick(self, elapsed: float) -> None:
        self.ticks += 1
        self.elapsed.append(round(elapsed, 9))
        self.clock.t += self.work
        action = self.on.get(self.ticks)
        if action is not None:
            action()

    def stop(self) -> None:
        self.stop_calls += 1

    def settle(self, elapsed: float) -> bool:
        self.settles += 1
        return self.settles >= self.rest_after

    def stops(self) -> int:
        return 2

    def fault(self) -> str | None:
        return self._fault

    def report(self) -> dict[str, Any]:
        return {"extra": 1}


def run(driver: Driver, clock: FakeTime, signals: ShutdownSignals, **kw: Any) -> Any:
    return run_cell(driver, signals=signals, clock=clock.now, wait=clock.wait, **kw)


def test_a_duration_runs_rate_times_duration_ticks_and_stops_the_arm():
    clock = FakeTime()
    driver = Driver(clock)
    result = run(driver, clock, ShutdownSignals(), rate=10, duration=2.0)
    doc = result.doc
    assert result.exit_code == 0
    assert (doc["ticks"], doc["overruns"], doc["exit_reason"]) == (20, 0, "duration")
    assert doc["wall_s"] == 2.0
    assert driver.elapsed[1:] == [0.1] * 19  # each tick is told the wall time since the last
    assert driver.stop_calls == 1 and doc["arm_at_rest"] is True
    assert (doc["stops"], doc["faults"], doc["extra"]) == (2, 0, 1)
    assert set(doc) >= {
        "ticks",
        "overruns",
        "tick_ms",
        "stops",
        "faults",
        "reloads",
        "flags_completed",
        "exit_reason",
    }
    assert doc["reloads"] == {"applied": 0, "rejected": 0}


def test_a_signal_ends_the_run_after_the_tick_with_a_controlled_stop_and_130():
    clock = FakeTime()
    driver = Driver(clock)
    signals = ShutdownSignals()
    driver.on[7] = lambda: signals.request("SIGINT")
    result = run(driver, clock, signals, rate=10, duration=None)
    assert result.exit_code == 130
    assert result.doc["ticks"] == 7 and result.doc["exit_reason"] == "SIGINT"
    assert driver.stop_calls == 1 and driver.settles == 3 and result.doc["arm_at_rest"] is True


def test_a_second_signal_while_stopping_stops_again_and_does_not_wait():
    clock = FakeTime()
    driver = Driver(clock, rest_after=1000)
    signals = ShutdownSignals()
    driver.on[3] = lambda: signals.request("SIGTERM")

    def settle(elapsed: float) -> bool:
        driver.settles += 1
        if driver.settles == 2:
            signals.request("SIGINT")
        return False

    driver.settle = settle  # type: ignore[method-assign]
    result = run(driver, clock, signals, rate=10, duration=None)
    assert result.exit_code == 143  # the first signal names the exit
    assert driver.stop_calls == 2 and driver.settles == 2
    assert result.doc["arm_at_rest"] is False


def test_an_arm_that_never_comes_to_rest_is_reported_after_the_settle_limit():
    clock = FakeTime()
    driver = Driver(clock, rest_after=10**6)
    result = run(driver, clock, ShutdownSignals(), rate=10, duration=0.5)
    assert result.doc["arm_at_rest"] is False
    assert 20 <= driver.settles <= 22  # 2 s of waiting at 10 Hz


def test_a_fault_ends_the_run_with_1():
    clock = FakeTime()
    driver = Driver(clock)
    driver.on[4] = lambda: setattr(driver, "_fault", "fault at t=0.4 s: arm: lost")
    result = run(driver, clock, ShutdownSignals(), rate=10, duration=10)
    assert result.exit_code == 1
    assert result.doc["exit_reason"] == "fault" and result.doc["faults"] == 1
    assert result.doc["fault"] == "fault at t=0.4 s: arm: lost" and result.doc["ticks"] == 4


class Target:
    def __init__(self) -> None:
        self.swapped: list[Definition] = []

    def swap(self, new: Definition) -> None:
        self.swapped.append(new)


class Watcher:
    def __init__(self, at: dict[int, list[str]], driver: Driver) -> None:
        self.at, self.driver = at, driver

    def changed(self) -> list[str]:
        return self.at.pop(self.driver.ticks, [])


def test_a_reload_runs_between_ticks_and_a_slow_one_counts_as_an_overrun(flags):
    clock = FakeTime()
    driver = Driver(clock)
    target = Target()

    def load(plugins: Any) -> Definition:
        clock.t += 0.3  # a reload slower than the period
        return Definition(flags, None)

    reload = HotReload(target, current=Definition(flags, None), load=load)
    reload.watcher = Watcher({5: ["/x/rules.yaml"]}, driver)  # type: ignore[assignment]
    result = run(driver, clock, ShutdownSignals(), rate=10, duration=1.0, reload=reload)
    assert len(target.swapped) == 1
    assert result.doc["reloads"]["applied"] == 1 and result.doc["overruns"] == 1
    assert result.doc["ticks"] == 10


def test_a_second_ctrl_c_breaks_a_stuck_tick_and_the_run_still_ends_with_its_summary():
    import os
    import signal

    clock = FakeTime()
    driver = Driver(clock)

    def stuck() -> None:  # a tick that does not come back by itself (a rule in a loop)
        os.kill(os.getpid(), signal.SIGINT)  # the first: a request the loop cannot read yet
        os.kill(os.getpid(), signal.SIGINT)  # the second: KeyboardInterrupt inside the tick
        raise AssertionError("the second Ctrl-C did not interrupt the tick")

    driver.on[3] = stuck
    with ShutdownSignals() as signals:
        result = run(driver, clock, signals, rate=10, duration=None)
    assert result.exit_code == 130 and result.doc["exit_reason"] == "SIGINT"
    assert result.doc["ticks"] == 2  # the stuck tick did not finish
    assert driver.stop_calls == 1 and result.doc["arm_at_rest"] is True


def test_a_duration_shorter_than_the_period_ends_on_time():
    """`--rate 0.1 --duration 0.5`: one tick, and the run ends at 0.5 s, not a period (10 s) later."""
    clock = FakeTime()
    driver = Driver(clock)
    result = run(driver, clock, ShutdownSignals(), rate=0.1, duration=0.5)
    assert (result.doc["ticks"], result.doc["exit_reason"], result.exit_code) == (1, "duration", 0)
    assert result.doc["wall_s"] == 0.5


def test_a_defect_that_escapes_the_loop_stops_the_arm_before_it_is_raised():
    """Regression: an exception out of a tick or a reload left the loop with the arm moving."""
    import pytest

    clock = FakeTime()
    driver = Driver(clock)

    def defect() -> None:
        raise RuntimeError("a bug in a driver")

    driver.on[4] = defect
    with pytest.raises(RuntimeError, match=r"^a bug in a driver$"):
        run(driver, clock, ShutdownSignals(), rate=10, duration=2.0)
    assert driver.ticks == 4 and driver.stop_calls == 1 and driver.settles == 3  # brought to rest
