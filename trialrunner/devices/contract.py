"""The robot adapter contract, as a check an adapter's author runs against their adapter.

As python-can ships tests an interface runs against its bus, this module checks a
``RobotAdapter`` the way the session relies on it (``docs/robots.md``, "The adapter
contract"). From the author's own test suite, with the adapter against their robot,
its simulator or an emulator::

    from trialrunner.devices.contract import check_robot_adapter

    def test_my_adapter_keeps_the_contract():
        check_robot_adapter(lambda clock: MyArm("robot", {...}, clock),
                            make_stale=stop_my_state_publisher)

``make(clock)`` builds an unopened adapter on ``clock`` (the session clock it must
stamp with); ``make_stale(adapter)``, if given, stops the adapter's state from
arriving (the check then needs ``pose()`` to raise ``RobotConnectionError`` within
1 s). Each broken promise raises ``ContractError`` saying which and why it matters.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from trialrunner.clock import WallClock
from trialrunner.devices.base import FINAL, RobotAdapter, RobotConnectionError
from trialrunner.devices.registry import params_problem
from trialrunner.types import Pose

STATE_TIME_SLACK_S = 0.05
REACH_M = 5.0  # a tool farther than this from the base is not in metres
MAX_RESOLUTION_M = 0.01  # coarser than 1 cm: a unit mistake (mm or cm given as m)


class ContractError(AssertionError):
    """The adapter breaks a promise the safety monitor relies on."""


def check_robot_adapter(
    make: Callable[[WallClock], RobotAdapter],
    make_stale: Callable[[RobotAdapter], None] | None = None,
) -> None:
    """Run every check on a fresh adapter from ``make``; raise ``ContractError``."""
    clock = WallClock()
    robot = make(clock)
    _check_class(type(robot))
    robot.open()
    try:
        pose = _check_pose(robot)
        _check_resolution(robot)
        _check_state_time(robot, clock)
        _check_halt(robot)
        robot.move_to(pose)  # holding where it is moves nothing
        if make_stale is not None:
            _check_stale(robot, make_stale)
    finally:
        robot.close()
    robot.close()  # idempotent
    if robot.is_open:
        raise ContractError("close() left the adapter open")


def _fail(message: str) -> None:
    raise ContractError(message)


def _check_class(cls: type[RobotAdapter]) -> None:
    problem = params_problem(cls)
    if problem is not None:
        _fail(f"{cls.__name__}: {problem}")
    for name in FINAL:
        if name in vars(cls):
            _fail(f"{cls.__name__} overrides {name}: implement its _-prefixed hook instead")


def _check_pose(robot: RobotAdapter) -> Pose:
    pose = robot.pose()
    if not isinstance(pose, Pose):
        _fail(f"pose() returned {type(pose).__name__}, not trialrunner.types.Pose")
    if (
        not all(math.isfinite(c) for c in pose.position)
        or math.dist(pose.position, (0, 0, 0)) > REACH_M
    ):
        _fail(f"pose() position {pose.position} is not metres in the robot's frame")
    q = pose.orientation
    norm = math.sqrt(sum(c * c for c in q))
    if len(q) != 4 or abs(norm - 1.0) > 1e-3:
        _fail(f"pose() orientation {q} is not a unit quaternion (x, y, z, w)")
    return pose


def _check_resolution(robot: RobotAdapter) -> None:
    res = robot.position_resolution_m()
    if not (isinstance(res, float) and math.isfinite(res) and 0 < res <= MAX_RESOLUTION_M):
        _fail(f"position_resolution_m() {res!r} is not metres (0 < it <= "
              f"{MAX_RESOLUTION_M:g}): robot jog would call an arm that missed its "
              "target arrived")  # fmt: skip


def _check_state_time(robot: RobotAdapter, clock: WallClock) -> None:
    stamp = robot.state_time()
    if stamp is None:
        return  # pose() asks the robot each time: nothing to go stale
    now = clock.now()
    if stamp > now + STATE_TIME_SLACK_S:
        _fail(f"state_time() {stamp:.3f} is ahead of the session clock ({now:.3f}): "
              "stamp with the context's clock, not time.monotonic() or the robot's")  # fmt: skip
    if stamp < now - 5.0:
        _fail(f"state_time() {stamp:.3f} is {now - stamp:.1f} s old right after opening")


def _check_halt(robot: RobotAdapter) -> None:
    errors: list[Exception | None] = []
    thread = threading.Thread(target=lambda: errors.append(robot.halt()))
    thread.start()  # from another thread, as the halter calls it
    thread.join(2.0)
    if thread.is_alive():
        _fail("halt() did not return within 2 s")
    if errors != [None]:
        _fail(f"halt() on a healthy robot returned {errors[0]!r}")
    if robot.halt() is not None or robot.halt() is not None:
        _fail("halt() must be callable any number of times")


def _check_stale(robot: RobotAdapter, make_stale: Callable[[RobotAdapter], None]) -> None:
    make_stale(robot)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        try:
            robot.pose()
        except RobotConnectionError:
            return
        time.sleep(0.01)
    _fail("pose() still answered 1 s after the state stopped: it must raise "
          "RobotConnectionError (e.g. RobotStateStale) on a stale state")  # fmt: skip
