"""A custom cell: one overridden state and one extra Python rule, on top of the defaults.

- ``ReadyMachine`` overrides the ``idle`` state: with nothing to fetch, the arm waits above
  the middle of the stock instead of at its home pose, so the next pick starts closer.
- ``fetch_only_flag_that_fits`` is an Experta rule added to the engine: once the accepted
  stripes fit exactly one flag, fetch that flag's next stripe, whatever the policy says.

It runs the reactive policy (which never anticipates) with each change on its own and
prints how many explicit requests the operator needed and how long the flag took. The arm
here is the kinematic test double from ``cellbrain.testing``, so the script runs anywhere
in a fraction of a second; ``examples/flag_assembly.py`` runs the pybullet cell.
"""

from __future__ import annotations

from typing import Any

import cellbrain
from cellbrain._experta import MATCH, NOT, Rule
from cellbrain.arm import Pose
from cellbrain.assets import default_flags_path
from cellbrain.cell import Cell, ManualClock
from cellbrain.facts import Fetch, Request, Robot, Stock, Task, Tick
from cellbrain.statemachine import Move, StateMachine, TickInput
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace

FLAGS = cellbrain.load_flags(default_flags_path())


class ReadyMachine(StateMachine):
    """The default machine, except that an idle arm waits above the middle of the stock."""

    def ready_pose(self) -> Pose:
        xs = [s.pose.x for s in self.workspace.slots]
        ys = [s.pose.y for s in self.workspace.slots]
        return Pose(sum(xs) / len(xs), sum(ys) / len(ys), self.workspace.home.z)

    def idle(self, inp: TickInput) -> None:
        super().idle(inp)
        if self.state == "idle" and self.plan_done and not inp.arm.busy:
            ready = self.ready_pose()
            if self.commands and self.commands[-1].pose != ready:
                self.plan.append(Move(ready))
                self.cause = "waiting ready"


def _next_if_unique(delivered: tuple[str, ...]) -> str | None:
    fits = {
        f.stripes[len(delivered)]
        for f in FLAGS.flags.values()
        if len(f.stripes) > len(delivered) and f.stripes[: len(delivered)] == delivered
    }
    return fits.pop() if len(fits) == 1 and delivered else None


@Rule(Task(delivered=MATCH.delivered), Robot(state="idle"), NOT(Request()), NOT(Fetch()), Tick(), salience=5)
def fetch_only_flag_that_fits(engine: Any, delivered: tuple[str, ...]) -> None:
    color = _next_if_unique(delivered)
    stock = {f["color"]: f["count"] for f in engine.facts.values() if isinstance(f, Stock)}
    if color is not None and stock.get(color, 0) > 0:
        engine.declare(Fetch(color=color, why="only one flag fits"))


def build_flag(flag: str, extra_rule: bool, ready: bool) -> dict[str, Any]:
    """Build one flag with the reactive policy; return what happened."""
    ws = Workspace.grid(FLAGS)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, FLAGS.flag(flag))
    rules = {"fetch_only_flag_that_fits": fetch_only_flag_that_fits} if extra_rule else {}
    cell = Cell.build(
        flags=FLAGS,
        policy=cellbrain.make_policy("reactive"),
        arm=arm,
        perception=operator,
        clock=ManualClock(),
        workspace=ws,
        machine=ReadyMachine if ready else StateMachine,
        extra_rules=rules,
    )
    operator.machine = cell.machine
    cell.setup()
    ticks = 0
    while not operator.done and ticks < 3000:
        cell.run(1, 0.1, step=[arm])
        ticks += 1
    waits = sum(1 for c in cell.machine.commands if c.cause == "waiting ready")
    return {
        "flag": flag,
        "completed": operator.done,
        "built": operator.placed,
        "requests": cell.memory.explicit_requests,
        "seconds": round(ticks * 0.1, 1),
        "ready_moves": waits,
    }


def main() -> list[dict[str, Any]]:
    results = []
    for flag in ("Mongolia", "Guatemala", "Ivory Coast"):
        for extra, ready in ((False, False), (True, False), (False, True)):
            r = build_flag(flag, extra, ready) | {"extra_rule": extra, "ready": ready}
            results.append(r)
            print(
                f"{flag:<12} extra rule={extra!s:<5} ready={ready!s:<5} requests={r['requests']} "
                f"time={r['seconds']:5.1f}s built={'-'.join(r['built'])}"
            )
    return results


if __name__ == "__main__":
    main()
