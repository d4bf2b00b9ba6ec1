"""Reconnecting a lost robot, only between attempts and never before a stop is cleared.

An adapter that lost its connection (``connected`` False, e.g. ``rosbridge``) refuses
every command until it is reopened; it never reconnects by itself, so nothing can
move the arm mid-attempt after a loss. A loss that stopped an attempt is recovered
by the session after the stop's acknowledgement (``robot_recovery.recover_robot``:
halt settled → acknowledgement → reconnect → fresh state). This ``before_attempt``
hook covers a link lost while nothing was latched (between attempts): it reconnects
and waits for fresh state the same way, and does nothing while a stop is latched
(the session resolves that stop first, then asks the hooks again). If the robot
does not come back within ``watchdogs.device_wait_s`` the session ends, resumably.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from trialrunner.clock import Clock
from trialrunner.devices.base import RobotAdapter
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Watchdogs
from trialrunner.safety import SafetyMonitor
from trialrunner.session.robot_recovery import recover_robot
from trialrunner.session.session import BeforeAttempt, Go

log = logging.getLogger(__name__)


def reconnect_between_attempts(
    robot: RobotAdapter,
    note: Callable[[str], None],
    monitor: SafetyMonitor,
    clock: Clock,
    watchdogs: Watchdogs,
) -> BeforeAttempt:
    """A ``before_attempt`` hook; ``note`` records what happened (the journal)."""

    def hook(trial: PlannedTrial, attempt: int) -> Go:
        if getattr(robot, "connected", True) or monitor.stopped is not None:
            return Go.GO  # connected, or a stop to resolve first (then asked again)
        waited = recover_robot(robot, monitor, clock, watchdogs, note)
        if waited is None:
            note(f"robot not reconnected within {watchdogs.device_wait_s:g} s")
            return Go.END
        note(f"robot back with fresh state before trial {trial.index} attempt {attempt} "
             f"after {waited:.1f} s")  # fmt: skip
        return Go.GO

    return hook
