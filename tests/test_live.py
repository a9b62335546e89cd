"""The live cell (``cellbrain run --arm ur``'s driver) over a fake arm and a scripted operator."""

from __future__ import annotations

import cellbrain
from cellbrain.cell import Cell, ManualClock
from cellbrain.counts import FlagCounts, flag_set_id
from cellbrain.live import LiveCell
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace


def test_a_learning_policy_counts_the_flags_a_live_cell_completes(flags, tmp_path):
    """A live cell never told its policy that a flag was done: `run --arm ur --policy learned
    --store URL` neither learned nor stored anything (the rehearsal did)."""
    store = FlagCounts(f"sqlite:///{tmp_path / 'counts.db'}")
    store.setup()
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, flags.flag("Peru"))
    policy = cellbrain.make_policy("learned", flags=flags, store=store, operator_id="ana")
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=operator, clock=ManualClock(), workspace=ws
    )
    operator.machine = cell.machine
    live = LiveCell(cell, flags=flags, policy="learned")
    live.setup()
    for _ in range(2000):
        live.tick(0.1)
        arm.advance(0.1)
        cell.clock.advance(0.1)
        if live.flags_completed:
            break
    assert live.flags_completed == 1
    assert store.counts("ana", flag_set_id(flags)) == {"Peru": 1}
    assert policy.counts == {"Peru": 1}  # and the table the next flag is anticipated from
    store.close()


class _Camera(ScriptedOperator):
    """A perception source with a device to release."""

    closed = 0

    def close(self) -> None:
        self.closed += 1


def test_closing_a_live_cell_releases_its_perception_source_after_the_arm(flags):
    """Regression: `run --arm ur --perception camera` never released the camera (``close()`` of
    the source was never called); it is now, after the arm is disconnected."""
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    camera = _Camera(arm, ws, flags.flag("Peru"))
    cell = Cell.build(flags=flags, policy=None, arm=arm, perception=camera, clock=ManualClock(), workspace=ws)
    order: list[str] = []
    live = LiveCell(
        cell, flags=flags, policy="reactive", on_close=lambda: order.append(f"arm {camera.closed}")
    )
    live.setup()
    live.tick(0.1)
    live.close()
    assert order == ["arm 0"] and camera.closed == 1
