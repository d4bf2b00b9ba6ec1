"""The live session as the operator runs it: the lead's ``Session`` plus redo, and a
tap on the recorder so the live view shows exactly what is being recorded.

``OperatorSession`` keeps ``Session``'s attempt (journal, recording, repeat policy)
and adds one thing a live session needs: the operator may redo an already finished
trial. A redo is a new attempt of that trial index (every attempt stays on disk),
preceded by a ``deviation`` journal entry that the flow writes with the reason.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any

from trialrunner.engine import AttemptResult, Engine
from trialrunner.participant import Participant
from trialrunner.protocol.plan import Plan, PlannedTrial
from trialrunner.recording.base import Recorder
from trialrunner.session import Progress, Session, Store, needs_attempt


class Go(Enum):
    GO = "go"  # run this attempt now
    REDO = "redo"  # run the redo the flow has set up first
    END = "end"  # end the session here (resumably)


Gate = Callable[[PlannedTrial, int], Go]


class LiveTap:
    """The latest recorded values the engine does not keep itself (read by the UI)."""

    def __init__(self) -> None:
        self.ee_z_m: float | None = None
        self.t: float = 0.0

    def seen(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if topic == "/ee_pose":
            self.ee_z_m = float(message["pose"]["position"]["z"])
            self.t = t


class TapRecorder(Recorder):
    """Forwards every write to the real recorder, then shows it to the tap."""

    def __init__(self, inner: Recorder, tap: LiveTap) -> None:
        self.inner = inner
        self.tap = tap

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.inner.write(topic, t, message)
        self.tap.seen(topic, t, message)

    def flush(self) -> None:
        self.inner.flush()

    def close(self) -> None:
        self.inner.close()


class TapStore:
    """A ``Store`` whose recorders are tapped; everything else is the real store's."""

    def __init__(self, inner: Any, tap: LiveTap) -> None:
        self.inner = inner
        self.tap = tap
        self.manifest: dict[str, Any] = dict(inner.manifest)

    @property
    def journal(self) -> Any:
        return self.inner.journal

    def attempt_path(self, index: int, attempt: int) -> Any:
        return self.inner.attempt_path(index, attempt)

    def open_recorder(
        self, index: int, attempt: int, clock: Any, metadata: dict[str, dict[str, str]]
    ) -> Recorder:
        return TapRecorder(self.inner.open_recorder(index, attempt, clock, metadata), self.tap)


class OperatorSession(Session):
    """``Session`` with operator redo; the gate replaces ``before_attempt``."""

    def __init__(
        self,
        store: Store,
        engine: Engine,
        plan: Plan,
        participant: Participant,
        metadata: dict[str, dict[str, str]],
        *,
        gate: Gate,
        at_end: Callable[[], Go],
        take_redo: Callable[[], int | None],
        after_attempt: Callable[[PlannedTrial, AttemptResult], None] | None = None,
    ) -> None:
        super().__init__(store, engine, plan, participant, metadata, after_attempt=after_attempt)
        self.gate = gate
        self.at_end = at_end
        self.take_redo = take_redo
        self.progress = Progress()
        self.last_index: int | None = None
        self._journal_lock = threading.Lock()

    def journal(self, event: str, **fields: Any) -> None:
        with self._journal_lock:  # the flow and the session share one journal
            super().journal(event, **fields)

    def next_attempt(self, index: int) -> int:
        return len(self.progress.attempts.get(index, [])) + 1

    def done_count(self) -> int:
        """Planned trials that need no further attempt."""
        attempts = self.progress.attempts
        return sum(1 for t in self.plan.trials if not needs_attempt(t, attempts.get(t.index, [])))

    def _next_trial(self) -> PlannedTrial | None:
        redo = self.take_redo()
        if redo is not None:
            return self.plan.trial(redo)
        for trial in self.plan.trials:
            if needs_attempt(trial, self.progress.attempts.get(trial.index, [])):
                return trial
        return None

    def run(self, progress: Progress | None = None) -> list[AttemptResult]:
        """Run every trial still to do (and the operator's redos); returns this run's
        attempts. Ending early leaves the journal resumable (no ``session_end``)."""
        self.progress = progress or Progress()
        while True:
            trial = self._next_trial()
            if trial is None:
                if self.at_end() is Go.REDO:
                    continue
                break
            attempt = self.next_attempt(trial.index)
            decision = self.gate(trial, attempt)
            if decision is Go.REDO:
                continue
            if decision is Go.END:
                self.ended_early = True
                return self.results
            record = self._attempt(trial, attempt)
            self.progress.add(record)
            self.last_index = trial.index
        total = sum(len(v) for v in self.progress.attempts.values())
        self.journal("session_end", attempts=total)
        return self.results
