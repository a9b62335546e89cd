"""``cellbrain run`` from outside: a process, its output and its exit status."""

from __future__ import annotations

import json
import queue
import signal
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cellbrain.cli import main

CELLBRAIN = [sys.executable, "-m", "cellbrain"]


class Process:
    """A cellbrain process whose stderr lines are read as they come."""

    def __init__(self, *args: str) -> None:
        self.proc = subprocess.Popen(
            [*CELLBRAIN, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.put(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float = 60.0) -> str:
        """The first stderr line containing ``text`` (fails after ``timeout`` s)."""
        while True:
            try:
                line = self.lines.get(timeout=timeout)
            except queue.Empty:
                self.proc.kill()
                pytest.fail(f"no stderr line with {text!r}; saw {self.seen}")
            self.seen.append(line)
            if text in line:
                return line

    def finish(self, timeout: float = 30.0) -> tuple[int, str]:
        out, _ = self.proc.communicate(timeout=timeout)
        return self.proc.returncode, out


def test_a_duration_runs_its_ticks_and_prints_the_summary():
    proc = subprocess.run(
        [
            *CELLBRAIN,
            "run",
            "--arm",
            "sim",
            "--physics",
            "kinematic",
            "--duration",
            "1",
            "--rate",
            "20",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["ticks"] == 20 and doc["exit_reason"] == "duration" and doc["faults"] == 0
    assert doc["rate_hz"] == 20 and doc["arm_at_rest"] is True
    assert set(doc["tick_ms"]) == {"median", "p99", "max"}
    assert doc["reloads"] == {"applied": 0, "rejected": 0}
    assert doc["tick_ms"]["max"] <= 1000 * doc["wall_s"]


def test_a_hung_perception_ends_with_the_run_and_leaves_no_leak_report():
    """Regression: the injected hang's thread held the simulated world through the interpreter's
    exit, and ruckig's bindings printed a 20-line reference-leak report after the summary."""
    proc = subprocess.run(
        [
            *CELLBRAIN,
            *("run", "--arm", "sim", "--physics", "kinematic", "--duration", "1.5"),
            *("--faults", "hang:perception@0.5", "--json"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["perception_stale_ticks"] >= 9 and doc["arm_at_rest"] is True
    assert "leaked" not in proc.stderr and "nanobind" not in proc.stderr, proc.stderr


def test_ctrl_c_while_the_arm_moves_stops_it_and_exits_130_with_the_summary():
    p = Process("--log-level", "info", "run", "--arm", "sim", "--json")
    p.wait_for("cellbrain.cell: started")  # the arm has begun a fetch
    p.proc.send_signal(signal.SIGINT)
    code, out = p.finish()
    assert code == 130
    doc = json.loads(out)
    assert doc["exit_reason"] == "SIGINT" and doc["arm_at_rest"] is True


def test_sigterm_exits_143():
    p = Process("run", "--arm", "sim", "--physics", "kinematic", "--json")
    p.wait_for("cellbrain: running until Ctrl-C")
    p.proc.send_signal(signal.SIGTERM)
    code, out = p.finish()
    assert code == 143 and json.loads(out)["exit_reason"] == "SIGTERM"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--arm", "ur"], "cellbrain: error: --arm ur needs --host H, the address of the robot's controller"),
        (["--host", "h"], "cellbrain: error: --host applies to --arm ur"),
        (
            ["--arm", "ur", "--host", "h", "--perception", "oracle"],
            "cellbrain: error: --perception oracle sees the simulated cell; with --arm ur give --perception "
            "none, camera (with --source) or a plugin's perception",
        ),
        (
            ["--arm", "ur", "--host", "h", "--perception", "camera"],
            "cellbrain: error: --perception camera with --arm ur needs --source opencv:N|realsense|VIDEO "
            "(and --camera FILE)",
        ),
        (
            ["--source", "opencv:0"],
            "cellbrain: error: --source applies to --arm ur --perception camera (the rehearsal renders its frames)",
        ),
        (
            ["--arm", "ur", "--host", "h", "--source", "opencv:0"],
            "cellbrain: error: --source applies to --arm ur --perception camera (give --perception camera too)",
        ),
        (
            ["--arm", "ur", "--host", "h", "--policy", "oracle"],
            "cellbrain: error: --policy oracle knows the flag being built: with --arm ur name it with "
            "--target FLAG (the flag the operator builds), or choose another policy",
        ),
        # the simulated cell's own options were ignored with a real robot
        (
            ["--arm", "ur", "--host", "h", "--operator", "hasty"],
            "cellbrain: error: --operator shapes the simulated cell (--arm sim); with --arm ur the robot, "
            "the person and the camera are real: drop it",
        ),
        (
            [
                "--arm",
                "ur",
                "--host",
                "h",
                "--faults",
                "noise:0.01",
                "--physics",
                "kinematic",
                "--target",
                "Peru",
            ],
            "cellbrain: error: --target, --faults, --physics shape the simulated cell (--arm sim); with "
            "--arm ur the robot, the person and the camera are real: drop them",
        ),
        # a camera file without --source was ignored: the rehearsal ran on the layout's cameras
        (
            ["--camera", "top.yaml"],
            "cellbrain: error: --camera describes the --source camera (--arm ur --perception camera "
            "--source ...); the rehearsal's cameras are the layout's (--layout FILE)",
        ),
        (["--rules", "nowhere.yaml", "--watch"], "cellbrain: error: --watch: nowhere.yaml: no such file"),
    ],
)
def test_bad_run_arguments_are_one_line_and_exit_2(argv, message, capsys):
    assert main(["run", *argv]) == 2
    assert capsys.readouterr().err.splitlines() == [message]


def test_a_rate_of_zero_is_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--rate", "0"])
    assert exit_.value.code == 2
    assert (
        "argument --rate: expected a rate in Hz above 0 and at most 1000, found 0" in capsys.readouterr().err
    )


@pytest.mark.slow
def test_editing_the_rules_during_run_watch(tmp_path: Path):
    """An invalid edit is rejected (the cell goes on), a valid one is applied and changes what
    the cell fetches next; both counted, no tick missed."""
    from cellbrain.assets import default_rules_path

    rules = tmp_path / "rules.yaml"
    rules.write_text(Path(default_rules_path()).read_text(encoding="utf-8"), encoding="utf-8")
    argv = ["run", "--arm", "sim", "--physics", "kinematic", "--rules", str(rules), "--watch", "--json"]
    p = Process("--log-level", "info", *argv)  # seed 0: the first flag is Mali (green, yellow, red)
    p.wait_for("cellbrain: running until Ctrl-C")
    rules.write_text(
        "rules:\n- name: x\n  when: {delivered: []}\n  then: {fetch: purple}\n", encoding="utf-8"
    )
    line = p.wait_for("cellbrain: reload")
    assert line.startswith(f"cellbrain: reload rejected: {rules}:4:17: unknown colour 'purple'")
    after_green = "rules:\n- name: after green, white\n  when: {delivered: [green]}\n  then: {fetch: white}\n"
    rules.write_text(after_green, encoding="utf-8")
    assert p.wait_for("cellbrain: reload").startswith("cellbrain: reload applied: rules.yaml in ")
    p.wait_for("cellbrain.cell: delivered")  # the requested green
    started = p.wait_for("cellbrain.cell: started")  # the next fetch: the new rules' guess
    assert "color='white'" in started and "after green, white" in started
    p.proc.send_signal(signal.SIGINT)
    code, out = p.finish()
    doc = json.loads(out)
    assert code == 130
    assert (doc["reloads"]["applied"], doc["reloads"]["rejected"]) == (1, 1)
    assert doc["overruns"] == 0
    assert [d["color"] for d in doc["decisions"] if d["kind"] == "fetch"] == ["green", "white"]


def test_slow_ticks_lengthen_the_monitors_lookahead_and_reaction_time():
    from cellbrain.cli.run import safety_for_rate
    from cellbrain.safety import SafetyParams

    default = SafetyParams()
    assert safety_for_rate(default, 10) is default  # 0.1 s ticks: as configured
    slow = safety_for_rate(default, 2)
    assert (slow.lookahead, slow.reaction_time) == (0.5, 0.5)
    assert slow.stopping_time == default.stopping_time


STUCK_RULE = """
import sys
import time

from cellbrain.experta import P, Rule
from cellbrain.facts import Tick


@Rule(Tick(t=P(lambda t: t > 1.0)))
def stuck(engine):
    print("stuck rule entered", file=sys.stderr, flush=True)
    while True:  # a rule that never returns
        time.sleep(0.01)


rules = {"stuck": stuck}
"""


def test_a_second_ctrl_c_interrupts_a_stuck_tick_and_the_summary_still_comes(tmp_path: Path):
    plugin = tmp_path / "stuck.py"
    plugin.write_text(STUCK_RULE, encoding="utf-8")
    p = Process("run", "--arm", "sim", "--physics", "kinematic", "--plugin", str(plugin), "--json")
    p.wait_for("stuck rule entered")
    p.proc.send_signal(signal.SIGINT)  # the loop is inside the tick: it cannot see this one
    p.wait_for("cellbrain: SIGINT: stopping the arm")  # taken (two at once would be one signal)
    p.proc.send_signal(signal.SIGINT)
    code, out = p.finish()
    doc = json.loads(out)
    assert code == 130 and doc["exit_reason"] == "SIGINT"
    assert doc["fault"].endswith("engine: interrupted") and doc["arm_at_rest"] is True


def test_the_rehearsal_cannot_tick_faster_than_its_physics(capsys):
    from cellbrain.cli.run import PHYSICS_RATE
    from cellbrain.sim.world import PHYSICS_HZ

    assert PHYSICS_RATE == PHYSICS_HZ
    assert main(["run", "--rate", "500"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "cellbrain: error: --rate 500: the rehearsal's physics runs at 240 Hz; give --rate 240 or less"
    ]
