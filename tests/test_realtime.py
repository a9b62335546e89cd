from __future__ import annotations

import os
import signal

import pytest

from cellbrain.realtime import Pacer, ShutdownSignals


class FakeTime:
    """A clock that moves only when the code under test waits or the test does work."""

    def __init__(self) -> None:
        self.t = 100.0
        self.waits: list[float] = []

    def now(self) -> float:
        return self.t

    def wait(self, seconds: float) -> None:
        self.waits.append(seconds)
        self.t += seconds


def run(pacer: Pacer, clock: FakeTime, work: list[float]) -> list[float]:
    """Tick once per entry of ``work`` (seconds each tick takes); the tick start times."""
    starts = []
    pacer.start()
    for w in work:
        starts.append(pacer.tick_started())
        clock.t += w
        pacer.tick_done()
        pacer.wait_next()
    return starts


def test_ticks_start_on_the_period_grid():
    clock = FakeTime()
    pacer = Pacer(10, clock=clock.now, wait=clock.wait)
    starts = run(pacer, clock, [0.01, 0.03, 0.02, 0.05])
    assert [round(s - 100.0, 9) for s in starts] == [0.0, 0.1, 0.2, 0.3]
    assert pacer.stats.overruns == 0
    assert [round(w, 9) for w in clock.waits] == [0.09, 0.07, 0.08, 0.05]


def test_an_overrun_is_counted_and_the_next_tick_starts_at_once_without_a_burst():
    clock = FakeTime()
    pacer = Pacer(10, clock=clock.now, wait=clock.wait)
    starts = run(pacer, clock, [0.01, 0.25, 0.01, 0.01])
    offsets = [round(s - 100.0, 9) for s in starts]
    # the second tick ran 0.25 s: the third starts when it ended (0.35), and the fourth one
    # period later (0.45) -- not at 0.4 or sooner to catch up
    assert offsets == [0.0, 0.1, 0.35, 0.45]
    assert pacer.stats.overruns == 1
    report = pacer.stats.report()
    assert report["ticks"] == 4 and report["overruns"] == 1
    assert report["tick_ms"]["max"] == pytest.approx(250.0)


def test_periods_and_jitter_are_reported_in_ms():
    clock = FakeTime()
    pacer = Pacer(20, clock=clock.now, wait=clock.wait)
    run(pacer, clock, [0.01] * 5)
    report = pacer.stats.report()
    assert report["period_ms"]["median"] == pytest.approx(50.0)
    assert report["jitter_ms"]["max"] == pytest.approx(0.0, abs=1e-6)


def test_a_rate_must_be_positive():
    with pytest.raises(ValueError, match="rate must be > 0 Hz, not 0"):
        Pacer(0)


def test_sigint_and_sigterm_become_a_stop_request_and_the_handlers_come_back():
    before = signal.getsignal(signal.SIGINT)
    with ShutdownSignals() as signals:
        os.kill(os.getpid(), signal.SIGINT)  # no KeyboardInterrupt inside the block
        assert signals.requested == "SIGINT"
        signals.acknowledge()  # the loop is stopping the arm
        os.kill(os.getpid(), signal.SIGTERM)
        assert signals.count == 2
        assert signals.exit_code == 130  # the first signal names the exit
    assert signal.getsignal(signal.SIGINT) is before


def test_a_second_signal_interrupts_only_a_tick_that_did_not_see_the_first():
    with ShutdownSignals() as signals:
        os.kill(os.getpid(), signal.SIGINT)
        os.kill(os.getpid(), signal.SIGINT)  # between ticks: the loop will see the request
        signals.in_tick = True
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
        assert signals.count == 3


def test_sigterm_alone_exits_143_and_wakes_a_wait():
    with ShutdownSignals() as signals:
        os.kill(os.getpid(), signal.SIGTERM)
        signals.wait(30.0)  # returns at once: the request was made
        assert signals.exit_code == 143


def test_after_acknowledge_a_wait_sleeps_again_until_the_next_request():
    import time

    with ShutdownSignals() as signals:
        signals.request("SIGINT")
        start = time.monotonic()
        signals.wait(30.0)  # woken at once
        assert time.monotonic() - start < 30.0
        signals.acknowledge()
        start = time.monotonic()
        signals.wait(0.05)  # the stop is under way: waits really wait now
        assert time.monotonic() - start >= 0.05
