"""The live session as the operator runs it: ``Session``'s public hooks, wired to the
operator's flow, and a record tap so the live view shows what is being recorded.

Nothing here overrides ``Session``: the flow's readiness prompt is the
``before_attempt`` hook (a redo asked for there runs *before* the next trial), the
last chance to redo the final trial is the ``at_end`` hook, the operator's
acknowledgement of a latched stop is the ``acknowledge`` hook, and ``LiveTap`` is a
``RecordTap``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, Protocol

from trialrunner.engine import AttemptResult
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.session.session import Go, SessionHooks
from trialrunner.types import SafetyStop

__all__ = ["Go", "LiveTap", "OperatorHooks", "operator_hooks"]


class LiveTap:
    """The latest recorded values the engine does not keep itself (read by the UI).
    A ``RecordTap``: called after each message is written, never blocks."""

    def __init__(self) -> None:
        self.ee_x_m: float | None = None
        self.ee_z_m: float | None = None

    def __call__(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if topic == "/ee_pose":
            position = message["pose"]["position"]
            self.ee_x_m, self.ee_z_m = float(position["x"]), float(position["z"])


class OperatorHooks(Protocol):
    """What the operator's flow provides to the session."""

    def gate(self, trial: PlannedTrial, attempt: int) -> Go: ...
    def at_end(self) -> Go: ...
    def attempt_ended(self, trial: PlannedTrial, result: AttemptResult) -> None: ...
    def acknowledge(self, stop: SafetyStop) -> str | None: ...
    def ended(self, completed: bool) -> None: ...


def operator_hooks(flow: OperatorHooks) -> SessionHooks:
    """The session hooks of a console session."""
    return SessionHooks(
        before_attempt=[flow.gate],
        after_attempt=[flow.attempt_ended],
        at_end=[flow.at_end],
        on_end=[flow.ended],
    )
