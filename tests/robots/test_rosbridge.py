"""The rosbridge robot adapter: the real roslibpy client against the emulator on 127.0.0.1."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from types import SimpleNamespace
from typing import cast

import pytest

from tests.robots.conftest import params_for
from trialrunner.clock import WallClock
from trialrunner.devices.base import RobotConnectionError
from trialrunner.devices.registry import backend_class
from trialrunner.drivers._common import DriverParamsError
from trialrunner.drivers.ros_msgs import RosTypes, parse_pose_stamped, stamp_seconds
from trialrunner.drivers.rosbridge import (
    RobotConnectionLost,
    RobotHaltError,
    RobotStateStale,
    RosbridgeRobot,
)
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.inputs.rig import Watchdogs
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import Pose, StopReason

Robot = Callable[..., RosbridgeRobot]
DOWN = (1.0, 0.0, 0.0, 0.0)  # a tool pointing down: 180° about x


def wait_until(pred: Callable[[], bool], timeout: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.005)
    return pred()


def test_registered_as_robot_backend() -> None:
    assert backend_class("robot", "rosbridge") is RosbridgeRobot


def test_pose_setpoints_reach_the_arm_with_header_and_orientation(
    emulator: RosbridgeEmulator, robot_for: Robot
) -> None:
    robot = robot_for(emulator)
    start = robot.pose()
    assert start.position == pytest.approx(emulator.setup.home.position, abs=1e-3)
    n = len(emulator.commands())
    target = Pose((start.x, start.y, start.z - 0.02), DOWN)
    robot.move_to(target)
    sent = emulator.wait_for("command", 0.0, 2.0) and emulator.commands()[n:]
    assert sent, "the setpoint never reached the server"
    msg = sent[0].msg
    assert msg["header"]["frame_id"] == "base_link"
    assert set(msg["header"]["stamp"]) == {"secs", "nsecs"} and "seq" in msg["header"]  # ROS 1
    assert abs(stamp_seconds(msg["header"]) - time.time()) < 5.0
    got = parse_pose_stamped(msg)
    assert got.pose.position == pytest.approx(target.position)
    assert got.pose.orientation == pytest.approx(DOWN)
    assert wait_until(lambda: abs(robot.pose().z - target.z) < 0.002)
    assert robot.pose().orientation == pytest.approx(DOWN, abs=1e-9)
    assert robot.state_rate_hz() == pytest.approx(emulator.setup.state_rate_hz, rel=0.5)
    robot.move_to(start)  # leave the shared arm where it was
    assert wait_until(lambda: abs(robot.pose().z - start.z) < 0.002)


def test_halt_holds_the_measured_pose_and_calls_the_halt_service(
    emulator: RosbridgeEmulator, robot_for: Robot
) -> None:
    robot = robot_for(emulator)
    start = robot.pose()
    target = start.moved(dz=-0.05)
    robot.move_to(target)
    assert wait_until(lambda: robot.pose().z < start.z - 0.01)  # on its way: halt now
    t0 = time.monotonic()
    assert robot.halt() is None
    hold = emulator.wait_for("command", t0, 1.0)
    call = emulator.wait_for("halt_service", t0, 1.0)
    assert hold is not None and call is not None
    held = parse_pose_stamped(hold.msg).pose.z
    assert target.z + 0.005 < held < start.z - 0.01  # where it was, not where it was going
    time.sleep(0.3)
    z = robot.pose().z
    time.sleep(0.1)
    assert robot.pose().z == pytest.approx(z, abs=5e-4)  # it stopped ...
    assert z > target.z + 0.005  # ... short of where it was going
    robot.move_to(start)
    assert wait_until(lambda: abs(robot.pose().z - start.z) < 0.002)


def test_halt_reports_a_refused_or_hung_halt_service_in_bounded_time(
    emulator: RosbridgeEmulator, robot_for: Robot
) -> None:
    robot = robot_for(emulator, halt_timeout_s=0.2)
    emulator.inject_refuse_halt(0.5)
    error = robot.halt()
    assert isinstance(error, RobotHaltError) and "failed" in str(error)
    time.sleep(0.5)
    emulator.inject_hang_halt(0.5)
    t0 = time.monotonic()
    error = robot.halt()
    took = time.monotonic() - t0
    assert isinstance(error, RobotHaltError) and "did not answer within 0.2 s" in str(error)
    assert took < 1.5  # bounded by halt_timeout_s, not by the controller
    time.sleep(0.5)
    assert robot.halt() is None


def test_connection_loss_faults_refuses_commands_and_never_reconnects_by_itself(
    robot_for: Robot,
) -> None:
    with RosbridgeEmulator(RosbridgeSetup()) as em:
        robot = robot_for(em)
        robot.pose()
        em.inject_drop(0.0)  # the server accepts again at once: the adapter must not
        assert wait_until(lambda: not robot.connected)
        with pytest.raises(RobotConnectionLost) as lost:
            robot.pose()
        assert isinstance(lost.value, RobotConnectionError)  # the monitor: robot_connection
        with pytest.raises(RobotConnectionLost):
            robot.move_to(Pose((0.5, -0.5, 1.0)))
        error = robot.halt()
        assert isinstance(error, RobotHaltError)
        assert "command timeout" in str(error)  # it says who stops the arm now
        n = len(em.commands())
        time.sleep(1.5)  # longer than roslibpy's first reconnect delay
        assert em.client_count == 0 and len(em.commands()) == n  # nothing queued got through
        robot.close()
        robot.open()  # between attempts: a fresh client
        assert robot.connected and robot.pose().z == pytest.approx(em.setup.home.z, abs=1e-3)


def test_a_reopened_adapter_is_not_faulted_by_its_old_client_closing(
    emulator: RosbridgeEmulator, robot_for: Robot
) -> None:
    robot = robot_for(emulator)
    robot.close()
    robot.open()  # at once: the old client's close handshake is still under way
    time.sleep(0.5)
    assert robot.connected and robot.pose().z == pytest.approx(emulator.arm.pose().z, abs=1e-3)


@pytest.mark.parametrize("fault", ["freeze", "silence"])
def test_state_that_stops_updating_is_stale(fault: str, robot_for: Robot) -> None:
    with RosbridgeEmulator(RosbridgeSetup()) as em:
        robot = robot_for(em, state_timeout_s=0.1)
        robot.pose()
        getattr(em, f"inject_{fault}")(1.0)
        assert wait_until(lambda: robot.state_age_s() > 0.1, timeout=1.0)
        with pytest.raises(RobotStateStale) as stale:
            robot.pose()
        assert isinstance(stale.value, RobotConnectionError)
        assert "not updated for" in str(stale.value)
        assert wait_until(lambda: robot.state_age_s() < 0.05, timeout=2.0)  # and back
        robot.pose()


def test_ignored_commands_leave_the_arm_where_it_is(robot_for: Robot) -> None:
    with RosbridgeEmulator(RosbridgeSetup()) as em:
        robot = robot_for(em)
        start = robot.pose()
        em.inject_ignore(2.0)
        robot.move_to(start.moved(dz=-0.03))
        time.sleep(0.4)
        assert robot.pose().z == pytest.approx(start.z, abs=1e-4)  # not following


def test_an_unstamped_ros2_twist_moves_toward_the_target_and_halts_with_a_zero_twist(
    robot_for: Robot,
) -> None:
    """Kinova's ROS 2 twist controllers take a plain geometry_msgs/Twist (no header)."""
    setup = RosbridgeSetup(command_topic="/twist_controller/commands",
                           command_type="geometry_msgs/msg/Twist")  # fmt: skip
    with RosbridgeEmulator(setup) as em:
        robot = robot_for(em, twist_gain_per_s=4.0, max_twist_m_s=0.1)
        target = robot.pose().moved(dz=-0.05)
        robot.move_to(target)
        assert wait_until(lambda: abs(robot.pose().z - target.z) < 0.002)
        first = em.commands()[0].msg
        assert "header" not in first and first["linear"]["z"] == pytest.approx(-0.1)
        assert robot.halt() is None
        zero = {"x": 0.0, "y": 0.0, "z": 0.0}
        assert wait_until(lambda: em.commands()[-1].msg == {"linear": zero, "angular": zero})


def test_twist_stamped_ros2_moves_toward_the_target_and_halts_with_a_zero_twist(
    robot_for: Robot,
) -> None:
    setup = RosbridgeSetup(command_topic="/servo/delta_twist_cmds",
                           command_type="geometry_msgs/msg/TwistStamped")  # fmt: skip
    with RosbridgeEmulator(setup) as em:
        robot = robot_for(em, twist_gain_per_s=4.0, max_twist_m_s=0.1)
        start = robot.pose()
        target = start.moved(dz=-0.05)
        robot.move_to(target)  # once: the adapter keeps steering toward it
        assert wait_until(lambda: abs(robot.pose().z - target.z) < 0.002)
        first = em.commands()[0].msg
        assert set(first["header"]["stamp"]) == {"sec", "nanosec"} and "seq" not in first["header"]
        assert first["twist"]["linear"]["z"] == pytest.approx(-0.1)  # capped at max_twist_m_s
        t0 = time.monotonic()
        assert robot.halt() is None
        still = {"linear": {"x": 0.0, "y": 0.0, "z": 0.0},
                 "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}  # fmt: skip
        time.sleep(0.3)
        after = [r for r in em.commands() if r.t > t0]  # a twist in flight may come first
        zeros = [i for i, r in enumerate(after) if r.msg["twist"] == still]
        assert zeros and zeros[0] == len(after) - 1  # the zero twist, and no steering after it
        z = robot.pose().z
        time.sleep(0.3)
        assert robot.pose().z == pytest.approx(z, abs=0.002)


def test_state_in_another_frame_is_refused(robot_for: Robot) -> None:
    with RosbridgeEmulator(RosbridgeSetup(frame_id="odom")) as em:
        robot = RosbridgeRobot("robot", {**params_for(em), "frame_id": "base_link",
                                         "connect_timeout_s": 0.5})  # fmt: skip
        # the state arrives, in another frame: said so, not "no state message"
        with pytest.raises(RobotStateStale, match="is in frame 'odom', the rig says 'base_link'"):
            robot.open()
        assert not robot.is_open


def test_nobody_listening_is_a_connection_fault_in_bounded_time() -> None:
    robot = RosbridgeRobot("robot", {**params_for(RosbridgeEmulator(port=9)),
                                     "connect_timeout_s": 0.5})  # fmt: skip
    t0 = time.monotonic()
    with pytest.raises(RobotConnectionLost, match="cannot reach rosbridge"):
        robot.open()
    assert time.monotonic() - t0 < 3.0


@pytest.mark.parametrize(
    ("field", "value", "says"),
    [
        ("url", "http://robot:9090", "WebSocket URL"),
        ("command_type", "geometry_msgs/Pose", "TwistStamped or geometry_msgs/Twist"),
        ("command_type", "geometry_msgs/srv/PoseStamped", "not a ROS msg type name"),
        ("state_topic", "/arm/command_pose", "must differ"),
        ("state_timeout_s", 0, "greater than 0"),
    ],
)
def test_bad_parameters_name_the_field(field: str, value: object, says: str) -> None:
    params = params_for(RosbridgeEmulator(), **{field: value})
    with pytest.raises(DriverParamsError, match=says) as bad:
        RosbridgeRobot("robot", params)
    assert field in str(bad.value) or field == "state_topic"


def test_headers_in_both_ros_versions_parse_to_the_same_time() -> None:
    t = 1765000000.25
    one, two = RosTypes(1).header("base", t), RosTypes(2).header("base", t)
    assert one["stamp"] == {"secs": 1765000000, "nsecs": 250000000} and one["seq"] == 1
    assert two["stamp"] == {"sec": 1765000000, "nanosec": 250000000} and "seq" not in two
    assert stamp_seconds(one) == stamp_seconds(two) == pytest.approx(t)
    assert math.isclose(stamp_seconds(RosTypes(2).header("b", 0.999999999999)), 0.999999999)


def test_the_emulator_serves_the_topics_a_rig_names() -> None:
    from tests.robots.conftest import REPO
    from trialrunner.emulators.rosbridge import setup_for_rig, url_port
    from trialrunner.errors import InputError

    setup, url = setup_for_rig(REPO / "rigs" / "ros2-moveit-servo.yaml")
    assert (setup.command_topic, setup.state_topic) == (
        "/servo_node/delta_twist_cmds",
        "/tool_pose",
    )
    assert setup.ros_version == 2 and setup.state_type() == "geometry_msgs/msg/PoseStamped"
    assert url_port(url) == 9090 and url_port("ws://robot") is None
    with pytest.raises(
        InputError, match=r"sim\.yaml:\d+:\d+: robot\.driver: the rosbridge emulator"
    ):
        setup_for_rig(REPO / "rigs" / "sim.yaml")


def test_without_roslibpy_the_error_names_the_extra(monkeypatch: pytest.MonkeyPatch) -> None:
    from trialrunner.devices.base import DeviceError

    monkeypatch.setitem(sys.modules, "roslibpy", None)  # as if the extra were not installed
    robot = RosbridgeRobot("robot", params_for(RosbridgeEmulator()))
    with pytest.raises(DeviceError, match=r"needs roslibpy: pip install -e '\.\[ros\]'"):
        robot.open()
    assert not robot.is_open


def test_a_lost_robot_reconnects_between_attempts_only_when_it_can(robot_for: Robot) -> None:
    from trialrunner.inputs.protocol.plan import PlannedTrial
    from trialrunner.session.reconnect import reconnect_between_attempts
    from trialrunner.session.session import Go

    trial = cast(PlannedTrial, SimpleNamespace(index=3))
    notes: list[str] = []
    clock = WallClock()
    wd = Watchdogs(device_wait_s=1.5, device_recovery_s=0.5)
    with RosbridgeEmulator(RosbridgeSetup()) as em:
        robot = robot_for(em, connect_timeout_s=0.3)
        monitor = SafetyMonitor(robot, SafetyLimits.from_spec(SafetySpec()), clock,
                                max_speed_m_s=0.1, threaded_halt=True)  # fmt: skip
        hook = reconnect_between_attempts(robot, notes.append, monitor, clock, wd)
        assert hook(trial, 1) is Go.GO and notes == []  # connected: nothing to do
        em.inject_drop(5.0)  # gone, and refusing for longer than the hook waits
        assert wait_until(lambda: not robot.connected)
        monitor.trip(StopReason.ROBOT_CONNECTION, clock.now(), "lost")
        assert hook(trial, 2) is Go.GO and notes == []  # a latched stop is resolved first
        assert not robot.connected  # and nothing reconnected before its acknowledgement
        assert monitor.halt_settled(2.0)  # the lost link's halt failed, and says so
        stop = monitor.stopped
        assert stop is not None and stop.reason is StopReason.HALT_FAILED
        assert "halt not delivered" in stop.detail
        assert monitor.acknowledge(stop)
        assert hook(trial, 2) is Go.END and "not reconnected within 1.5 s" in notes[-1]
        em.inject_drop(0.0)  # back
        t0 = time.monotonic()
        assert hook(trial, 2) is Go.GO and "before trial 3 attempt 2" in notes[-1]
        assert time.monotonic() - t0 >= 0.5  # fresh state for the recovery window first
        assert robot.connected and robot.pose() is not None
        monitor.close()
