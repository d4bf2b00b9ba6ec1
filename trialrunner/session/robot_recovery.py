"""The robot's and the host's recovery after a stop, and the robot's state rate at start.

One order after a robot stop (``docs/safety.md``, "The stop lifecycle"): the halt
finishes or its failure is recorded (``Halter.settled``) → the stop is acknowledged →
the robot is reconnected if its connection was lost → its state arrives fresh, at
the rig's rate, for ``watchdogs.device_recovery_s`` without a break → only then does
the next attempt (which first retreats) start. A silent state topic on a live link
is waited for the same way: recovery never returns while no state arrives, so no
attempt starts (and none is burnt) on a stale pose.

A host stall (this process was not scheduled: an overloaded machine) recovers when
both sensors delivered fresh data for ``device_recovery_s``.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from trialrunner.clock import Clock
from trialrunner.devices.base import DeviceError, RobotAdapter, RobotConnectionError
from trialrunner.inputs.rig import Watchdogs
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.monitor import CLOCK_SLACK_S, ahead_of_clock

log = logging.getLogger(__name__)

POLL_S = 0.01
RECONNECT_PAUSE_S = 1.0  # between reconnect attempts: a person can follow them
RATE_WINDOW_S = 1.0  # the state rate at the start of a session is counted over this


class StateRateError(RobotConnectionError):
    """The robot's state arrives too slowly (or not at all) for a session to start."""


def measure_state_rate(robot: RobotAdapter, clock: Clock, window_s: float) -> float | None:
    """New state stamps per second over ``window_s`` (None: the adapter does not stamp
    its state; ``pose()`` asks the robot each time)."""
    if robot.state_time() is None and not _stamps(robot):
        return None
    seen: float | None = None
    count = 0
    end = clock.now() + window_s
    while clock.now() < end:
        stamp = robot.state_time()
        if stamp is not None and stamp != seen:
            seen, count = stamp, count + 1
        clock.sleep_until(clock.now() + 0.001)
    return max(0, count - 1) / window_s  # the first stamp seen may be old


def require_state_rate(robot: RobotAdapter, clock: Clock, min_hz: float) -> float | None:
    """Refuse to start a session on a robot whose state is slower than ``min_hz`` (the
    rig's ``watchdogs.min_robot_state_hz``); the measured rate, or None (not stamped)."""
    rate = measure_state_rate(robot, clock, RATE_WINDOW_S)
    stamp = robot.state_time()
    if stamp is not None and stamp - clock.now() > CLOCK_SLACK_S:
        raise StateRateError(f"robot {robot.name!r}: {ahead_of_clock(stamp, clock.now())}")
    if rate is not None and rate < min_hz:
        raise StateRateError(
            f"robot {robot.name!r}: its state arrives at {rate:.1f} Hz, below the rig's "
            f"watchdogs.min_robot_state_hz {min_hz:g}: a hold or a safety check would use a "
            "pose too old (check the state topic's rate; `trialrunner robot check` shows it)"
        )
    return rate


def _stamps(robot: RobotAdapter) -> bool:
    """Whether the adapter stamps its state (overrides ``state_time``)."""
    return type(robot).state_time is not RobotAdapter.state_time


def state_fresh(robot: RobotAdapter, clock: Clock, wd: Watchdogs) -> bool:
    """The robot's state is usable now: connected, ``pose()`` answers, and a stamping
    adapter's state is younger than ``watchdogs.stale_robot_state_s``."""
    if not getattr(robot, "connected", True):
        return False
    try:
        robot.pose()
    except Exception:  # stale, lost, or the adapter failed: not fresh
        return False
    stamp = robot.state_time()
    return stamp is None or clock.now() - stamp <= wd.stale_robot_state_s


def recover_robot(
    robot: RobotAdapter,
    monitor: SafetyMonitor,
    clock: Clock,
    wd: Watchdogs,
    note: Callable[[str], None] = lambda text: None,
) -> float | None:
    """After a robot stop has been acknowledged: reconnect if the link is gone, then
    wait until the state is fresh, at the rig's rate, for ``device_recovery_s``
    without a break. The seconds waited, or None after ``device_wait_s``."""
    monitor.halter.settled(_halt_budget(wd))  # a halt belongs to its connection
    started = clock.now()
    good_since: float | None = None
    next_reconnect = started
    seen: float | None = None
    arrivals: list[float] = []
    while (now := clock.now()) - started < wd.device_wait_s:
        if not getattr(robot, "connected", True):
            good_since = None
            if now >= next_reconnect:
                _reopen(robot, note)
                next_reconnect = clock.now() + RECONNECT_PAUSE_S
        elif state_fresh(robot, clock, wd):
            stamp = robot.state_time()
            if stamp is not None and stamp != seen:
                seen = stamp
                arrivals.append(now)
            good_since = now if good_since is None else good_since
            if now - good_since >= wd.device_recovery_s and _rate_ok(arrivals, now, wd, robot):
                return now - started
        else:
            good_since = None
            arrivals.clear()
        clock.sleep_until(now + POLL_S)
    return None


def _rate_ok(arrivals: list[float], now: float, wd: Watchdogs, robot: RobotAdapter) -> bool:
    if not _stamps(robot):
        return True
    recent = [t for t in arrivals if t >= now - RATE_WINDOW_S]
    # the poll (every POLL_S) counts at most 1 / POLL_S stamps a second
    return len(recent) / RATE_WINDOW_S >= min(wd.min_robot_state_hz, 0.5 / POLL_S)


def _reopen(robot: RobotAdapter, note: Callable[[str], None]) -> None:
    try:
        robot.close()
        robot.open()
    except DeviceError as exc:
        log.warning("%s: reconnect failed: %s", robot.name, exc)
        return
    note(f"robot {robot.name!r} reconnected")


def _halt_budget(wd: Watchdogs) -> float:
    """Long enough for a halt and its retries to finish or escalate."""
    return wd.halt_timeout_s * (wd.halt_retries + 2) + 0.1


def wait_for_host(
    monitor: SafetyMonitor, clock: Clock, wd: Watchdogs, sensors: tuple[str, ...]
) -> float | None:
    """After ``host_stall``: ``sensors`` delivered fresh data for ``device_recovery_s``
    (on a machine that stays loaded, a perfect schedule may never come back: the
    detectors stay armed instead); the seconds waited, or None after ``device_wait_s``."""
    started = clock.now()
    good_since: float | None = None
    while (now := clock.now()) - started < wd.device_wait_s:
        if all(monitor.fresh(which, now) for which in sensors):
            good_since = now if good_since is None else good_since
            if now - good_since >= wd.device_recovery_s:
                return now - started
        else:
            good_since = None
        clock.sleep_until(now + POLL_S)
    return None
