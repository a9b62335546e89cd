"""Where things are in a cell: stock slots, handover places, and which block is where."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

from .arm import Pose
from .errors import CellRuntimeError
from .flags import FlagSet

SIDES = ("left", "right")


@dataclass(frozen=True)
class Slot:
    """A stock slot and the block that belongs in it."""

    block: str  # block id, e.g. "red#1"
    color: str
    pose: Pose  # grasp pose of the block in its slot


@dataclass(frozen=True)
class Workspace:
    """Geometry the state machine needs: stock slots, handover poses, approach height."""

    slots: tuple[Slot, ...]
    handover: Mapping[str, Pose]  # side -> put-down pose
    home: Pose
    approach: float = 0.08  # metres above a grasp or put-down pose

    @cached_property
    def colours(self) -> frozenset[str]:
        """The colours of the stock slots."""
        return frozenset(s.color for s in self.slots)

    def slot(self, block: str) -> Slot:
        """The stock slot of ``block``."""
        for s in self.slots:
            if s.block == block:
                return s
        raise CellRuntimeError(f"no stock slot for block {block!r}")

    @classmethod
    def grid(cls, flags: FlagSet) -> Workspace:
        """The thesis layout: two rows of stock slots behind the robot, a handover table per side."""
        slots: list[Slot] = []
        i = 0
        for color, count in flags.inventory.items():
            for k in range(count):
                x = -0.36 if i % 2 == 0 else -0.49
                y = 0.543 + 0.14 * (i // 2)
                slots.append(Slot(f"{color}#{k + 1}", color, Pose(x, y, 0.05)))
                i += 1
        handover = {"left": Pose(0.55, 0.45, 0.05), "right": Pose(0.55, -0.45, 0.05)}
        return cls(tuple(slots), handover, home=Pose(0.3, 0.0, 0.45))


@dataclass
class StockLedger:
    """Which blocks are in their stock slots (the robot's own bookkeeping)."""

    workspace: Workspace
    present: set[str] = field(default_factory=set)
    disabled: set[str] = field(default_factory=set)  # blocks a failed fetch took out of use

    def __post_init__(self) -> None:
        if not self.present:
            self.refill()

    def refill(self) -> None:
        """Every block back in its slot and in use."""
        self.present = {s.block for s in self.workspace.slots}
        self.disabled = set()

    def counts(self) -> dict[str, int]:
        """Usable blocks in their slots, per colour."""
        out: dict[str, int] = {}
        for s in self.workspace.slots:
            out.setdefault(s.color, 0)
            if s.block in self.present and s.block not in self.disabled:
                out[s.color] += 1
        return out

    def choose(self, color: str) -> Slot | None:
        """The first slot (in layout order) holding a usable block of ``color``."""
        for s in self.workspace.slots:
            if s.color == color and s.block in self.present and s.block not in self.disabled:
                return s
        return None

    def take(self, block: str) -> None:
        """``block`` left its slot."""
        self.present.discard(block)

    def put_back(self, block: str) -> None:
        """``block`` is back in its slot."""
        self.present.add(block)

    def disable(self, block: str) -> None:
        """Never choose ``block`` again (a fetch of it failed)."""
        self.disabled.add(block)
