"""The cell's books: which requests are still waiting for an answer."""

from __future__ import annotations

from cellbrain.events import Aborted, Delivered, Started
from cellbrain.facts import Ask
from cellbrain.memory import TaskMemory


def ask(memory: TaskMemory, t: float, color: str) -> None:
    memory.t = t
    memory.apply(Ask(color=color))


def test_a_request_whose_block_is_on_its_way_is_answered_not_unanswered():
    memory = TaskMemory()
    ask(memory, 1.0, "red")
    memory.record(Started("red#1", "red", "requested"))
    assert [r.color for r in memory.pending()] == ["red"] and memory.unanswered() == []


def test_a_request_passed_over_is_unanswered_one_made_during_the_fetch_waits_its_turn():
    memory = TaskMemory()
    ask(memory, 1.0, "white")
    memory.t = 2.0
    memory.record(Started("red#1", "red", "anticipated"))
    assert [r.color for r in memory.unanswered()] == ["white"]  # the robot fetched red instead
    ask(memory, 3.0, "green")  # asked while red is on its way: served after it (regression:
    assert [r.color for r in memory.pending()] == ["green"]  # it counted as unanswered when
    assert memory.unanswered() == []  # red's block ended the flag)


def test_once_its_block_is_delivered_a_request_asked_again_waits_until_passed_over():
    memory = TaskMemory()
    memory.t = 1.0
    memory.record(Started("red#1", "red", "anticipated"))
    memory.t = 5.0
    memory.record(Delivered("red#1", "red", "left"))
    ask(memory, 6.0, "red")
    assert memory.unanswered() == []  # nothing started since: its turn has not come
    memory.t = 7.0
    memory.record(Started("white#1", "white", "anticipated"))
    assert [r.color for r in memory.unanswered()] == ["red"]  # passed over for white
    memory.t = 8.0
    memory.record(Aborted("white", "operator_requested"))
    memory.record(Started("red#2", "red", "requested"))
    assert memory.unanswered() == []
