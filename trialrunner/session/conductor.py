"""What a format ``/2`` session does besides trials, on the session's public hooks.

- Steps (instructions, breaks, questionnaires, measures after a block or the
  session) run before the trial they precede, or at the end; each finished step is
  journaled (``step``), so a resumed session does not repeat it.
- Measures after each attempt of a block's trials (``after_trial``).
- Stopping rules: after each attempt every rule counts the attempts it watches (from
  the session's state, so a resumed session counts the same); a rule that fires is
  journaled as a ``deviation`` naming it, and the trials it cuts (the rest of the
  block, or of the session) are journaled as ``trial_skipped`` with the rule.

Answers come from an ``AnswerSource``: the console (the participant, through the
operator) or the simulated participant in a dry run; the record says which.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from trialrunner.engine import AttemptResult
from trialrunner.inputs.protocol.design import StoppingRule
from trialrunner.inputs.protocol.measures import Item, items
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import Plan, PlannedStep, PlannedTrial
from trialrunner.recording.journal import Attempt
from trialrunner.recording.measures import Asked, MeasuresLog
from trialrunner.session.answers import AnswerSource
from trialrunner.session.session import Go, Session

log = logging.getLogger(__name__)
SKIPPED = "skipped"
NOT_COUNTED = frozenset({"interrupted", SKIPPED})  # a crash or a skip is no result


class Conductor:
    def __init__(
        self, protocol: Protocol, plan: Plan, answers: AnswerSource, measures: MeasuresLog
    ) -> None:
        self.protocol = protocol
        self.plan = plan
        self.answers = answers
        self.measures = measures
        self.session: Session | None = None
        self.success = protocol.success_outcomes()  # every block's question (format /2.1)
        answers.bind(plan)  # simulated answers vary by session and may follow the factors
        self._accounted = False

    def install(self, session: Session) -> None:
        self.session = session
        # steps come before the operator's readiness prompt for the trial they precede
        session.hooks.before_attempt.insert(0, self.before_attempt)
        session.hooks.after_attempt.append(self.after_attempt)
        session.hooks.at_end.append(self.at_end)
        session.hooks.on_end.append(lambda completed: self.measures.close())

    # ---- hooks ----------------------------------------------------------------------
    def before_attempt(self, trial: PlannedTrial, attempt: int) -> Go:
        self._account_for_answers()
        for step in self.plan.steps:
            if step.before <= trial.index and not self._run_step(step):
                return Go.END
        return Go.GO

    def after_attempt(self, trial: PlannedTrial, result: AttemptResult) -> None:
        if trial.after_trial:
            asked = Asked("after_trial", trial.block, trial.index, result.attempt)
            self._ask(trial.after_trial, asked)
        for rule in self.protocol.stopping_rules:
            if self._fires(rule, trial):
                self._stop(rule, trial)

    def at_end(self) -> Go:
        self._account_for_answers()
        for step in self.plan.steps:
            self._run_step(step)  # the operator ending a step early cannot hold the end
        return Go.END

    def _account_for_answers(self) -> None:
        """Once per run: an after-trial answer that an interruption took (the attempt
        ended, the process died or was stopped before the answer was recorded) is
        journaled as missing, with the reason, so the record never just lacks it."""
        if self._accounted:
            return
        self._accounted = True
        session = self._session()
        if not any(session.state.attempts.values()):
            return  # a new session: nothing was asked yet
        entries = session.store.entries()
        answered = {(e.get("index"), e.get("attempt"), e.get("measure")) for e in entries
                    if e["event"] == "measure"
                    or (e["event"] == "note" and e.get("kind") == "measure_missing")}  # fmt: skip
        for trial in self.plan.trials:
            for done in session.state.attempts.get(trial.index, []):
                if done.outcome in NOT_COUNTED or done.outcome == "interrupted":
                    continue  # nothing was asked after a crash or a skip
                for name in trial.after_trial:
                    if (trial.index, done.attempt, name) in answered:
                        continue
                    session.journal("note", kind="measure_missing", index=trial.index,
                                    attempt=done.attempt, measure=name,
                                    text=f"{name!r} after trial {trial.index} attempt "
                                    f"{done.attempt} was not answered: the session was "
                                    "interrupted before the answer was recorded")  # fmt: skip

    # ---- steps and measures -----------------------------------------------------------
    def _run_step(self, step: PlannedStep) -> bool:
        session = self._session()
        if step.id in session.state.steps_done:
            return True
        early = False
        if step.kind in ("instructions", "break"):
            end = self.answers.show(step.kind, step.title, step.text, step.duration_s)
            done, early = end != "end_session", end == "ended_early"
        else:
            done = self._ask(step.measures, Asked(step.id, step.block or ""))
        if not done:
            session.journal("note", kind="step_ended", step=step.id,
                            text=f"the operator ended the session at step {step.id!r}")  # fmt: skip
            return False
        session.journal("step", step=step.id, kind=step.kind, answered_by=self.answers.answered_by,
                        duration_s=step.duration_s, ended_early=early)  # fmt: skip
        session.state.steps_done.add(step.id)
        return True

    def _ask(self, names: Iterable[str], asked: Asked) -> bool:
        for name in names:
            questions: list[Item] = items(name, self.protocol.measures[name])
            values = self.answers.answer(questions, asked)
            if values is None:
                return False
            for q, v in zip(questions, values, strict=True):
                problem = q.check(v)
                if problem is not None:  # an answer source must never record a bad value
                    raise ValueError(f"measure {q.measure}.{q.item}: {v!r} is not {problem}")
            self.measures.record(questions, values, asked, self.answers.answered_by)
        return True

    # ---- stopping rules ---------------------------------------------------------------
    def _watched(self, rule: StoppingRule, trial: PlannedTrial) -> list[PlannedTrial]:
        blocks = set(rule.blocks) or {t.block for t in self.plan.trials if t.kind != "calibration"}
        if trial.block not in blocks:
            return []
        if rule.scope == "block":
            blocks = {trial.block}
        return [t for t in self.plan.trials if t.block in blocks]

    def _counts(self, rule: StoppingRule, attempt: Attempt) -> bool:
        c = rule.count
        if c.stop_reason is not None:
            return attempt.stop_reason == c.stop_reason
        if c.outcome:
            return attempt.outcome in c.outcome
        return attempt.outcome not in self.success

    def _fires(self, rule: StoppingRule, trial: PlannedTrial) -> bool:
        state = self._session().state
        done = [
            a
            for t in self._watched(rule, trial)
            for a in state.attempts.get(t.index, [])
            if a.outcome not in NOT_COUNTED
        ]
        if rule.consecutive:
            run = 0
            for a in done:
                run = run + 1 if self._counts(rule, a) else 0
            return run >= rule.threshold
        return sum(self._counts(rule, a) for a in done) >= rule.threshold

    def _stop(self, rule: StoppingRule, trial: PlannedTrial) -> None:
        session = self._session()
        state = session.state
        later = [
            t
            for t in self.plan.trials
            if t.index > trial.index
            and (rule.scope == "session" or t.block == trial.block)
            and not state.attempts.get(t.index)
        ]
        if not later:
            return
        where = f"block {trial.block!r}" if rule.scope == "block" else "the session"
        session.journal("deviation", kind="stopping_rule", rule=rule.id, scope=rule.scope,
                        index=trial.index, skipped=[t.index for t in later],
                        reason=f"stopping rule {rule.id!r} ended {where} after trial "
                        f"{trial.index}")  # fmt: skip
        log.info("stopping rule %s ends %s after trial %d", rule.id, where, trial.index,
                 extra={"operator": True})  # fmt: skip
        for t in later:
            session.journal("trial_skipped", index=t.index, rule=rule.id)
            state.attempts.setdefault(t.index, []).append(Attempt(0, SKIPPED, SKIPPED, None))

    def _session(self) -> Session:
        assert self.session is not None, "install() the conductor on a session first"
        return self.session


def conduct(
    session: Session,
    protocol: Protocol,
    answers: AnswerSource,
    metadata: dict[str, dict[str, str]],
) -> Conductor | None:
    """Install a conductor on a format /2 session (a /1 plan has nothing for it to do)."""
    plan = session.plan
    if not (plan.steps or protocol.stopping_rules or any(t.after_trial for t in plan.trials)):
        return None
    log_ = MeasuresLog(
        session.store, session.engine.clock, plan.session, metadata, taps=session.taps
    )
    conductor = Conductor(protocol, plan, answers, log_)
    conductor.install(session)
    return conductor
