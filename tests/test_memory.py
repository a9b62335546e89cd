"""The cell's books: which requests are still waiting for an answer."""

from __future__ import annotations

from cellbrain.events import Delivered, Started
from cellbrain.facts import Ask
from cellbrain.memory import TaskMemory


def ask(memory: TaskMemory, t: float, color: str) -> None:
    memory.t = t
    memory.apply(Ask(color=color))


def test_a_request_whose_block_is_on_its_way_is_answered_not_unanswered():
    memory = TaskMemory()
    ask(memory, 1.0, "red")
    memory.record(Started("red#1", "red", "requested"))
    ask(memory, 2.0, "white")
    assert [r.color for r in memory.pending()] == ["red", "white"]
    assert [r.color for r in memory.unanswered()] == ["white"]


def test_once_its_block_is_delivered_a_request_asked_again_is_unanswered():
    memory = TaskMemory()
    memory.t = 1.0
    memory.record(Started("red#1", "red", "anticipated"))
    memory.t = 5.0
    memory.record(Delivered("red#1", "red", "left"))
    ask(memory, 6.0, "red")
    assert [r.color for r in memory.unanswered()] == ["red"]
    memory.record(Started("red#2", "red", "requested"))
    assert memory.unanswered() == []
