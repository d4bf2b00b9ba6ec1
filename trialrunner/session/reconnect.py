"""Reconnecting a lost robot, only between attempts.

An adapter that lost its connection (``connected`` False, e.g. ``rosbridge``) refuses
every command until it is reopened; it never reconnects by itself, so nothing can
move the arm mid-attempt after a loss. This session hook reopens it before the next
attempt starts — after the stop has been acknowledged — trying for ``wait_s``; if
the robot does not come back the session ends, resumably.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from trialrunner.devices.base import DeviceError, RobotAdapter
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.session.session import BeforeAttempt, Go

log = logging.getLogger(__name__)

RETRY_S = 1.0


def reconnect_between_attempts(
    robot: RobotAdapter, note: Callable[[str], None], wait_s: float = 10.0
) -> BeforeAttempt:
    """A ``before_attempt`` hook; ``note`` records what happened (the journal)."""

    def hook(trial: PlannedTrial, attempt: int) -> Go:
        if getattr(robot, "connected", True):
            return Go.GO
        deadline = time.monotonic() + wait_s
        while True:
            try:
                robot.close()
                robot.open()
            except DeviceError as exc:
                log.warning("%s: reconnect failed: %s", robot.name, exc)
                if time.monotonic() + RETRY_S > deadline:
                    note(f"robot not reconnected within {wait_s:g} s: {exc}")
                    return Go.END
                time.sleep(RETRY_S)
                continue
            note(f"robot reconnected before trial {trial.index} attempt {attempt}")
            return Go.GO

    return hook
