"""The UR backend against a stand-in controller with ur_rtde's own method signatures."""

from __future__ import annotations

import gc
import inspect
import math
import os
import re
import subprocess
import sys
import time

import pytest
from hypothesis import given
from hypothesis import strategies as st

from cellbrain.arm import Pose
from cellbrain.cell import Cell
from cellbrain.engine import Engine
from cellbrain.observations import Observation
from cellbrain.policies import make_policy
from cellbrain.safety import SeparationMonitor
from cellbrain.sim.ur_standin import StandInControl, StandInController, StandInIO, StandInReceive
from cellbrain.statemachine import StateMachine
from cellbrain.testing import check_arm
from cellbrain.ur import RobotConnectionError, URArm, from_controller, to_controller

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
rtde_io = pytest.importorskip("rtde_io")

DEFAULT = re.compile(r"^(\w+): [^=]+?(?: = (.+))?$")


def rtde_signatures(cls: type, name: str) -> list[list[tuple[str, str | None]]]:
    """Each overload of a pybind11 method as (parameter, default) pairs, from its docstring."""
    doc = getattr(cls, name).__doc__ or ""
    out = []
    for line in doc.splitlines():
        m = re.match(rf"^(?:\d+\. )?{name}\(self: [\w.]+(?:, (.*))?\) -> ", line)
        if not m:
            continue
        params = []
        for part in re.split(r", (?=\w+: )", m.group(1)) if m.group(1) else []:
            pm = DEFAULT.match(part)
            assert pm, part
            params.append((pm.group(1), pm.group(2)))
        out.append(params)
    return out


def standin_signature(cls: type, name: str) -> list[tuple[str, str | None]]:
    sig = inspect.signature(getattr(cls, name))
    return [
        (p.name, None if p.default is inspect.Parameter.empty else repr(p.default).replace("'", ""))
        for p in list(sig.parameters.values())[1:]
    ]


STANDINS = [
    (StandInControl, rtde_control.RTDEControlInterface),
    (StandInReceive, rtde_receive.RTDEReceiveInterface),
    (StandInIO, rtde_io.RTDEIOInterface),
]


@pytest.mark.parametrize(("standin", "real"), STANDINS, ids=lambda c: c.__name__)
def test_every_standin_method_has_the_installed_ur_rtde_signature(standin, real):
    names = [n for n in dir(standin) if not n.startswith("_")]
    assert names, standin
    for name in names:
        overloads = rtde_signatures(real, name)
        assert overloads, f"ur_rtde's {real.__name__} has no method {name}"
        mine = standin_signature(standin, name)
        assert mine in overloads, f"{standin.__name__}.{name}{mine} is not one of {overloads}"


def test_urarm_calls_only_what_the_standin_provides(world, arm):
    controller = StandInController(world, arm)
    ur = URArm("standin", connect=controller.connect, clock=lambda: world.t, check_host=False)
    ur.setup()
    check_arm(ur, controller.advance)
    provided = {n for cls, _ in STANDINS for n in dir(cls) if not n.startswith("_")}
    assert set(controller.calls) <= provided
    assert {"moveJ_IK", "stopJ", "setSpeedSlider", "kickWatchdog", "getActualTCPPose"} <= set(
        controller.calls
    )


def test_a_speed_limit_that_is_not_a_number_stops_the_slider(world, arm):
    """Regression: ``min(1.0, nan)`` is 1.0, so a NaN limit set the slider to full speed."""
    controller = StandInController(world, arm)
    ur = URArm("standin", connect=controller.connect, clock=lambda: world.t, check_host=False)
    ur.setup()
    ur.limit_speed(0.25)
    assert controller.slider == 0.25
    ur.limit_speed(float("nan"))
    assert controller.slider == 0.0
    ur.limit_speed(None)
    assert controller.slider == 1.0


def test_a_tool_still_braking_is_busy_whatever_the_async_progress_says(world, arm, monkeypatch):
    """The machine plans its next move only from rest; a controller whose ``stopJ`` is no
    async operation (progress -1 at once) must not report a braking tool as at rest."""
    controller = StandInController(world, arm)
    ur = URArm("standin", connect=controller.connect, clock=lambda: world.t, check_host=False)
    ur.setup()
    ur.move(Pose(0.3, 0.6, 0.4))
    for _ in range(30):
        controller.advance(0.01)
    ur.stop("controlled")
    monkeypatch.setattr(StandInControl, "getAsyncOperationProgress", lambda self: -1)
    controller.advance(0.01)
    assert ur.status().tool_speed > 0.05 and ur.status().busy
    while ur.status().tool_speed > 0.005:
        controller.advance(0.01)
    assert not ur.status().busy


@given(
    x=st.floats(-1.2, 1.2),
    y=st.floats(-1.2, 1.2),
    z=st.floats(0, 1),
    yaw=st.floats(-3.1, 3.1),
    base=st.sampled_from([0.0, math.pi, math.pi / 2]),
)
def test_poses_survive_the_trip_through_the_controller_frame(x, y, z, yaw, base):
    back = from_controller(to_controller(Pose(x, y, z, yaw), base), base)
    assert back.distance(Pose(x, y, z)) < 1e-9
    assert abs(math.remainder(back.yaw - yaw, math.tau)) < 1e-9


def test_the_controller_frame_is_turned_half_a_turn_by_default():
    vec = to_controller(Pose(0.3, 0.5, 0.2, 0.0), math.pi)
    assert vec[:3] == pytest.approx([-0.3, -0.5, 0.2])


def live_cell(world, arm, flags, controller):
    ur = URArm("standin", connect=controller.connect, clock=lambda: world.t, check_host=False)
    ur.setup()

    class Clock:
        def now(self) -> float:
            return world.t

    class Sees:
        def observe(self, t: float) -> Observation:
            return Observation(t=t, hand=(0.9, 1.6, 0.1), hovers=())

    cell = Cell(
        engine=Engine(make_policy("reactive", flags=flags)),
        machine=StateMachine(ur, world.workspace),
        perception=Sees(),
        clock=Clock(),
        monitor=SeparationMonitor(),
    )
    cell.setup()
    return cell, ur


def test_a_dropped_connection_faults_the_cell(world, arm, flags):
    controller = StandInController(world, arm)
    cell, ur = live_cell(world, arm, flags, controller)
    cell.tick()
    ur.move(Pose(0.1, 0.4, 0.4))
    controller.advance(0.1)
    controller.drop()
    cell.tick()
    assert cell.fault is not None
    assert cell.fault.message.startswith(
        "fault at t=0.1 s: arm: RobotConnectionError: the connection to the UR controller at standin dropped"
    )
    assert cell.machine.state == "fault"


def test_a_controller_that_stops_answering_faults_the_cell_and_is_stopped(world, arm, flags):
    controller = StandInController(world, arm)
    cell, ur = live_cell(world, arm, flags, controller)
    ur.move(Pose(0.1, 0.4, 0.6))
    controller.advance(0.1)
    cell.tick()
    controller.freeze()
    for _ in range(10):
        controller.advance(0.1)
        cell.tick()
    assert cell.fault is not None and "stopped answering: no new data for 0.6 s" in cell.fault.message
    assert controller.calls.count("stopJ") >= 1  # the stop still reached the controller
    for _ in range(30):
        controller.advance(0.1)
    assert arm.plan is None  # at rest


def test_the_controller_watchdog_stops_a_robot_whose_cell_went_silent(world, arm):
    controller = StandInController(world, arm)
    ur = URArm(
        "standin", connect=controller.connect, clock=lambda: world.t, check_host=False, watchdog_hz=2.0
    )
    ur.setup()
    ur.move(Pose(0.1, 0.4, 0.6))
    ur.status()
    for _ in range(6):  # nobody calls status(): no kicks for 0.6 s
        controller.advance(0.1)
    assert controller.watchdog_tripped
    assert not controller.connect("x")[0].moveJ_IK(to_controller(Pose(0.1, 0.4, 0.5), math.pi))


def test_status_before_setup_is_a_connection_error():
    with pytest.raises(RobotConnectionError, match=r"URArm\('h'\) is not connected: call setup\(\) first"):
        URArm("h").status()


def test_run_against_an_unreachable_robot_is_one_line_and_exit_2_in_under_10_s():
    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "cellbrain", "run", "--arm", "ur", "--host", "127.0.0.1", "--duration", "1"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert time.monotonic() - start < 10
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "cellbrain: error: cannot reach the UR controller at 127.0.0.1:30004 (Connection refused); "
        "check that the robot is on, in remote control, and that --host is its address"
    ]


# -- ur_rtde's own clients (control, receive, I/O), on the wire, against the controller stand-in --

# A loopback address of its own (127.0.0.1:30004 stays closed), one per pytest-xdist worker: the
# RTDE ports are fixed, so two workers' stand-ins on one address would refuse each other.
WIRE_HOST = f"127.0.0.{7 + int(os.environ.get('PYTEST_XDIST_WORKER', 'gw0').removeprefix('gw') or 0)}"


def wait_until(condition, what: str, limit: float = 10.0) -> None:
    """Wait for the RTDE stream to carry a change (a condition, not a duration)."""
    deadline = time.monotonic() + limit
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"the RTDE stand-in did not deliver {what} within {limit:g} s")
        time.sleep(0.002)


@pytest.fixture
def wired(world, arm):
    from cellbrain.sim.ur_server import URServer

    server = URServer(WIRE_HOST)
    server.start()
    controller = StandInController(world, arm, server=server)
    ur = URArm(WIRE_HOST, connect=controller.connect, clock=lambda: world.t)
    ur.setup()

    def step(dt: float) -> None:
        controller.advance(dt)
        if not controller.frozen and controller.connected:
            wait_until(lambda: ur.receive.getTimestamp() == world.t, "the new state")

    yield controller, ur, step, server
    # The clients go before the server does, and while it answers: ur_rtde 1.6.5's threads
    # outlive a lost or silent server badly (they crashed a later test with SIGFPE here).
    server.resume()
    controller.advance(0.1)
    ur.close()
    gc.collect()
    server.close()


def test_the_real_clients_drive_and_read_the_simulated_robot(wired, world):
    controller, ur, step, _ = wired
    modules = {type(part).__module__ for part in (ur.control, ur.receive, ur.io)}
    assert modules == {"rtde_control", "rtde_receive", "rtde_io"}
    step(0.1)
    tool = ur.status().tool
    (x, y, z), _ = controller.arm.tcp_pose()
    assert tool == pytest.approx((x, y, z), abs=1e-9)
    target = Pose(x, y, z + 0.1)
    ur.move(target)
    assert ur.status().busy  # the asynchronous move is under way as soon as moveJ_IK returns
    for _ in range(100):
        step(0.1)
        if not ur.status().busy:
            break
    assert Pose(*ur.status().tool).distance(target) < 0.002


def test_an_unreachable_pose_is_refused_by_the_controllers_ik(wired):
    _, ur, _, _ = wired
    ur.move(Pose(3.0, 0.0, 0.2))
    assert ur.status().error == "no inverse kinematics solution for Pose(x=3.0, y=0.0, z=0.2, yaw=0.0)"


def test_a_pose_that_is_not_finite_is_never_sent_to_the_controller(wired):
    _, ur, step, _ = wired
    ur.move(Pose(math.nan, 0.5, 0.3))
    step(0.1)
    status = ur.status()
    assert status.error == "refused a pose that is not finite: Pose(x=nan, y=0.5, z=0.3, yaw=0.0)"
    assert not status.busy


def test_check_arm_passes_over_the_wire(wired):
    _, ur, step, _ = wired
    check_arm(ur, step)


def test_the_speed_slider_and_gripper_reach_the_controller_through_rtde_io(wired):
    controller, ur, step, server = wired
    ur.limit_speed(0.25)
    wait_until(lambda: server.inputs()["speed_slider_fraction"] == 0.25, "the speed slider")
    ur.grasp()
    wait_until(lambda: server.inputs()["tool_digital_output"] == 1.0, "the tool output")
    step(0.1)
    assert controller.slider == 0.25 and controller.tool_outputs[0] is True


def test_a_dropped_stream_is_seen_by_the_real_client_and_faults_the_cell(wired, world, flags):
    controller, ur, step, _ = wired

    class Clock:
        def now(self) -> float:
            return world.t

    cell = Cell(
        engine=Engine(make_policy("reactive", flags=flags)),
        machine=StateMachine(ur, world.workspace),
        perception=type("Sees", (), {"observe": lambda self, t: Observation(t=t, hand=(0.9, 1.6, 0.1))})(),
        clock=Clock(),
        monitor=SeparationMonitor(),
    )
    cell.setup()
    cell.tick()
    ur.move(Pose(0.1, 0.4, 0.6))
    controller.advance(0.1)
    controller.drop()
    wait_until(lambda: not ur.receive.isConnected(), "the end of the stream")
    step(0.1)
    cell.tick()
    assert cell.fault is not None
    assert (
        f"RobotConnectionError: the connection to the UR controller at {WIRE_HOST} dropped"
        in cell.fault.message
    )
    controller.advance(0.1)
    assert controller.arm.stopped  # the stop still went out on the control connection


def test_the_controllers_watchdog_halts_a_cell_that_went_silent(wired, world):
    controller, ur, _, server = wired
    ur.move(Pose(0.1, 0.4, 0.6))
    ur.status()  # the last kick
    wait_until(lambda: controller.advance(0.1) or server.tripped(), "the watchdog's trip")
    controller.advance(0.1)
    assert controller.watchdog_tripped
    for _ in range(30):
        controller.advance(0.1)
    assert controller.arm.plan is None  # the controller stopped it


def test_a_frozen_stream_is_a_controller_that_stopped_answering(wired):
    controller, ur, step, _ = wired
    step(0.1)
    ur.status()
    controller.freeze()
    with pytest.raises(RobotConnectionError, match="stopped answering: no new data for"):
        for _ in range(20):
            step(0.1)
            ur.status()


def run_against_a_robot_at_rest(*extra: str, duration: str = "2") -> tuple[subprocess.CompletedProcess, list]:
    """`cellbrain run --arm ur ... --json` against the controller stand-in, its robot at rest."""
    import threading

    from cellbrain.sim.ur_server import RobotState, URServer

    tool = to_controller(Pose(0.05, 0.35, 0.45), math.pi)
    with URServer(WIRE_HOST) as server:
        done = threading.Event()
        commands: list[tuple] = []

        def robot_at_rest() -> None:  # data keep coming, as a robot's do; a stop ends at once
            start, finished = time.monotonic(), -1
            while not done.wait(0.008):
                for command in server.commands():
                    commands.append(command)
                    finished = command[-1]
                state = RobotState(time.monotonic() - start, tuple(tool), finished_op=finished)
                server.publish(state)

        threading.Thread(target=robot_at_rest, daemon=True).start()
        argv = ["run", "--arm", "ur", "--host", WIRE_HOST, "--duration", duration, "--json", *extra]
        proc = subprocess.run(
            [sys.executable, "-m", "cellbrain", *argv],
            capture_output=True,
            text=True,
            timeout=120,
        )
        done.set()
    return proc, commands


def test_run_arm_ur_through_the_real_clients_ends_its_duration_and_stops_the_arm(flags):
    """`cellbrain run --arm ur` end to end: a robot at rest behind the controller stand-in."""
    import json

    proc, commands = run_against_a_robot_at_rest()
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert (doc["ticks"], doc["faults"], doc["exit_reason"]) == (20, 0, "duration")
    assert doc["arm_at_rest"] is True
    assert ("stop", 8.0, 1) in commands  # the final controlled stop went through stopJ


SEEING = """
import cellbrain

class Table:
    \"\"\"Full stock, the operator on the right, the hand far off: what a camera would report.\"\"\"

    def __init__(self, world, operator, oracle, rng):
        self.flags = cellbrain.load_flags(cellbrain.assets.default_flags_path())

    def observe(self, t):
        return cellbrain.Observation(
            t=t, stock=dict(self.flags.inventory), user_side="right", hand=(3.0, 0.0, 0.5), hand_t=t
        )

perception = {"table": Table}
"""


def test_the_oracle_anticipates_the_flag_a_real_cell_names_with_target(tmp_path):
    """With --arm ur the oracle was given no flag and anticipated nothing, silently; --target
    names the flag the operator builds (a lab's scripted experiment)."""
    import json

    plugin = tmp_path / "table.py"
    plugin.write_text(SEEING)
    args = ("--policy", "oracle", "--target", "Mali", "--plugin", str(plugin), "--perception", "table")
    proc, _ = run_against_a_robot_at_rest(*args, duration="1")
    assert proc.returncode == 0, proc.stderr
    decisions = json.loads(proc.stdout)["decisions"]
    assert (decisions[0]["kind"], decisions[0]["color"], decisions[0]["why"]) == (
        "fetch",
        "green",
        "anticipated by oracle",
    )


def test_without_ur_rtde_the_ur_arm_says_how_to_install_it(monkeypatch):
    from cellbrain.errors import CellbrainError

    for name in ("rtde_control", "rtde_receive", "rtde_io"):
        monkeypatch.setitem(sys.modules, name, None)  # import fails as if not installed
    with pytest.raises(CellbrainError) as err:
        URArm("192.168.1.10", check_host=False).setup()
    assert str(err.value) == "--arm ur needs the ur_rtde client: pip install 'cellbrain[ur]'"
