"""What the operator is asked, and when: the worker-thread side of the console.

Every method here runs in the engine's worker thread and talks to the operator only
through ``Bridge`` prompts, so the terminal has one reader (the UI thread). Before
each attempt the gate shows a latched stop for acknowledgement (the monitor is
cleared only then), any pause or end requested during the trial, then the trial's
instructions and a readiness prompt. After the motion ends, notes marked during the
trial get their text (written to the attempt's ``/events`` and the journal while its
recording is still open), then the protocol's outcome question is asked.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from rich.console import Console, ConsoleOptions, RenderableType, RenderResult
from rich.text import Text

from trialrunner.console.amendments import AMENDMENT, apply_amendments, unanswered
from trialrunner.console.printouts import done_trials
from trialrunner.console.prompts import ENTER, Bridge, Choice, Option, TextEntry
from trialrunner.console.session import Go, LiveTap
from trialrunner.console.status import SessionStatus
from trialrunner.console.view import (
    HIGH,
    KEEP,
    LOW,
    MID,
    SPARE,
    STOP_TITLES,
    Either,
    Part,
    Ranked,
    method_text,
    row,
    stop_detail,
)
from trialrunner.engine import Answer, Engine, OutcomeSource, Scene
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.model import OutcomeQuestion, Protocol
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Workcell
from trialrunner.recording.journal import SessionState
from trialrunner.session.conductor import Conductor
from trialrunner.session.session import Session
from trialrunner.types import CM, SafetyStop, StopReason

NOTE_LEVEL_INFO = 2  # Foxglove Log level
GO_KEY = "g"  # starting a trial takes this key: never Enter, never an answer key
CONFIRM_S = 4.0  # an outcome answer can be undone this long before it is saved


class OperatorFlow:
    def __init__(
        self,
        bridge: Bridge,
        status: SessionStatus,
        engine: Engine,
        protocol: Protocol,
        participant: Participant,
        *,
        simulated: bool,
        workcell: Workcell | None = None,
    ) -> None:
        self.bridge = bridge
        self.workcell = workcell
        self.status = status
        self.engine = engine
        self.protocol = protocol
        self.participant = participant
        self.simulated = simulated
        self.session: Session | None = None
        self.tap = LiveTap()
        self._interrupt_logged = False
        # the operator's last saved answer (index, attempt, outcome): "change" amends it
        self.last_answer: tuple[int, int, str] | None = None
        self.measures: Conductor | None = None  # format /2: the last rating can be changed

    def along(self, trial: PlannedTrial) -> tuple[float, float] | None:
        """Where a dressing trial's pull starts (robot x) and how long it is, in m:
        from ``lead_in_cm`` before the fist to the shoulder, as the engine moves."""
        w = self.workcell
        if w is None or trial.kind == "calibration":
            return None
        start = (w.fist_x_cm - w.lead_in_cm) * CM
        return start, (w.lead_in_cm + self.participant.arm_length_cm) * CM

    # ---- wiring ------------------------------------------------------------------
    def attach(self, session: Session) -> None:
        self.session = session

    def resumed(self, state: SessionState) -> None:
        """A resumed session: the last answer given before the interruption can still
        be changed (``c``), and the progress shown is what was done before."""
        outcomes = {a.outcome for a in self.protocol.outcome_question.answers}
        answered = [(i, a) for i in sorted(state.attempts) for a in state.attempts[i]
                    if a.outcome in outcomes]  # fmt: skip
        if answered:
            index, last = answered[-1]
            self.last_answer = (index, last.attempt, str(last.outcome))
        if self.session is not None:
            self.status.done = done_trials(self.session.plan, state)

    def _journal(self, event: str, **fields: Any) -> None:
        assert self.session is not None, "attach() the session first"
        self.session.journal(event, **fields)

    def _count_done(self) -> None:
        if self.session is not None:
            self.status.done = self.session.done_count()

    def attempt_ended(self, trial: PlannedTrial, result: Any) -> None:
        self.status.running = False
        self.status.trial = trial
        stop = self.engine.monitor.stopped
        ack_now = stop is not None and not self.status.interrupted and self.session is not None
        # the stop is acknowledged before anything else is asked (a rating after it)
        if ack_now and stop is not None and self.session is not None and not self._resolve(stop):
            self.session.end_early()
        if result.answered_by == "operator":
            self.last_answer = (trial.index, result.attempt, result.outcome)
        said = f"trial {trial.index} attempt {result.attempt}: {result.outcome}"
        policy = trial.repeat
        if result.outcome in policy.when and result.attempt >= policy.max_attempts:
            said += f" (no attempts left: the protocol allows {policy.max_attempts}; moving on)"
        self.status.message = said

    # ---- before each attempt -------------------------------------------------------
    def gate(self, trial: PlannedTrial, attempt: int) -> Go:
        """The operator's go for the next attempt (or a redo, or the end)."""
        if self._answer_unanswered():
            return Go.REDO  # answers changed what is done: let the session look again
        self._count_done()
        while True:
            if self.status.interrupted:
                self._journal_interrupted()
                return Go.END
            stop = self.engine.monitor.stopped
            if stop is not None and not self._resolve(stop):
                return Go.END
            if self.status.quit_requested:
                self.status.quit_requested = False
                if self.confirm_end():
                    return Go.END
            if self.status.pause_requested:
                self.status.pause_requested = False
                if self._pause() is Go.END:
                    return Go.END
            self.status.halts_at_go = self.status.halts
            decision = self._ready(trial, attempt)
            if decision is Go.GO and self.engine.monitor.stopped is not None:
                continue  # halted while reading the prompt: acknowledge first
            if decision is Go.END and self.status.interrupted:
                self._journal_interrupted()
            return decision

    def at_end(self) -> Go:
        """Every planned trial is done: a last chance to redo the final one."""
        self._answer_unanswered()
        self._count_done()
        while True:
            if self.status.interrupted:
                return Go.END
            body = Text(f"All {self.status.total} planned trials are done.", style="bold")
            left = self._steps_left()
            title = "Trials done" if left else "Session complete"
            if left:
                body.append(f"\nStill to do before the session is complete: {', '.join(left)}.")
            finish = "go on to the last steps" if left else "end the session and show the summary"
            options = [
                Option(ENTER, "end", finish),
                Option("r", "redo", "redo the last trial (a deviation; you give the reason)"),
                Option("c", "change", "change the last answer (recorded as an amendment)"),
                Option("n", "note", "add a note"),
            ]
            choice = self.bridge.ask(Choice(title, options, body))
            if choice is None or choice == "end":
                return Go.END
            if choice == "note":
                self._note_between()
            elif choice == "change":
                self._amend_last()
            elif choice == "redo" and self._ask_redo():
                return Go.REDO

    def _steps_left(self) -> list[str]:
        """The plan's steps (instructions, breaks, questionnaires) not yet done."""
        session = self.session
        if session is None:
            return []
        done = session.state.steps_done
        return [step.title or step.id for step in session.plan.steps if step.id not in done]

    def ready_prompt(self, trial: PlannedTrial, attempt: int) -> Choice:
        """The trial's instructions and the readiness question."""
        options = [
            Option(GO_KEY, "go", "the participant is ready: START the trial"),
            Option("n", "note", "note", inline=True),
            Option("r", "redo", "redo last trial", inline=True),
            Option("c", "change", "change last answer", inline=True),
            Option("p", "pause", "pause", inline=True),
            Option("q", "quit", "end session", inline=True),
        ]
        hints = {
            ENTER: f"Enter does not start a trial: press {GO_KEY} when the participant is ready"
        }
        return Choice("Ready?", options, self.instructions(trial, attempt), hints=hints)

    def _ready(self, trial: PlannedTrial, attempt: int) -> Go:
        while True:
            choice = self.bridge.ask(self.ready_prompt(trial, attempt))
            if choice is None:
                return Go.END
            if choice == "go":
                return Go.GO
            if choice == "note":
                self._note_between()
            elif choice == "change":
                self._amend_last()
            elif choice == "redo":
                if self._ask_redo():
                    return Go.REDO
            elif choice == "pause":
                if self._pause() is Go.END:
                    return Go.END
            elif choice == "quit" and self.confirm_end():
                return Go.END

    def acknowledge(self, stop: SafetyStop) -> str | None:
        """The session's ``acknowledge`` hook: "operator" once the operator pressed the
        acknowledge key (the session then clears the stop), None to end instead."""
        if not self._ask_acknowledge(stop):
            return None
        self.status.message = f"stop acknowledged ({STOP_TITLES.get(stop.reason, stop.reason)})"
        return "operator"

    def typed_answer(self, question: str) -> str | None:
        """A line the operator types in answer to ``question`` (its last line is the
        prompt's title, the rest its body); None if they press Esc or the session ends.
        The ``Prompt`` of ``session/person.py``: what the answer means is decided there."""
        *context, ask = question.rstrip().split("\n")
        self.status.message = context[0] if context else ask
        body = Text("\n".join(context), style="bold") if context else None
        return self.bridge.ask(TextEntry(ask, body))

    def _resolve(self, stop: SafetyStop) -> bool:
        """The latched stop stays until the operator acknowledges it: the session waits
        for a faulted device to recover, asks ``acknowledge`` (the prompt), clears the
        latch and journals who cleared it, and when."""
        assert self.session is not None, "attach() the session first"
        title = STOP_TITLES.get(stop.reason, str(stop.reason))
        self.status.message = f"{title}: the robot is halted; checking the devices"
        return self.session.resolve_stop()

    def _ask_acknowledge(self, stop: SafetyStop) -> bool:
        title = STOP_TITLES.get(stop.reason, str(stop.reason))
        # the devices were checked (a faulted one has recovered): say so, not "checking"
        self.status.message = f"{title}: the robot is halted; acknowledge when all is safe"
        body = Text.assemble(
            ("The robot is halted and the stop is latched: ", "bold"),
            title,
            "\n",
            "Check the participant, the garment and the robot before going on.",
        )
        options = [
            Option("a", "ack", "acknowledge: all is safe, clear the stop"),
            Option("q", "quit", "end the session"),
        ]
        while True:
            choice = self.bridge.ask(Choice("Acknowledge the stop", options, body))
            if choice is None:
                return False
            if choice == "ack":
                return True
            if self.confirm_end():
                return False

    def _pause(self) -> Go:
        began = time.monotonic()  # the wall time it lasted (a rehearsal clock stands still)
        self._journal("note", kind="pause", text="session paused between trials")
        try:
            return self._paused(began)
        finally:
            self._journal(
                "note",
                kind="pause_end",
                text="session continued" if not self.status.interrupted else "interrupted",
                paused_s=round(time.monotonic() - began, 3),
            )

    def _paused(self, began: float) -> Go:
        while True:
            options = [
                Option("p", "resume", "continue"),
                Option(ENTER, "resume", "continue"),
                Option("n", "note", "add a note"),
                Option("q", "quit", "end the session"),
            ]
            body = Since("PAUSED between trials. The robot is holding still. Paused for", began)
            choice = self.bridge.ask(Choice("Paused", options, body))
            if choice is None:
                return Go.END
            if choice == "resume":
                return Go.GO
            if choice == "note":
                self._note_between()
            elif choice == "quit" and self.confirm_end():
                return Go.END

    def confirm_end(self) -> bool:
        remaining = self.status.total - self.status.done
        body = Text(
            f"End the session now? {remaining} planned trial(s) have not run. The session "
            "stays resumable (trialrunner resume).",
            style="bold",
        )
        options = [Option("y", "yes", "yes, end the session"), Option("n", "no", "no, go on")]
        if self.bridge.ask(Choice("End the session?", options, body)) != "yes":
            return False
        reason = self.bridge.ask(TextEntry("Why end early? (recorded as a deviation)"))
        if reason is None and not self.status.interrupted:
            self.status.message = "end of session cancelled (Esc)"
            return False
        self._journal(
            "deviation", kind="end_early", reason=reason or "(no reason given)", remaining=remaining
        )
        return True

    def ended(self, completed: bool) -> None:
        """The session's ``on_end`` hook: an interruption is journaled wherever it came
        (a rating, a questionnaire, the last screen), not only at a ready prompt."""
        if not completed and self.status.interrupted and self.session is not None:
            self._journal_interrupted()

    def _journal_interrupted(self) -> None:
        if self._interrupt_logged:
            return
        self._interrupt_logged = True
        self._journal(
            "deviation",
            kind="interrupted",
            reason=self.status.interrupt_reason or "the session was interrupted",
            remaining=self.status.total - self.status.done,
        )

    def _ask_redo(self) -> bool:
        session = self.session
        assert session is not None
        index = session.last_index
        if index is None:
            self.status.message = "nothing to redo yet: no trial has run in this session"
            return False
        if index in session.pending_redos():
            return self._pending_redo(index)
        trial = session.plan.trial(index)
        attempt = session.next_attempt(index)
        reason = self.bridge.ask(
            TextEntry(
                f"Redo trial {index} ({method_text(trial.method, trial.law)}, "
                f"{trial.start_height_cm:g} cm) as attempt {attempt}: why?"
            )
        )
        if reason is None:
            self.status.message = "redo cancelled"
            return False
        session.request_redo(index, reason)
        self.status.message = f"redo of trial {index} next (attempt {attempt})"
        return True

    def _pending_redo(self, index: int) -> bool:
        """``r`` again: the redo is scheduled once; here it can be cancelled."""
        session = self.session
        assert session is not None
        body = Text(f"A redo of trial {index} is already scheduled (it runs next).", "bold")
        options = [Option(ENTER, "keep", "keep it (one redo)"),
                   Option("x", "cancel", "cancel the redo (you give the reason)")]  # fmt: skip
        if self.bridge.ask(Choice("Redo already scheduled", options, body)) != "cancel":
            self.status.message = f"one redo of trial {index} stays scheduled"
            return False
        reason = self.bridge.ask(TextEntry(f"Why cancel the redo of trial {index}?"))
        if reason is None:
            self.status.message = "the redo stays scheduled"
            return False
        session.cancel_redo(index, reason)
        self.status.message = f"redo of trial {index} cancelled"
        return True  # the session looks again at what runs next

    def _note_between(self) -> None:
        text = self.bridge.ask(TextEntry("Note (journaled with the time):"))
        if text is None:
            if not self.status.interrupted:
                self.status.message = "note not saved (Esc)"
            return
        t = self.engine.clock.now()
        self._journal("note", text=text, t_ns=self.engine.clock.to_ns(t), during_trial=False)
        self.status.message = "note saved"

    # ---- after the motion, before the outcome --------------------------------------------
    def after_motion(self) -> None:
        """Notes marked during the attempt: their text, into the recording and journal."""
        marks = self.status.take_marks()
        session = self.session
        assert session is not None
        trial, attempt = self.status.trial, self.status.attempt
        index = trial.index if trial is not None else None
        file = session.store.attempt_path(index, attempt).name if index is not None else None
        for i, t in enumerate(marks, start=1):
            at = t - self.status.started_t
            text = self.bridge.ask(
                TextEntry(f"Note {i} of {len(marks)}, marked {at:.1f} s into the attempt:")
            )
            text = text or "(note marked during the trial; no text entered)"
            self.engine.streams.event(t, NOTE_LEVEL_INFO, "note", text)
            self._journal(
                "note",
                text=text,
                t_ns=self.engine.clock.to_ns(t),
                during_trial=True,
                index=index,
                attempt=attempt,
                file=file,
            )

    def _answer_unanswered(self) -> bool:
        """On resume: attempts that ran to the end but whose outcome question a Ctrl-C
        cut off are asked now (journaled as amendments), instead of being repeated
        with the participant. True if any answer was given."""
        session = self.session
        if session is None or self.status.interrupted:
            return False
        given = False
        for index, done in unanswered(session.state):
            q = self._question(index)
            options = [Option(a.key, a.outcome, a.label) for a in q.answers]
            options.append(Option(ENTER, "", "not now: run the trial again instead"))
            body = Text(
                f"Trial {index} attempt {done.attempt} ran to the end, but the session was "
                "interrupted before its outcome was answered.",
                style="bold",
            )
            answer = self.bridge.ask(Choice(f"{q.prompt} (trial {index})", options, body))
            if not answer:
                continue
            self._journal(
                "deviation", kind=AMENDMENT, index=index, attempt=done.attempt,
                field="outcome", original=done.outcome, amended=answer, answered_by="operator",
                reason="answered on resume: the session was interrupted at the outcome question",
            )  # fmt: skip
            amended = {"kind": AMENDMENT, "index": index, "attempt": done.attempt}
            session.state.deviations.append({**amended, "amended": answer})
            apply_amendments(session.state)
            self.last_answer = (index, done.attempt, answer)
            self.status.message = f"trial {index} attempt {done.attempt}: {answer}"
            given = True
        return given

    # ---- the outcome question -------------------------------------------------------------
    def ask_outcome(
        self, trial: PlannedTrial, attempt: int, suggestion: str | None, truth: str | None
    ) -> Answer:
        q = trial.question or self.protocol.outcome_question  # a block's own (format /2.1)
        options = [Option(a.key, a.outcome, a.label) for a in q.answers]
        marked: dict[str, str] = {}
        stop = self.engine.monitor.stopped
        if suggestion is not None:
            why = "force stop" if stop and stop.reason is StopReason.FORCE_LIMIT else "the data"
            marked[suggestion] = f"suggested by the data ({why})"
        body = self._attempt_summary(trial, attempt, truth)
        cut = "the session was interrupted before the outcome was saved"
        interrupted = Answer("interrupted", "engine", cut)
        while True:
            answer = self.bridge.ask(Choice(q.prompt, options, body, marked))
            if answer is None:
                return interrupted  # nobody answered: say so (asked again on resume)
            against = self._against_data(answer, stop)
            if against is None:
                continue
            confirmed = self._confirmed(trial, attempt, answer)
            if confirmed is None:
                return interrupted
            if confirmed:
                break
        note = "" if suggestion is None else f"data suggested {suggestion}"
        if against:
            note = f"{note}; {against}" if note else against
        return Answer(answer, "operator", note)

    def _against_data(self, answer: str, stop: SafetyStop | None) -> str | None:
        """A success answer after a stop contradicts the data: the operator confirms it
        with a reason ("" when nothing contradicts; None: answer again)."""
        if stop is None or answer not in self.protocol.success_outcomes():
            return ""
        limit = self.engine.monitor.force_limit_n
        said = f"STOPPED: {stop_detail(stop, limit)}"
        body = Text(f"You answered {self._label(answer)!r}, but the robot {said}.", "bold")
        options = [Option("y", "yes", "yes, record it anyway (you give the reason)"),
                   Option(ENTER, "no", "no, answer again")]  # fmt: skip
        if self.bridge.ask(Choice("The answer contradicts the data", options, body)) != "yes":
            return None
        reason = self.bridge.ask(TextEntry(f"Why {answer!r} although the robot {said}?"))
        if reason is None:
            return None
        return f"answered {answer} although the robot {said}: {reason}"

    def _confirmed(self, trial: PlannedTrial, attempt: int, answer: str) -> bool | None:
        """A short window to undo a mistyped answer before it is saved (saved when it
        passes, or at once with Enter). None: interrupted in the window, nothing saved
        (the question is asked again on resume)."""
        label = self._label(answer, trial.index)
        body = Text(f"Trial {trial.index} attempt {attempt}: you answered {label!r}.", "bold")
        options = [
            Option(ENTER, "save", "save it now"),
            Option("u", "undo", "undo: answer again"),
        ]
        choice = self.bridge.ask(
            Choice("Save this answer?", options, body, auto=("saved", CONFIRM_S))
        )
        if choice is None:
            return None
        if choice == "undo":
            self.status.message = "answer undone: answer again"
            return False
        return True

    def _question(self, index: int) -> OutcomeQuestion:
        """The outcome question of trial ``index``: its block's own, or the protocol's."""
        plan = self.session.plan if self.session is not None else None
        if plan is not None and 1 <= index <= len(plan.trials):
            return plan.trial(index).question or self.protocol.outcome_question
        return self.protocol.outcome_question

    def _label(self, outcome: str, index: int = 0) -> str:
        for a in self._question(index).answers:
            if a.outcome == outcome:
                return f"{a.label} ({outcome})" if a.label != outcome else outcome
        return outcome

    def _amend_last(self) -> None:
        """Change the last saved outcome, or the last rating or questionnaire."""
        label = None if self.measures is None else self.measures.last_measure_label()
        if label is not None:
            options = [Option("m", "measure", f"the answers to {label}")]
            if self.last_answer is not None:
                index, attempt, _ = self.last_answer
                said = f"the outcome of trial {index} attempt {attempt}"
                options.insert(0, Option("o", "outcome", said))
            options.append(Option(ENTER, "none", "nothing: go back"))
            which = self.bridge.ask(Choice("Change which answer?", options))
            if which == "measure" and self.measures is not None:
                self.status.message = self.measures.amend_last_measure(self._why)
                return
            if which != "outcome":
                self.status.message = "nothing changed"
                return
        self._amend_outcome()

    def _why(self, title: str) -> str | None:
        return self.bridge.ask(TextEntry(title))

    def _amend_outcome(self) -> None:
        """Change the last saved answer: an amendment in the journal; the original
        answer stays in the journal and the recording."""
        if self.last_answer is None:
            self.status.message = "no answer to change yet in this run"
            return
        index, attempt, original = self.last_answer
        q = self._question(index)
        options = [Option(a.key, a.outcome, a.label) for a in q.answers]
        options.append(Option(ENTER, original, "keep the saved answer"))
        body = Text(
            f"Trial {index} attempt {attempt} was saved as {self._label(original, index)!r}."
        )
        new = self.bridge.ask(Choice("Change the answer to", options, body))
        if new is None or new == original:
            self.status.message = "answer not changed"
            return
        reason = self.bridge.ask(TextEntry(f"Why change {original!r} to {new!r}?"))
        if reason is None:
            self.status.message = "answer not changed"
            return
        self._journal(
            "deviation", kind=AMENDMENT, index=index, attempt=attempt, field="outcome",
            original=original, amended=new, reason=reason, answered_by="operator",
        )  # fmt: skip
        if self.session is not None:  # the end table shows it, as the summary does
            self.session.state.deviations.append(
                {"kind": AMENDMENT, "index": index, "attempt": attempt, "amended": new}
            )
        self.last_answer = (index, attempt, new)
        self.status.message = f"trial {index} attempt {attempt}: answer changed to {new}"

    def _attempt_summary(
        self, trial: PlannedTrial, attempt: int, truth: str | None
    ) -> RenderableType:
        streams = self.engine.streams
        stop = self.engine.monitor.stopped
        elapsed = self.engine.clock.now() - self.status.started_t
        limit = self.engine.monitor.force_limit_n
        how = "ran to the end" if stop is None else f"was STOPPED: {stop_detail(stop, limit)}"
        parts: list[Part] = [
            (Text(f"Trial {trial.index} attempt {attempt} {how}.", style="bold"), KEEP),
            (Text(f"peak |F| {streams.peak_force_n:.1f} N · {len(streams.live.contacts)} "
                  f"contact(s) · {elapsed:.1f} s"), HIGH),
        ]  # fmt: skip
        if self.simulated and truth is not None:
            parts.append((Text(f"(simulated rig: the simulator's ground truth is {truth!r})"), LOW))
        return Ranked(parts)

    # ---- the readiness screen -----------------------------------------------------------------
    def instructions(self, trial: PlannedTrial, attempt: int) -> Ranked:
        """What to set up, most important first: trial, method and start height are
        never dropped on a small terminal; fist height and arm motion go last."""
        redo = attempt > 1
        num = (f"Next: trial {trial.index} of {self.status.total}", "bold")
        rest = (f" · attempt {attempt}", (" · REPEAT" if redo else "", "bold"))
        long = Text.assemble(num, f" · block {trial.block} ({trial.kind})", *rest)
        short = Text.assemble(num, *rest)  # a narrow terminal: without the block
        parts: list[Part] = [(Either(long, short), KEEP)]
        p = self.protocol
        if trial.kind == "calibration" and trial.sweep is not None:
            sw = trial.sweep
            sweep = (f"at {trial.location_cm:g} cm from the fist: descend to contact, rise "
                     f"{sw.rise_cm:g} cm at {sw.speed_cm_s:g} cm/s, descend")  # fmt: skip
            parts.append((row("Sweep", sweep), KEEP))
        else:
            parts.append((row("Method", method_text(trial.method, trial.law)), KEEP))
            parts.append(
                (row("Start height", f"{trial.start_height_cm:g} cm above the fist"), KEEP)
            )
            if trial.factors:
                parts.append((row("Factors", factors_text(trial.factors)), HIGH))
            garment = trial.garment or "-"
            if trial.garment in p.garments and p.garments[trial.garment].description:
                garment += f": {p.garments[trial.garment].description}"
            parts.append((row("Garment", garment), MID))
            if trial.clothing:
                parts.append((row("Clothing", trial.clothing), MID))
            m = trial.motion
            motion = (
                "keep still"
                if m.profile == "static"
                else (f"{m.profile.replace('_', ' ')} within ±{m.amplitude_cm:g} cm")
            )
            parts.append((row("Arm motion", motion), HIGH))
        fist = f"show the fist at {self.participant.fist_height_cm:g} cm (top of the fist)"
        parts.append((row("Fist height", Text(fist, style="bold")), HIGH))
        if trial.instructions.strip():
            parts.append((Text(" ".join(trial.instructions.split()), style="italic"), SPARE))
        return Ranked(parts)


def factors_text(factors: Mapping[str, Any]) -> str:
    """A format /2 trial's factor values in words: "distance 10 · speed 5 · side right"."""
    return " · ".join(f"{name} {value:g}" if isinstance(value, float) else f"{name} {value}"
                      for name, value in factors.items())  # fmt: skip


class Since:
    """A line that says how long since ``began`` (monotonic), as of each redraw."""

    def __init__(self, text: str, began: float) -> None:
        self.text = text
        self.began = began

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        minutes, seconds = divmod(int(time.monotonic() - self.began), 60)
        yield Text(f"{self.text} {minutes}:{seconds:02d}", style="bold")


class ConsoleOutcomes(OutcomeSource):
    """The operator answers the outcome question (``answered_by`` = "operator")."""

    def __init__(self) -> None:
        self.flow: OperatorFlow | None = None

    def ask(
        self, trial: PlannedTrial, attempt: int, suggestion: str | None, truth: str | None
    ) -> Answer:
        assert self.flow is not None, "wire the flow first"
        return self.flow.ask_outcome(trial, attempt, suggestion, truth)


class ConsoleScene(Scene):
    """Wraps the rig's scene: marks the attempt running, and collects note texts once
    the motion has ended (the attempt's recording is still open then)."""

    def __init__(self, inner: Scene, status: SessionStatus) -> None:
        self.inner = inner
        self.status = status
        self.flow: OperatorFlow | None = None

    def begin_trial(self, trial: PlannedTrial, attempt: int) -> None:
        self.status.trial, self.status.attempt = trial, attempt
        self.status.message = ""  # the last trial's news does not belong on this one
        if self.flow is not None:
            engine = self.flow.engine
            st = self.status
            if st.interrupted:  # interrupted between the "go" and here: nothing moves
                engine.interrupt("the session was interrupted as the attempt started")
            repace = getattr(engine.clock, "repace", None)
            if repace is not None:  # a rehearsal clock: this trial runs at the set pace
                repace()
            self.status.started_t = engine.clock.now()
            self.status.along = self.flow.along(trial)
        self.status.running = True
        self.inner.begin_trial(trial, attempt)

    def end_trial(self) -> str | None:
        if self.flow is not None:
            self.flow.after_motion()
        return self.inner.end_trial()

    def truth(self) -> dict[str, Any] | None:
        return self.inner.truth()
