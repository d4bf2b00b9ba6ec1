"""The session: the plan's trials in order against one engine, every attempt kept.

For each planned trial the session opens one recording per attempt
(``trial-<index>-a<attempt>.mcap``), journals ``trial_start`` before anything moves
and ``trial_end`` after the file is closed, and applies the repeat policy: an
attempt whose outcome is in ``repeat.when`` is tried again, up to
``repeat.max_attempts``. Nothing is discarded: aborted, faulted, force-stopped and
repeated attempts all stay on disk and in the journal.

Resuming re-opens the journal: an attempt that was in progress when the process
died is closed as ``interrupted`` (its partial recording is kept), and the session
continues from there with the same plan, which is re-derived and checked against
the manifest's protocol hash.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from typing import Any

from trialrunner.engine import AttemptResult, Engine
from trialrunner.errors import SessionError
from trialrunner.participant import Participant
from trialrunner.protocol.plan import Plan, PlannedTrial
from trialrunner.recording.base import Recorder, RecorderError
from trialrunner.recording.journal import Attempt, JournalError, SessionState
from trialrunner.recording.store import SessionStore
from trialrunner.types import StopReason

MANIFEST_FORMAT = "trialrunner.session/1"


def needs_attempt(trial: PlannedTrial, done: list[Attempt]) -> bool:
    """Whether ``trial`` needs another attempt given the attempts already made.

    An attempt a crash interrupted is kept but does not use up one of the protocol's
    ``max_attempts``: the software failed, not the trial."""
    if not done:
        return True
    last = done[-1].outcome
    if last not in trial.repeat.when:
        return False
    used = sum(1 for a in done if a.outcome != "interrupted")
    return last == "interrupted" or used < trial.repeat.max_attempts


# Called before each attempt; returning False ends the session (resumably).
BeforeAttempt = Callable[[PlannedTrial, int], bool]
AfterAttempt = Callable[[PlannedTrial, AttemptResult], None]


class Session:
    def __init__(
        self,
        store: SessionStore,
        engine: Engine,
        plan: Plan,
        participant: Participant,
        metadata: dict[str, dict[str, str]],
        *,
        before_attempt: BeforeAttempt | None = None,
        after_attempt: AfterAttempt | None = None,
    ) -> None:
        self.store = store
        self.engine = engine
        self.plan = plan
        self.participant = participant
        self.metadata = metadata
        self.before_attempt = before_attempt
        self.after_attempt = after_attempt
        self.results: list[AttemptResult] = []
        self.ended_early = False
        self._redo: list[tuple[int, str]] = []

    def journal(self, event: str, **fields: Any) -> None:
        """Journal on the session clock: wall time live, simulated time in dry runs."""
        clock = self.engine.clock
        self.store.journal.append(event, time_ns=clock.to_ns(clock.now()), **fields)

    def request_redo(self, index: int, reason: str) -> None:
        """The operator redoes a finished trial: a deviation, and one more attempt."""
        self.journal("deviation", kind="redo", index=index, reason=reason)
        self._redo.append((index, reason))

    def run(self, state: SessionState | None = None) -> list[AttemptResult]:
        """Run every trial still to do (all of them, or what ``state`` leaves); returns
        this run's attempts. Stops early, resumably, if ``before_attempt`` says so."""
        state = state or SessionState()
        for trial in self.plan.trials:
            while True:
                if not self._redos(state):
                    return self.results
                if not needs_attempt(trial, state.attempts.get(trial.index, [])):
                    break
                if not self._one(trial, state):
                    return self.results
        if not self._redos(state):
            return self.results
        total = sum(len(v) for v in state.attempts.values())
        self.journal("session_end", attempts=total)
        return self.results

    def _redos(self, state: SessionState) -> bool:
        while self._redo:
            index, _ = self._redo.pop(0)
            if not self._one(self.plan.trial(index), state):
                return False
        return True

    def _one(self, trial: PlannedTrial, state: SessionState) -> bool:
        attempt = state.next_attempt(trial.index)
        if self.before_attempt is not None and not self.before_attempt(trial, attempt):
            self.ended_early = True
            return False
        result, file = self._attempt(trial, attempt)
        done = Attempt(attempt, result.outcome, str(result.stop_reason), file)
        state.attempts.setdefault(trial.index, []).append(done)
        if self.after_attempt is not None:
            self.after_attempt(trial, result)
        return True

    def _attempt(self, trial: PlannedTrial, attempt: int) -> tuple[AttemptResult, str]:
        file = self.store.attempt_path(trial.index, attempt).name
        meta = dict(self.metadata)
        meta["trial"] = {"spec": json.dumps(trial.spec(), sort_keys=True),
                         "attempt": str(attempt)}  # fmt: skip
        try:
            self.journal("trial_start", index=trial.index, attempt=attempt, file=file)
            self.engine.monitor.clear()
            recorder = self.store.open_recorder(trial.index, attempt, self.engine.clock, meta)
        except (RecorderError, JournalError, OSError) as exc:
            raise self._cannot_record(trial, attempt, file, exc) from exc
        try:
            result = self.engine.run_attempt(trial, attempt, self.participant, recorder)
        finally:
            close_error = _close(recorder)
        if close_error is not None and result.stop_reason is StopReason.COMPLETED:
            # the file could not be finished: the attempt is not safely recorded
            result.outcome, result.stop_reason = "fault", StopReason.RECORDER_ERROR
            result.note = close_error
        self.results.append(result)
        try:
            self.journal(
                "trial_end",
                index=trial.index,
                attempt=attempt,
                outcome=result.outcome,
                stop_reason=str(result.stop_reason),
                answered_by=result.answered_by,
                file=file,
            )
        except (JournalError, OSError) as exc:
            raise self._cannot_record(trial, attempt, file, exc) from exc
        return result, file

    def _cannot_record(
        self, trial: PlannedTrial, attempt: int, file: str, exc: BaseException
    ) -> SessionError:
        """The session's files cannot be written: halt, journal what we can, stop."""
        monitor = self.engine.monitor
        monitor.trip(StopReason.RECORDER_ERROR, monitor.now(), f"cannot record: {exc}")
        with contextlib.suppress(JournalError, OSError):  # the journal may be what failed
            self.journal(
                "trial_end", index=trial.index, attempt=attempt, outcome="fault",
                stop_reason=str(StopReason.RECORDER_ERROR), answered_by="engine", file=file,
            )  # fmt: skip
        return SessionError(
            f"trial {trial.index} attempt {attempt} cannot be recorded ({exc}); the robot is "
            f"halted. Fix the disk or folder, then: trialrunner resume {self.store.dir}"
        )


def _close(recorder: Recorder) -> str | None:
    try:
        recorder.close()
    except RecorderError as exc:
        return str(exc)
    return None
