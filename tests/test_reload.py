from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

import cellbrain
from cellbrain.cell import Cell, ManualClock
from cellbrain.errors import CellRuntimeError
from cellbrain.plugins import load_plugin
from cellbrain.reload import Definition, FileWatcher, HotReload, swap_into
from cellbrain.rules import load_rules
from cellbrain.statemachine import StateMachine, TickInput, state
from cellbrain.testing import FakeArm, ScriptedOperator
from cellbrain.workspace import Workspace

# Peru is red, white, red: what the robot fetches after the first red is the rules' guess
AFTER_RED_GREEN = "rules:\n- name: after red, green\n  when: {delivered: [red]}\n  then: {fetch: green}\n"
AFTER_RED_WHITE = "rules:\n- name: after red, white\n  when: {delivered: [red]}\n  then: {fetch: white}\n"


def rules_cell(flags: Any, rules_path: Path, flag: str = "Peru") -> tuple[Cell, ScriptedOperator, FakeArm]:
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    operator = ScriptedOperator(arm, ws, flags.flag(flag))
    policy = cellbrain.make_policy("rules", flags=flags, rules=load_rules(rules_path, flags=flags))
    cell = Cell.build(
        flags=flags, policy=policy, arm=arm, perception=operator, clock=ManualClock(), workspace=ws
    )
    operator.machine = cell.machine
    cell.setup()
    return cell, operator, arm


class CellTarget:
    """The ``swap`` of ``LiveCell``, reduced to what these tests need."""

    def __init__(self, cell: Cell) -> None:
        self.cell = cell

    def swap(self, new: Definition) -> None:
        def build() -> object:
            return cellbrain.make_policy("rules", flags=new.flags, rules=new.rules)

        swap_into(self.cell, new, old_flags=new.flags, policy_name="rules", build_policy=build)


def reloader(cell: Cell, flags: Any, rules_path: Path, plugins: tuple[str, ...] = ()) -> HotReload:
    return HotReload(
        CellTarget(cell),
        current=Definition(flags, load_rules(rules_path, flags=flags)),
        load=lambda p: Definition(flags, load_rules(rules_path, flags=flags), tuple(p)),
        plugin_files=plugins,
    )


def first_fetch(cell: Cell, arm: FakeArm, ticks: int = 2000) -> str | None:
    """The colour of the first fetch the robot starts after the first delivery (its guess)."""
    fetching = None
    for _ in range(ticks):
        cell.run(1, 0.1, step=[arm])
        now = cell.machine.fetching
        if now is not None and now is not fetching and cell.memory.delivered:
            return now.color
        fetching = now
    return None


def test_a_valid_edit_changes_what_the_cell_fetches_next(flags, write):
    path = write("rules.yaml", AFTER_RED_WHITE)
    cell, _, arm = rules_cell(flags, path)
    cell.run(2, 0.1, step=[arm])
    facts_before = len(cell.engine.working_memory())
    path.write_text(AFTER_RED_GREEN, encoding="utf-8")
    reload = reloader(cell, flags, path)
    assert reload.apply([str(path)]) is True
    assert len(cell.engine.working_memory()) == facts_before  # working memory kept
    assert first_fetch(cell, arm) == "green"
    assert reload.stats.applied == 1 and reload.stats.rejected == 0


def test_without_the_edit_the_same_cell_fetches_white(flags, write):
    path = write("rules.yaml", AFTER_RED_WHITE)
    cell, _, arm = rules_cell(flags, path)
    assert first_fetch(cell, arm) == "white"


def test_an_invalid_edit_is_rejected_with_its_position_and_the_cell_goes_on(flags, write):
    path = write("rules.yaml", AFTER_RED_GREEN)
    cell, _, arm = rules_cell(flags, path)
    policy = cell.engine.policy
    reload = reloader(cell, flags, path)
    path.write_text("rules:\n- name: x\n  when: {delivered: []}\n  then: {fetch: purple}\n", encoding="utf-8")
    results: list[tuple[bool, str]] = []
    reload.on_result = lambda ok, message: results.append((ok, message))
    assert reload.apply([str(path)]) is False
    assert results == [
        (
            False,
            f"{path}:4:17: unknown colour 'purple'; known: dark_blue, green, light_blue, orange, red, white, yellow",
        )
    ]
    assert cell.engine.policy is policy
    assert first_fetch(cell, arm) == "green"  # the old rules still run
    assert reload.stats.rejected == 1 and reload.stats.last_error == results[0][1]


def test_a_yaml_syntax_error_is_rejected_as_one_line(flags, write):
    path = write("rules.yaml", AFTER_RED_GREEN)
    cell, _, _ = rules_cell(flags, path)
    reload = reloader(cell, flags, path)
    path.write_text("rules: [\n", encoding="utf-8")
    assert reload.apply([str(path)]) is False
    message = reload.stats.last_error or ""
    assert message.startswith(f"{path}:") and "\n" not in message


class WithInspecting(StateMachine):
    @state(initial=True, takes_requests=True, to=("picking_up", "inspecting"))
    def idle(self, inp: TickInput) -> None:
        super().idle(inp)

    @state(to=("idle",))
    def inspecting(self, inp: TickInput) -> None:
        self.enter("idle", "inspected")


def test_a_machine_without_the_current_state_is_refused_and_nothing_changes(flags, write):
    ws = Workspace.grid(flags)
    arm = FakeArm(ws)
    machine = WithInspecting(arm, ws)
    machine.state = "inspecting"
    with pytest.raises(CellRuntimeError) as err:
        StateMachine.adopt(machine)
    assert str(err.value) == (
        "the cell is in state 'inspecting', which StateMachine does not declare (states: "
        + ", ".join(sorted(StateMachine.states))
        + "); reload when the cell has left it"
    )


def test_adopt_carries_the_state_plan_and_ledger(flags):
    ws = Workspace.grid(flags)
    old = StateMachine(FakeArm(ws), ws)
    old.state, old.cause = "picking_up", "anticipating"
    new = WithInspecting.adopt(old)
    assert type(new) is WithInspecting
    assert (new.state, new.cause, new.ledger, new.arm) == ("picking_up", "anticipating", old.ledger, old.arm)


PLUGIN_OK = """
from cellbrain import Condition

conditions = [Condition("always", lambda obs, memory: 1.0, float, "a test condition")]
"""


def test_a_plugin_that_no_longer_imports_is_rejected_and_its_registrations_kept(flags, write):
    rules_path = write("rules.yaml", AFTER_RED_GREEN)
    plugin = write("plug.py", PLUGIN_OK)
    from cellbrain.conditions import CONDITIONS
    from cellbrain.plugins import activate

    first = load_plugin(str(plugin))
    activate([first])
    cell, _, _ = rules_cell(flags, rules_path)
    reload = HotReload(
        CellTarget(cell),
        current=Definition(flags, load_rules(rules_path, flags=flags), (first,)),
        load=lambda p: Definition(flags, load_rules(rules_path, flags=flags), tuple(p)),
        plugin_files=(str(plugin),),
    )
    plugin.write_text("import nothing_here_at_all\n", encoding="utf-8")
    assert reload.apply([str(plugin)]) is False
    assert (
        reload.stats.last_error == f"{plugin}:1: plugin imports 'nothing_here_at_all', which is not installed"
    )
    assert "always" in CONDITIONS.names()  # the old plugin's condition is still registered


def test_the_file_watcher_reports_a_changed_file_once(tmp_path):
    path = tmp_path / "rules.yaml"
    path.write_text(AFTER_RED_GREEN, encoding="utf-8")
    watcher = FileWatcher([path])
    watcher.notify(path)
    watcher.notify(path)
    assert watcher.changed() == [str(path.resolve())]
    assert watcher.changed() == []


def test_a_live_cell_refuses_another_inventory_as_the_rehearsal_does(flags, write):
    from cellbrain.flags import load_flags
    from cellbrain.live import LiveCell

    path = write("rules.yaml", AFTER_RED_GREEN)
    cell, _, _ = rules_cell(flags, path)
    live = LiveCell(cell, flags=flags, policy="rules")
    policy = cell.engine.policy
    text = Path(flags.source).read_text(encoding="utf-8").replace("red: 2", "red: 3", 1)
    changed = load_flags(write("flags.yaml", text))
    with pytest.raises(CellRuntimeError, match=r"flags.yaml: the inventory changed \(.*red 2.*-> .*red 3"):
        live.swap(Definition(changed, load_rules(path, flags=changed)))
    assert cell.engine.policy is policy and live.flags is flags


PLUGIN_POLICY = """
import cellbrain

class Fixed:
    name = "fixed"
    anticipates_first = True

    def candidates(self, *, delivered=(), rejected=(), stock=None, **context):
        return [cellbrain.Candidate("{color}", 1.0)]

def fixed(flags=None, rules=None, **context):
    "always the same colour"
    return Fixed()

policies = {{"fixed": fixed}}
"""


def test_a_reloaded_plugin_policy_is_the_new_one_while_another_activation_holds_the_old(flags, write):
    """`simulate --watch` said "reload applied" for an edited plugin policy and went on with the
    old one: the simulation held an activation of the file too, so the new version's policy was
    taken for one already registered."""
    from cellbrain.plugins import activate

    rules_path = write("rules.yaml", AFTER_RED_GREEN)
    plugin = write("fixed.py", PLUGIN_POLICY.format(color="white"))
    first = load_plugin(str(plugin))
    activate([first])  # the command's activation
    activate([first])  # and the simulation's
    cell, _, _ = rules_cell(flags, rules_path)
    reload = reloader(cell, flags, rules_path, plugins=(str(plugin),))
    reload.current = Definition(flags, load_rules(rules_path, flags=flags), (first,))
    plugin.write_text(PLUGIN_POLICY.format(color="green"), encoding="utf-8")
    assert reload.apply([str(plugin)]) is True
    (answer,) = cellbrain.make_policy("fixed", flags=flags).candidates()
    assert answer.color == "green"
    plugin.write_text("import nothing_here_at_all\n", encoding="utf-8")
    assert reload.apply([str(plugin)]) is False  # rejected: the version it runs stays registered
    (answer,) = cellbrain.make_policy("fixed", flags=flags).candidates()
    assert answer.color == "green"


def test_a_reload_that_drops_the_policy_in_use_is_rejected_and_the_old_one_kept(flags, write):
    """The old version's registration outlived the new version that no longer defines it, so a
    reload without the cell's policy was applied (and ran the policy the file no longer has)."""
    from cellbrain.plugins import activate
    from cellbrain.policies import POLICIES

    rules_path = write("rules.yaml", AFTER_RED_GREEN)
    plugin = write("fixed.py", PLUGIN_POLICY.format(color="white"))
    first = load_plugin(str(plugin))
    activate([first])
    activate([first])
    cell, _, _ = rules_cell(flags, rules_path)

    class FixedTarget(CellTarget):
        def swap(self, new: Definition) -> None:
            def build() -> object:
                return cellbrain.make_policy("fixed", flags=new.flags)

            swap_into(self.cell, new, old_flags=new.flags, policy_name="fixed", build_policy=build)

    reload = reloader(cell, flags, rules_path, plugins=(str(plugin),))
    reload.target = FixedTarget(cell)
    reload.current = Definition(flags, load_rules(rules_path, flags=flags), (first,))
    plugin.write_text("policies = {}\n", encoding="utf-8")
    assert reload.apply([str(plugin)]) is False
    assert reload.stats.last_error.startswith("unknown policy 'fixed'")
    (answer,) = cellbrain.make_policy("fixed", flags=flags).candidates()
    assert answer.color == "white" and "fixed" in POLICIES


MACHINE_THAT_FAILS = """
from cellbrain import StateMachine


class Broken(StateMachine):
    def __init__(self, *args, **kwargs):
        raise RuntimeError("no gripper configured")


machine = Broken
"""


def test_a_plugin_whose_code_fails_in_the_swap_is_rejected_and_the_cell_goes_on(flags, write):
    """Regression: `run --watch` ended in a traceback, the arm not brought to rest, when an
    edited plugin's machine raised in its constructor (only CellbrainError was caught)."""
    rules_path = write("rules.yaml", AFTER_RED_GREEN)
    plugin = write("plug.py", PLUGIN_OK)
    cell, _, _ = rules_cell(flags, rules_path)
    machine, engine = cell.machine, cell.engine.policy
    reload = reloader(cell, flags, rules_path, plugins=(str(plugin),))
    plugin.write_text(MACHINE_THAT_FAILS, encoding="utf-8")
    assert reload.apply([str(plugin)]) is False
    assert reload.stats.last_error == "machine Broken cannot take over: RuntimeError: no gripper configured"
    assert cell.machine is machine and cell.engine.policy is engine

    def factory_that_fails() -> object:
        raise KeyError("weights")

    with pytest.raises(CellRuntimeError) as err:
        swap_into(
            cell,
            Definition(flags, None),
            old_flags=flags,
            policy_name="mine",
            build_policy=factory_that_fails,
        )
    assert str(err.value) == "policy 'mine' cannot be built: KeyError: 'weights'"
    assert cell.machine is machine and cell.engine.policy is engine


def test_a_reload_that_fails_as_no_check_foresaw_is_a_rejection_not_a_crash(flags, write):
    rules_path = write("rules.yaml", AFTER_RED_GREEN)
    cell, _, _ = rules_cell(flags, rules_path)

    def load(plugins: Any) -> Definition:
        raise MemoryError("out of memory while reading the rules")

    reload = HotReload(
        CellTarget(cell), current=Definition(flags, load_rules(rules_path, flags=flags)), load=load
    )
    assert reload.apply([str(rules_path)]) is False
    assert reload.stats.last_error == "MemoryError: out of memory while reading the rules"
    assert reload.stats.rejected == 1
