"""The live session as the operator runs it: the lead's ``Session`` with two operator
hooks, and a tap on the recorder so the live view shows what is being recorded.

``Session`` already journals and records every attempt, applies the repeat policy
and runs redos (``request_redo``: a ``deviation`` entry, then one more attempt of
that trial index). ``OperatorSession`` adds: a redo asked for at the ready prompt
of the next trial runs *before* that trial (not after it), and once every planned
trial is done the operator gets a last chance to redo the final one before
``session_end`` is journaled.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any

from trialrunner.engine import AttemptResult, Engine
from trialrunner.participant import Participant
from trialrunner.protocol.plan import Plan, PlannedTrial
from trialrunner.recording.base import Recorder
from trialrunner.recording.journal import SessionState
from trialrunner.recording.store import SessionStore
from trialrunner.session import Session, needs_attempt


class Go(Enum):
    GO = "go"  # run this attempt now
    REDO = "redo"  # a redo was requested: it runs first
    END = "end"  # end the session here (resumably)


Gate = Callable[[PlannedTrial, int], Go]


class LiveTap:
    """The latest recorded values the engine does not keep itself (read by the UI)."""

    def __init__(self) -> None:
        self.ee_x_m: float | None = None
        self.ee_z_m: float | None = None

    def seen(self, topic: str, message: Mapping[str, Any]) -> None:
        if topic == "/ee_pose":
            position = message["pose"]["position"]
            self.ee_x_m, self.ee_z_m = float(position["x"]), float(position["z"])


class TapRecorder(Recorder):
    """Forwards every write to the attempt's recorder, then shows it to the tap."""

    def __init__(self, inner: Recorder, tap: LiveTap) -> None:
        self.inner = inner
        self.tap = tap

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.inner.write(topic, t, message)
        self.tap.seen(topic, message)

    def flush(self) -> None:
        self.inner.flush()

    def close(self) -> None:
        self.inner.close()


class OperatorSession(Session):
    def __init__(
        self,
        store: SessionStore,
        engine: Engine,
        plan: Plan,
        participant: Participant,
        metadata: dict[str, dict[str, str]],
        *,
        gate: Gate,
        at_end: Callable[[], Go],
        after_attempt: Callable[[PlannedTrial, AttemptResult], None] | None = None,
    ) -> None:
        super().__init__(store, engine, plan, participant, metadata, after_attempt=after_attempt)
        self.gate = gate
        self.at_end = at_end
        self.state = SessionState()
        self.last_index: int | None = None
        self._end_confirmed = False

    # ---- what the flow asks ------------------------------------------------------------
    def next_attempt(self, index: int) -> int:
        return self.state.next_attempt(index)

    def done_count(self) -> int:
        """Planned trials that need no further attempt."""
        attempts = self.state.attempts
        return sum(1 for t in self.plan.trials if not needs_attempt(t, attempts.get(t.index, [])))

    # ---- the hooks into Session.run -------------------------------------------------------
    def run(self, state: SessionState | None = None) -> list[AttemptResult]:
        self.state = state or SessionState()
        if self.state.attempts:
            self.last_index = max(self.state.attempts)
        return super().run(self.state)

    def _one(self, trial: PlannedTrial, state: SessionState) -> bool:
        decision = self.gate(trial, state.next_attempt(trial.index))
        if decision is Go.END:
            self.ended_early = True
            return False
        if decision is Go.REDO:
            return True  # Session.run runs the requested redo first, then asks again
        return self._run_attempt(trial, state)

    def _run_attempt(self, trial: PlannedTrial, state: SessionState) -> bool:
        gate, self.before_attempt = self.before_attempt, None  # the gate has already said go
        try:
            ok = super()._one(trial, state)
        finally:
            self.before_attempt = gate
        self.last_index = trial.index
        self._end_confirmed = False
        return ok

    def _redos(self, state: SessionState) -> bool:
        if not super()._redos(state):
            return False
        while not self._end_confirmed and self.done_count() == len(self.plan.trials):
            if self.at_end() is not Go.REDO:
                self._end_confirmed = True
                break
            if not super()._redos(state):
                return False
        return True
