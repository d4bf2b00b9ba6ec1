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

Who decides what happens between attempts is pluggable through public hooks (the
console, protocol screens and live sinks use them; nothing overrides this class):

* ``before_attempt(trial, attempt) -> Go``: go, run a requested redo first, or end
  (resumably); REDO too when a hook changed what is done (an answer, a stopping rule
  that cut this trial): the session looks again what runs next. Every hook is asked
  in order; the first that does not say GO wins.
  A hook may be asked again for the same attempt (after a stop is acknowledged).
* ``on_redo(trial, attempt, reason)``: a redo attempt is about to be asked for.
* ``after_attempt(trial, result)``: an attempt ended and is journaled.
* ``at_end() -> Go``: every planned trial is done; REDO (after ``request_redo``) runs
  the redo and asks again, END lets the session end (complete, unless a hook called
  ``end_early``: then it ends resumably, without ``session_end``).
* ``on_end(completed)``: the run returns (``completed``: ``session_end`` journaled).

The stop latch has one owner, the safety monitor, and one way to clear it: an
acknowledgement (``Session.acknowledge``), journaled with who gave it. When the
hooks say go while a stop is latched, the stop is put to the ``acknowledge`` hook (the console: the
operator's key; a dry run: the simulated operator); without an acknowledgement the
session ends, resumably, and nothing moves. A stop for a device fault first waits
for the device to recover (``recover``: reopened if need be, fresh data for a
while); a device that does not recover ends the session, resumably, instead of
burning the remaining attempts. Every stop's halt settles first (done, or failed:
``halt_failed``); a robot stop (``robot_connection``, ``halt_failed``) recovers
*after* its acknowledgement: reconnect, then fresh state (``docs/safety.md``, "The
stop lifecycle").

Between attempts the data path records into the session-level recording
(``session-run<N>.mcap``); a stop that latched between attempts is journaled too.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import Any

from trialrunner.engine import AttemptResult, Engine
from trialrunner.errors import SessionError
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, PlannedTrial
from trialrunner.recording.base import (
    NullRecorder,
    Recorder,
    RecorderError,
    RecordTap,
    TappedRecorder,
    Taps,
)
from trialrunner.recording.journal import Attempt, JournalError, SessionState
from trialrunner.recording.store import SessionStore
from trialrunner.types import SafetyStop, StopReason

MANIFEST_FORMAT = "trialrunner.session/1"


def needs_attempt(trial: PlannedTrial, done: list[Attempt]) -> bool:
    """Whether ``trial`` needs another attempt given the attempts already made.

    An attempt a crash or the session's interruption cut off (``interrupted``) is kept,
    is no result, and is always attempted again without using up one of the
    protocol's ``max_attempts``: the software or the session stopped, not the trial."""
    if not done:
        return True
    last = done[-1].outcome
    if last == "interrupted":
        return True
    if last not in trial.repeat.when:
        return False
    used = sum(1 for a in done if a.outcome != "interrupted" and not _host_stall(a, done))
    return used < trial.repeat.max_attempts


FREE_HOST_STALLS = 3  # per trial: an overloaded machine, not the trial, stopped these


def _host_stall(a: Attempt, done: list[Attempt]) -> bool:
    """A host-stall attempt does not use up one of ``max_attempts`` (the first
    ``FREE_HOST_STALLS`` of a trial: a machine that stays overloaded still ends it)."""
    stalls = [x for x in done if x.stop_reason == StopReason.HOST_STALL]
    return a in stalls[:FREE_HOST_STALLS]


class Go(Enum):
    GO = "go"  # run this attempt now
    REDO = "redo"  # a redo was requested: it runs first
    END = "end"  # end the session here (resumably)


BeforeAttempt = Callable[[PlannedTrial, int], Go]
AfterAttempt = Callable[[PlannedTrial, AttemptResult], None]
OnRedo = Callable[[PlannedTrial, int, str], None]
AtEnd = Callable[[], Go]
OnEnd = Callable[[bool], None]
# Who acknowledged a latched stop ("operator", "simulated operator"), or None: not
# acknowledged, end the session (resumably).
Acknowledge = Callable[[SafetyStop], str | None]
# Wait for a faulted device to deliver fresh data again; how long it took, or None.
Recover = Callable[[SafetyStop], float | None]

DEVICE_FAULTS = frozenset(
    {
        StopReason.STALE_FT,
        StopReason.STALE_CAPACITANCE,
        StopReason.FROZEN_FT,
        StopReason.FROZEN_CAPACITANCE,
        StopReason.FT_FAULT,
        StopReason.CAPACITANCE_FAULT,
        StopReason.ROBOT_CONNECTION,
        StopReason.HOST_STALL,
    }
)
# Recovered *after* the acknowledgement: the robot reconnects only once the person (or
# the simulated operator) cleared the stop, then its state must be fresh again.
# After halt_failed too: the person confirmed the hardware stop; the arm's link and
# state must then be sound (a lost link is the usual cause of a failed halt).
AFTER_ACKNOWLEDGEMENT = frozenset({StopReason.ROBOT_CONNECTION, StopReason.HALT_FAILED})
HALT_SETTLE_S = 2.0  # a halt finishes (or escalates) before its stop is put to anyone

SIMULATED_OPERATOR = "simulated operator"
RECURRING_STOPS = 3  # a stop latched again within 1 s of each of 2 acknowledgements


def simulated_operator(stop: SafetyStop) -> str | None:
    """The acknowledgement of a dry run or rehearsal: no person is at risk, and the
    journal says the simulated operator, not a person, cleared the stop."""
    return SIMULATED_OPERATOR


@dataclass
class SessionHooks:
    """The public hooks of a session (see the module docstring); lists, so several
    parts (console, protocol screens, live sinks) can each add theirs."""

    before_attempt: list[BeforeAttempt] = field(default_factory=list)
    after_attempt: list[AfterAttempt] = field(default_factory=list)
    on_redo: list[OnRedo] = field(default_factory=list)
    at_end: list[AtEnd] = field(default_factory=list)
    on_end: list[OnEnd] = field(default_factory=list)

    def decide(self, trial: PlannedTrial, attempt: int) -> Go:
        for hook in self.before_attempt:
            decision = hook(trial, attempt)
            if decision is not Go.GO:
                return decision
        return Go.GO

    def end_decision(self) -> Go:
        for hook in self.at_end:
            decision = hook()
            if decision is not Go.END:
                return decision
        return Go.END


class Session:
    def __init__(
        self,
        store: SessionStore,
        engine: Engine,
        plan: Plan,
        participant: Participant,
        metadata: dict[str, dict[str, str]],
        *,
        hooks: SessionHooks | None = None,
        acknowledge: Acknowledge | None = None,
        recover: Recover | None = None,
        taps: Sequence[RecordTap] = (),
    ) -> None:
        self.store = store
        self.engine = engine
        self.plan = plan
        self.participant = participant
        self.metadata = metadata
        self.hooks = hooks or SessionHooks()
        self.acknowledger = acknowledge
        self.recover = recover
        self.taps = Taps(taps)
        self.results: list[AttemptResult] = []
        self.state = SessionState()
        self.last_index: int | None = None  # the trial index of the last attempt run
        self.ended_early = False
        self._redo: list[tuple[int, str]] = []
        self._session_recorder: Recorder = NullRecorder()

    # ---- what hooks ask -------------------------------------------------------------
    def journal(self, event: str, **fields: Any) -> None:
        """Journal on the session clock: wall time live, simulated time in dry runs."""
        clock = self.engine.clock
        self.store.journal.append(event, time_ns=clock.to_ns(clock.now()), **fields)

    def next_attempt(self, index: int) -> int:
        return self.state.next_attempt(index)

    def done_count(self) -> int:
        """Planned trials that need no further attempt."""
        attempts = self.state.attempts
        return sum(1 for t in self.plan.trials if not needs_attempt(t, attempts.get(t.index, [])))

    def request_redo(self, index: int, reason: str) -> None:
        """The operator redoes a finished trial: a deviation, and one more attempt.
        Idempotent: a trial already waiting for its redo is not scheduled twice."""
        if index in self.pending_redos():
            return
        self.journal("deviation", kind="redo", index=index, reason=reason)
        self._redo.append((index, reason))

    def pending_redos(self) -> list[int]:
        """Trial indices whose requested redo has not run yet, in the order they run."""
        return [index for index, _ in self._redo]

    def cancel_redo(self, index: int, reason: str) -> bool:
        """Withdraw the pending redo of ``index`` (journaled); False if none is pending."""
        pending = [r for r in self._redo if r[0] == index]
        if not pending:
            return False
        self._redo.remove(pending[0])
        self.journal("deviation", kind="redo_cancelled", index=index, reason=reason)
        return True

    def end_early(self) -> None:
        """A hook ends the session here, resumably: no further attempt or step runs, and
        no ``session_end`` is journaled (the session is not complete)."""
        self.ended_early = True

    def acknowledge(self, stop: SafetyStop, by: str) -> bool:
        """Clear the latched ``stop`` because ``by`` acknowledged it; journaled. The
        only place a stop is cleared. False if ``stop`` is no longer the latched one."""
        if not self.engine.monitor.acknowledge(stop):
            return False
        self.engine.publish_safety()  # /safety: nothing latched any more
        self.journal(
            "note", kind="stop_acknowledged", stop_reason=str(stop.reason), by=by,
            text=f"stop acknowledged by the {by}: {stop.detail}",
        )  # fmt: skip
        return True

    # ---- the run ----------------------------------------------------------------------
    def run(self, state: SessionState | None = None) -> list[AttemptResult]:
        """Run every trial still to do (all of them, or what ``state`` leaves); returns
        this run's attempts. Stops early, resumably, if a hook says so."""
        self.state = state or SessionState()
        if self.state.attempts:
            self.last_index = max(self.state.attempts)
        self._open_session_recording()
        try:
            completed = self._run_all()
        finally:
            self._close_session_recording()
        for hook in self.hooks.on_end:
            hook(completed)
        return self.results

    def _open_session_recording(self) -> None:
        try:
            recorder: Recorder = self.store.open_session_recorder(self.engine.clock, self.metadata)
        except (RecorderError, OSError) as exc:
            raise SessionError(f"cannot open the session-level recording: {exc}") from exc
        if self.taps:
            recorder = TappedRecorder(recorder, self.taps, self.engine.clock.now())
        streams = self.engine.streams
        streams.idle_recorder = streams.recorder = recorder
        self._session_recorder = recorder

    def _close_session_recording(self) -> None:
        streams = self.engine.streams
        recorder = self._session_recorder
        streams.idle_recorder = NullRecorder()
        if streams.recorder is recorder:
            streams.recorder = NullRecorder()
        error = _close(recorder)
        if error is not None:
            with contextlib.suppress(JournalError, OSError):
                self.journal("note", kind="recorder_error", text=error)

    def _run_all(self) -> bool:
        for trial in self.plan.trials:
            while True:
                if not self._run_redos():
                    return False
                if not needs_attempt(trial, self.state.attempts.get(trial.index, [])):
                    break
                if self._gated(trial, None) is Go.END:
                    return False
        while True:
            if not self._run_redos():
                return False
            decision = self.hooks.end_decision()
            if self.ended_early:
                return False  # a hook ended it before its last step: not complete
            if decision is not Go.REDO:
                break
        total = sum(len(v) for v in self.state.attempts.values())
        self.journal("session_end", attempts=total)
        return True

    def _run_redos(self) -> bool:
        while self._redo:
            index, reason = self._redo[0]
            decision = self._gated(self.plan.trial(index), reason)
            if decision is Go.END:
                return False
            if decision is Go.GO:
                self._redo.remove((index, reason))
        return True

    def _gated(self, trial: PlannedTrial, redo: str | None) -> Go:
        """Ask the hooks, then run one attempt of ``trial`` if they say go and no stop
        is latched. GO: the attempt ran; REDO: a redo was requested (run it first)."""
        if self.ended_early:
            return Go.END
        attempt = self.state.next_attempt(trial.index)
        if redo is not None:
            for on_redo in self.hooks.on_redo:
                on_redo(trial, attempt, redo)
        cleared_at: list[float] = []  # clock times of the stops cleared before this attempt
        while True:
            decision = self.hooks.decide(trial, attempt)
            if decision is Go.END:
                self.ended_early = True
                return Go.END
            if decision is Go.REDO:
                if redo is None or trial.index not in self.pending_redos():
                    return Go.REDO  # a redo was requested, or this one was cancelled
                continue  # a redo was requested while this redo was offered: keep order
            if self.engine.monitor.stopped is None:
                break
            # a stop is latched (before, or while the hooks decided): nothing moves until
            # it is acknowledged; then the hooks are asked again
            if self._recurs_at_once(cleared_at):
                self.ended_early = True
                return Go.END
            if not self.resolve_stop():
                self.ended_early = True
                return Go.END
        self._run_one(trial, attempt)
        return Go.GO

    def _recurs_at_once(self, cleared_at: list[float]) -> bool:
        """A stop that latches again the moment it was cleared (a recorder that cannot
        write, a fault still there) is not acknowledged over and over: after the third
        time at the same instant the session ends here, resumably, saying why."""
        now = self.engine.clock.now()
        cleared_at.append(now)
        if len(cleared_at) < RECURRING_STOPS or now - cleared_at[-RECURRING_STOPS] > 1.0:
            return False
        stop = self.engine.monitor.stopped
        reason = "" if stop is None else str(stop.reason)
        why = (f"the stop ({reason}) latched again at once after each of "
               f"{RECURRING_STOPS - 1} acknowledgements: fix its cause, then resume")  # fmt: skip
        self.journal("deviation", kind="stop_recurs", stop_reason=reason, reason=why)
        return True

    def resolve_stop(self) -> bool:
        """The latched stop, if any, before anything moves again: journal it if it came
        between attempts, let its halt settle, wait for a faulted sensor (or the host)
        to recover, ask the ``acknowledge`` hook and clear it, then recover a robot
        stop. False: not cleared or not recovered, end (resumably)."""
        stop = self.engine.monitor.stopped
        if stop is None:
            return True
        if not any(r.stop is stop for r in self.results[-1:]):  # latched between attempts
            self.journal(
                "note", kind="stop_between_attempts", stop_reason=str(stop.reason),
                text=stop.detail, t_ns=self.engine.clock.to_ns(stop.t),
            )  # fmt: skip
        # the halt (or its recorded failure) first: it may escalate the stop to halt_failed
        self.engine.monitor.halt_settled(HALT_SETTLE_S)
        stop = self.engine.monitor.stopped or stop
        later = stop.reason in AFTER_ACKNOWLEDGEMENT
        if stop.reason in DEVICE_FAULTS and not later and not self._recovered(stop):
            return False
        by = None if self.acknowledger is None else self.acknowledger(stop)
        if by is None or not self.acknowledge(stop, by):
            return False
        return not later or self._recovered(stop)

    def _recovered(self, stop: SafetyStop) -> bool:
        """Wait for the faulted device (``recover``), journaled; False: it did not."""
        if stop.reason not in DEVICE_FAULTS | AFTER_ACKNOWLEDGEMENT or self.recover is None:
            return True
        waited = self.recover(stop)
        if waited is None:
            self.journal(
                "deviation", kind="device_fault", stop_reason=str(stop.reason),
                reason=f"the device did not recover: {stop.detail}",
            )  # fmt: skip
            return False
        self.journal(
            "note", kind="device_recovered", stop_reason=str(stop.reason),
            text=f"fresh data again after {waited:.1f} s", waited_s=round(waited, 3),
        )  # fmt: skip
        return True

    def _run_one(self, trial: PlannedTrial, attempt: int) -> None:
        result, file = self._attempt(trial, attempt)
        done = Attempt(attempt, result.outcome, str(result.stop_reason), file)
        self.state.attempts.setdefault(trial.index, []).append(done)
        self.last_index = trial.index
        for hook in self.hooks.after_attempt:
            hook(trial, result)

    def _attempt(self, trial: PlannedTrial, attempt: int) -> tuple[AttemptResult, str]:
        file = self.store.attempt_path(trial.index, attempt).name
        if self.store.attempt_path(trial.index, attempt).exists():  # never a fault for it
            raise SessionError(
                f"{file} already exists, but the journal does not know it: nothing was "
                "journaled; check the session folder's journal"
            )
        meta = dict(self.metadata)
        meta["trial"] = {"spec": json.dumps(trial.spec(), sort_keys=True),
                         "attempt": str(attempt)}  # fmt: skip
        try:
            self.journal("trial_start", index=trial.index, attempt=attempt, file=file)
            recorder: Recorder = self.store.open_recorder(
                trial.index, attempt, self.engine.clock, meta
            )
        except (RecorderError, JournalError, OSError) as exc:
            raise self._cannot_record(trial, attempt, file, exc) from exc
        if self.taps:
            recorder = TappedRecorder(recorder, self.taps, self.engine.clock.now())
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
                **({"note": result.note} if result.note else {}),  # why that answer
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
