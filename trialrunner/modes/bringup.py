"""Bringing up a real arm: check it without moving it, then one small move through the gate.

``check`` opens the rig's robot, reads the measured tool pose for a moment and
moves nothing. It reports the pose (metres, quaternion), the state rate and
whether the tool is oriented as the rig says and the workcell lies where the arm
can serve it. ``jog`` then makes one bounded vertical move of at most
``JOG_MAX_CM`` at ``JOG_SPEED_M_S``, every setpoint through the safety monitor (step
clamp, workspace box around the start, stop latch; the F/T force stop too when
the rig's F/T sensor is real), waits until the arm has settled on the target (to
the adapter's ``position_resolution_m``) and only then holds it: a hold while the
arm still lags behind its last setpoint would stop it short (it stopped 1.3-2.9 mm
short of a 2 cm jog when the jog held as soon as it was within 3 mm), and reports
where the arm arrived.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from trialrunner.clock import WallClock
from trialrunner.devices.base import DeviceError, ForceTorqueSensor, RobotAdapter
from trialrunner.devices.registry import backend_class
from trialrunner.drivers.ros_msgs import angle_between_deg, same_type
from trialrunner.inputs.loader import LoadedRig
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.safety import Envelope, SafetyMonitor, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import CM, ForceSample, Pose

CHECK_S = 1.0  # how long check watches the state
JOG_MAX_CM = 5.0
JOG_SPEED_M_S = 0.02
JOG_TICK_S = 0.01
ARRIVE_TIMEOUT_S = 3.0  # after the last setpoint, for the arm to settle on it
TARE_S = 0.25
TYPICAL_FIST_CM = 80.0  # a seated participant's fist above the floor (the sim's)
LONGEST_ARM_CM = 76.0  # fist to shoulder, the longest simulated arm
MIN_STATES_PER_TIMEOUT = 2.0  # a watchdog window must hold at least this many states


def tool_orientation(rig: LoadedRig) -> tuple[float, float, float, float]:
    return rig.rig.workcell.tool_orientation_xyzw


def max_tilt_deg(rig: LoadedRig) -> float:
    return rig.rig.limits.max_tool_tilt_deg


def open_robot(rig: LoadedRig, clock: WallClock) -> RobotAdapter:
    spec = rig.rig.robot
    if spec.driver == "sim":
        raise DeviceError(f"rig {rig.rig.id!r} has the simulated robot: there is no arm to check")
    robot: RobotAdapter = backend_class("robot", spec.driver)("robot", dict(spec.params), clock)
    robot.open()
    return robot


@dataclass
class CheckReport:
    connected: bool
    frame_id: str | None
    pose: Pose | None
    state_rate_hz: float | None
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.connected and not self.problems

    def to_json(self) -> dict[str, Any]:
        pose = None
        if self.pose is not None:
            x, y, z = self.pose.position
            qx, qy, qz, qw = self.pose.orientation
            pose = {"x": x, "y": y, "z": z, "qx": qx, "qy": qy, "qz": qz, "qw": qw}
        return {
            "connected": self.connected,
            "frame_id": self.frame_id,
            "pose": pose,
            "state_rate_hz": self.state_rate_hz,
            "ok": self.ok,
            "problems": self.problems,
        }


def check(rig: LoadedRig, watch_s: float | None = None) -> CheckReport:
    """Connect, watch the measured pose for ``watch_s`` (``CHECK_S``), move nothing."""
    watch_s = CHECK_S if watch_s is None else watch_s
    clock = WallClock()
    try:
        robot = open_robot(rig, clock)
    except DeviceError as exc:
        return CheckReport(False, None, None, None, [str(exc)])
    try:
        return _inspect(rig, robot, clock, watch_s)
    finally:
        robot.release()  # the check moved nothing: no closing hold, no halt-service call


def _inspect(rig: LoadedRig, robot: RobotAdapter, clock: WallClock, watch_s: float) -> CheckReport:
    frame = (
        str(rig.rig.robot.params.get("frame_id")) if "frame_id" in rig.rig.robot.params else None
    )
    problems: list[str] = []
    changes, pose, prev = 0, None, None
    end = clock.now() + watch_s
    while clock.now() < end:
        try:
            pose = robot.pose()
        except DeviceError as exc:
            return CheckReport(True, frame, pose, None, [f"state: {exc}"])
        if pose != prev:
            changes += 1
        prev = pose
        time.sleep(0.002)
    rate_of = getattr(robot, "state_rate_hz", None)
    rate = float(rate_of()) if callable(rate_of) else changes / watch_s
    latest = getattr(robot, "latest", None)
    stamped = latest() if callable(latest) else None
    stamped_frame = getattr(stamped, "frame_id", None)
    if isinstance(stamped_frame, str) and stamped_frame:
        frame = stamped_frame
    timeout = rig.rig.robot.params.get("state_timeout_s")
    if timeout is not None and rate * float(timeout) < MIN_STATES_PER_TIMEOUT:
        problems.append(
            f"state arrives at {rate:.1f} Hz: too slow for state_timeout_s {timeout} "
            f"(needs at least {MIN_STATES_PER_TIMEOUT / float(timeout):.0f} Hz)"
        )
    assert pose is not None
    problems += type_problems(rig, robot)
    problems += orientation_problems(rig, pose)
    problems += workcell_problems(rig, pose)
    return CheckReport(True, frame, pose, rate, problems)


def type_problems(rig: LoadedRig, robot: RobotAdapter) -> list[str]:
    """The topics' types on the robot (rosapi) against the rig's, for a rosbridge robot."""
    topic_type = getattr(robot, "topic_type", None)
    params = rig.rig.robot.params
    if not callable(topic_type) or "command_topic" not in params:
        return []
    actual = topic_type(params["command_topic"])
    if actual is None:  # never skipped silently: the type decides what the arm does
        return [f"rosapi did not answer: the type of {params['command_topic']} on the robot "
                "could not be checked (launch rosapi with rosbridge, or check the type by "
                "hand with `rostopic info` / `ros2 topic info`)"]  # fmt: skip
    want = str(params["command_type"])
    if actual == "":
        return [f"{params['command_topic']} does not exist on the robot (nobody subscribes "
                f"or publishes it): check robot.params.command_topic"]  # fmt: skip
    if not same_type(actual, want):
        return [f"{params['command_topic']} is {actual} on the robot, the rig says {want}: "
                "fix robot.params.command_type"]  # fmt: skip
    return []


def orientation_problems(rig: LoadedRig, pose: Pose) -> list[str]:
    want = tool_orientation(rig)
    off = angle_between_deg(want, pose.orientation)
    if off <= max_tilt_deg(rig):
        return []
    q = ", ".join(f"{c:.3f}" for c in pose.orientation)
    return [
        f"the tool is at [{q}], {off:.1f}° from the rig's workcell.tool_orientation_xyzw "
        f"{list(want)} (allowed {max_tilt_deg(rig):g}°): fix the rig or the tool"
    ]


def workcell_problems(rig: LoadedRig, pose: Pose) -> list[str]:
    """The workcell against the rig's workspace box: the tool now, and a trial's path
    for a seated participant like the simulated ones (fist ``TYPICAL_FIST_CM`` above
    the floor, arm up to ``LONGEST_ARM_CM``): lead-in start, baseline above the fist,
    the end of the pull along the arm."""
    w, r = rig.rig.workcell, rig.rig
    env = Envelope.from_rig(r)
    box = env.box
    assert box is not None
    out = []
    floor = w.floor_z_cm * CM
    if pose.z < floor:
        out.append(
            f"the tool is at z = {pose.z:.3f} m, below the rig's floor ({floor:.3f} m): "
            "workcell.floor_z_cm is wrong, or the arm is in another frame"
        )
    if not box.contains(pose):
        out.append(
            f"the tool is outside the rig's workspace box ({box.where(pose).split(': ', 1)[1]}): "
            "the first move would be refused; bring the arm in or fix limits.workspace_box"
        )
    fist_top = w.fist_top_m(TYPICAL_FIST_CM)
    x0, y = (w.fist_x_cm - w.lead_in_cm) * CM, w.fist_y_cm * CM
    path = {
        "the lead-in start": Pose((x0, y, fist_top)),
        "the baseline above the fist": Pose((x0, y, fist_top + w.clearance_cm * CM)),
        "the end of the pull": Pose(((w.fist_x_cm + LONGEST_ARM_CM) * CM, y, fist_top)),
    }
    for what, point in path.items():
        if not box.contains(point):
            out.append(
                f"{what} ({box.where(point).split(': ', 1)[1]}) is outside the workspace box "
                f"for a fist {TYPICAL_FIST_CM:g} cm above the floor: check workcell and "
                "limits.workspace_box"
            )
    return out


@dataclass
class JogResult:
    start: Pose
    target: Pose
    end: Pose | None
    stop: str | None  # the stop's reason and detail, if the monitor stopped the move
    tolerance_m: float  # the robot's position resolution: "arrived" is this close

    @property
    def miss_m(self) -> float | None:
        """How far from the target the arm ended (None: no pose after the move)."""
        return None if self.end is None else math.dist(self.end.position, self.target.position)

    @property
    def ok(self) -> bool:
        miss = self.miss_m
        return self.stop is None and miss is not None and miss <= self.tolerance_m


def jog_target(start: Pose, dz_cm: float, orientation: tuple[float, float, float, float]) -> Pose:
    if not math.isfinite(dz_cm) or abs(dz_cm) > JOG_MAX_CM or dz_cm == 0:
        raise ValueError(f"--dz-cm must be non-zero and at most {JOG_MAX_CM:g} cm either way")
    return Pose((start.x, start.y, start.z + dz_cm * CM), orientation)


class JogRefused(DeviceError):
    """The jog's target is not allowed (outside the rig's box): nothing moved."""


def jog(rig: LoadedRig, dz_cm: float, confirm: Callable[[Pose, Pose], bool]) -> JogResult | None:
    """One bounded vertical move through the gate; ``confirm(start, target)`` first.
    Returns None if not confirmed (nothing moved)."""
    clock = WallClock()
    robot = open_robot(rig, clock)
    ft: ForceTorqueSensor | None = None
    commanded = False  # nothing commanded: nothing sent on the way out either
    try:
        start = robot.pose()
        target = jog_target(start, dz_cm, tool_orientation(rig))
        box = Envelope.from_rig(rig.rig).box
        if box is not None and not box.contains(target):  # refused before anyone is asked
            raise JogRefused(f"the target is outside the rig's workspace box: {box.where(target)}")
        if not confirm(start, target):
            return None
        limits = SafetyLimits.from_spec(SafetySpec())  # no protocol: its defaults
        speed = min(JOG_SPEED_M_S, rig.rig.limits.max_speed_cm_s * CM)
        monitor = SafetyMonitor(
            robot, limits, clock, max_speed_m_s=speed, envelope=Envelope.from_rig(rig.rig),
            watchdogs=WatchdogLimits.from_rig(rig.rig), threaded_halt=True,
            max_force_n=rig.rig.limits.force_limit_n,  # the rig's hard maximum, in the monitor
        )  # fmt: skip
        monitor.set_origin(start)
        ft = _open_ft(rig, clock, monitor)
        commanded = True
        tolerance = robot.position_resolution_m()
        end = _move(robot, monitor, clock, start, target, speed, tolerance)
        stop = monitor.stopped
        why = None if stop is None else f"{stop.reason}: {stop.detail}"
        return JogResult(start, target, end, why, tolerance)
    finally:
        if commanded:
            robot.halt()
        if ft is not None:
            ft.close()
        if commanded:
            robot.close()
        else:
            robot.release()


def _open_ft(rig: LoadedRig, clock: WallClock, monitor: SafetyMonitor) -> ForceTorqueSensor | None:
    """The rig's F/T sensor, tared here, feeding the force stop (None if simulated)."""
    spec = rig.rig.force_torque
    if spec.driver == "sim":
        return None
    ft: ForceTorqueSensor = backend_class("force_torque", spec.driver)(
        "force_torque", dict(spec.params), clock
    )
    ft.open()
    samples: list[ForceSample] = []
    ft.subscribe(samples.append)
    time.sleep(TARE_S)
    ft.unsubscribe(samples.append)
    if not samples:
        ft.close()
        raise DeviceError(f"{spec.driver}: no F/T samples to tare with in {TARE_S:g} s")
    n = len(samples)
    force = tuple(sum(s.force[i] for s in samples) / n for i in range(3))
    torque = tuple(sum(s.torque[i] for s in samples) / n for i in range(3))
    monitor.set_bias((force[0], force[1], force[2]), (torque[0], torque[1], torque[2]))

    def on_ft(sample: ForceSample) -> None:
        monitor.on_ft(sample)

    ft.subscribe(on_ft)
    return ft


def _move(
    robot: RobotAdapter, monitor: SafetyMonitor, clock: WallClock, start: Pose, target: Pose,
    speed: float, tolerance_m: float,
) -> Pose | None:  # fmt: skip
    """Stream the ramp, one setpoint per tick through the gate, then wait until the
    arm has settled within ``tolerance_m`` of the target (the caller's halt then holds
    it there, not wherever the arm's lag had left it)."""
    n = max(1, math.ceil(abs(target.z - start.z) / (speed * JOG_TICK_S)))
    t = clock.now()
    for i in range(1, n + 1):
        f = i / n
        step = Pose((start.x, start.y, start.z + f * (target.z - start.z)), target.orientation)
        if monitor.command(step).sent is None or _watch(robot, monitor, clock) is None:
            return _pose_or_none(robot)
        t += JOG_TICK_S
        clock.sleep_until(t)
    deadline = clock.now() + ARRIVE_TIMEOUT_S  # a compliant arm settles within it
    while clock.now() < deadline and monitor.stopped is None:
        pose = _watch(robot, monitor, clock)
        if pose is None or math.dist(pose.position, target.position) <= tolerance_m:
            return pose
        time.sleep(JOG_TICK_S)
    return _pose_or_none(robot)


def _watch(robot: RobotAdapter, monitor: SafetyMonitor, clock: WallClock) -> Pose | None:
    """The measured pose, checked as the engine checks it: a fault or an arm that stops
    following trips the monitor (None once stopped)."""
    try:
        pose = robot.pose()
    except Exception as exc:  # stale state, lost connection: the typed stop reason
        monitor.robot_failed(exc, clock.now(), "pose()")
        return None
    monitor.check_following(pose, clock.now())
    return None if monitor.stopped is not None else pose


def _pose_or_none(robot: RobotAdapter) -> Pose | None:
    try:
        return robot.pose()
    except DeviceError:
        return None
