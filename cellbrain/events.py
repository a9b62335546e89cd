"""What the state machine reports: its events, and the snapshot of itself the engine sees.

Both sides import this module: the machine emits the events and fills the snapshot, the
engine turns the snapshot into a ``Robot`` fact, and task memory records the events. It
imports nothing of theirs, so the data flows one way.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RobotSnapshot:
    """What the state machine reports to the engine each tick (its state and what it declares)."""

    state: str = "idle"
    fetching: str = ""
    holding: str = ""
    side: str = ""
    moving: bool = False
    abortable: bool = False
    takes_requests: bool = True
    approaching: bool = False


@dataclass(frozen=True)
class Started:
    """The machine took on a ``Fetch``: it goes for ``block``."""

    block: str
    color: str
    why: str


@dataclass(frozen=True)
class Aborted:
    """The machine carried out an ``Abort`` of the fetch of ``color``."""

    color: str
    reason: str


@dataclass(frozen=True)
class Delivered:
    """A block was put down on the handover table of ``side``."""

    block: str
    color: str
    side: str


@dataclass(frozen=True)
class Returned:
    """A refused block is back in its own stock slot."""

    block: str
    color: str


@dataclass(frozen=True)
class Failed:
    """A fetch could not be completed; ``block`` (if any) is out of use from now on."""

    reason: str
    color: str = ""
    block: str = ""


Event = Started | Aborted | Delivered | Returned | Failed
