"""What a format ``/2`` session does besides trials, on the session's public hooks.

- Steps (instructions, breaks, questionnaires, measures after a block or the
  session) run before the trial they precede, or at the end; each finished step is
  journaled (``step``), so a resumed session does not repeat it.
- Measures after each attempt of a block's trials (``after_trial``). A measure is
  saved whole once answered; an item declined or left is journaled as
  ``measure_missing`` with the reason. Before anything else runs (each attempt, the
  end) every after-trial measure of an attempt already made that is neither
  answered nor missing (a Ctrl-C cut it off) is asked, so a resumed session asks it.
- The session is complete only after its last step: the operator ending the session
  at a step (or at the last questionnaire) ends it resumably, and that step is
  asked again on resume.
- Stopping rules: after each attempt every rule counts the attempts it watches (from
  the session's state, so a resumed session counts the same); a rule that fires is
  journaled as a ``deviation`` naming it, and the trials it cuts (the rest of the
  block, or of the session) are journaled as ``trial_skipped`` with the rule. A
  resumed session first counts after the last attempt the earlier run made (a
  Ctrl-C at its rating cut the count off), so the rule fires at the same trial.

Answers come from an ``AnswerSource``: the console (the participant, through the
operator) or the simulated participant in a dry run; the record says which.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable

from trialrunner.engine import AttemptResult
from trialrunner.inputs.protocol.design import StoppingRule
from trialrunner.inputs.protocol.measures import Item, items
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import Plan, PlannedStep, PlannedTrial
from trialrunner.recording.journal import Attempt, JournalError
from trialrunner.recording.measures import Asked, MeasuresLog, Value
from trialrunner.session.answers import AnswerSource, Missing
from trialrunner.session.session import Go, Session, needs_attempt
from trialrunner.types import StopReason

log = logging.getLogger(__name__)
SKIPPED = "skipped"
CRASHED = "interrupted"  # outcome and stop reason of an attempt the process died in
NOT_COUNTED = frozenset({"interrupted", SKIPPED})  # a crash or a skip is no result
# (outcome, stop reason) of an attempt whose motion was cut off, by the process dying or
# by the session's interruption (``Engine.interrupt``): no answers are asked for it
CUT_OFF = frozenset({(CRASHED, CRASHED), (CRASHED, "operator")})


def rule_fires(rule: StoppingRule, done: list[Attempt], success: frozenset[str]) -> bool:
    """Whether ``rule`` fires on the attempts ``done`` (in order) of the trials it
    watches. A crash or a skip is no result, and neither is a stop this machine caused
    (``host_stall``: an overloaded host, not the participant or the trial), unless the
    rule counts that reason by name."""
    c = rule.count

    def counted(a: Attempt) -> bool:
        if c.stop_reason is not None:
            return a.stop_reason == c.stop_reason
        if c.outcome:
            return a.outcome in c.outcome
        return a.outcome not in success

    machine = c.stop_reason != StopReason.HOST_STALL  # a host stall is not counted
    results = [a for a in done if a.outcome not in NOT_COUNTED
               and not (machine and a.stop_reason == StopReason.HOST_STALL)]  # fmt: skip
    if rule.consecutive:
        run = 0
        for a in results:
            run = run + 1 if counted(a) else 0
        return run >= rule.threshold
    return sum(map(counted, results)) >= rule.threshold


class Conductor:
    def __init__(
        self, protocol: Protocol, plan: Plan, answers: AnswerSource, measures: MeasuresLog
    ) -> None:
        self.protocol = protocol
        self.plan = plan
        self.answers = answers
        self.measures = measures
        self.session: Session | None = None
        self._counted = False  # the rules after the earlier run's last attempt (resume)
        self.success = protocol.success_outcomes()  # every block's question (format /2.1)
        answers.bind(plan)  # simulated answers vary by session and may follow the factors
        # the last measure saved in this run (what "change the last answer" can amend)
        self.last_measure: tuple[list[Item], list[Value | Missing], Asked] | None = None

    def install(self, session: Session) -> None:
        self.session = session
        # steps come before the operator's readiness prompt for the trial they precede
        session.hooks.before_attempt.insert(0, self.before_attempt)
        session.hooks.after_attempt.append(self.after_attempt)
        session.hooks.at_end.append(self.at_end)
        session.hooks.on_end.append(lambda completed: self.measures.close())

    # ---- hooks ----------------------------------------------------------------------
    def before_attempt(self, trial: PlannedTrial, attempt: int) -> Go:
        if not self._ask_left_over():
            return Go.END
        if self._count_earlier_run() and not needs_attempt(trial, self._attempts(trial)):
            return Go.REDO  # a rule cut this trial: the session looks again what runs next
        for step in self.plan.steps:
            if step.before <= trial.index and not self._run_step(step):
                return Go.END
        return Go.GO

    def after_attempt(self, trial: PlannedTrial, result: AttemptResult) -> None:
        session = self._session()
        cut_off = (result.outcome, str(result.stop_reason)) in CUT_OFF  # nothing to rate
        if trial.after_trial and not session.ended_early and not cut_off:  # ending: on resume
            asked = Asked("after_trial", trial.block, trial.index, result.attempt)
            if not self._ask(trial.after_trial, asked):
                session.end_early()
        for rule in self.protocol.stopping_rules:
            if self._fires(rule, trial):
                self._stop(rule, trial)

    def at_end(self) -> Go:
        """The steps after the last trial: the session is complete only once every one
        has run; the operator ending at one ends the session here, resumably."""
        session = self._session()
        if session.ended_early or not self._ask_left_over():
            session.end_early()
            return Go.END
        for step in self.plan.steps:
            if not self._run_step(step):
                session.end_early()
                break
        return Go.END

    # ---- steps and measures -----------------------------------------------------------
    def _run_step(self, step: PlannedStep) -> bool:
        session = self._session()
        if step.id in session.state.steps_done:
            return True
        early = False
        self.answers.shown_s = None
        if step.kind in ("instructions", "break"):
            end = self.answers.show(step.kind, step.title, step.text, step.duration_s)
            done, early = end != "end_session", end == "ended_early"
        else:
            done = self._ask(step.measures, Asked(step.id, step.block or ""))
        if not done:
            session.journal("note", kind="step_ended", step=step.id,
                            text=f"the session ended at step {step.id!r}; it is asked "
                            "again on resume")  # fmt: skip
            return False
        # what happened: the time on screen (a dry run does not wait: the planned time)
        shown = self.answers.shown_s
        took = step.duration_s if shown is None else round(shown, 3)
        session.journal("step", step=step.id, kind=step.kind, answered_by=self.answers.answered_by,
                        duration_s=took, planned_s=step.duration_s,
                        ended_early=early)  # fmt: skip
        session.state.steps_done.add(step.id)
        return True

    def _ask_left_over(self) -> bool:
        """The after-trial measures of attempts already made that were neither answered
        nor journaled missing (a Ctrl-C cut them off): asked now, before anything else
        runs. False: the operator ended the session here."""
        state = self._session().state
        for trial in self.plan.trials:
            if not trial.after_trial:
                continue
            for a in state.attempts.get(trial.index, []):
                if a.attempt == 0 or (a.outcome, a.stop_reason) in CUT_OFF:
                    continue  # skipped by a rule, or cut off during the motion
                asked = Asked("after_trial", trial.block, trial.index, a.attempt, late=True)
                if not self._ask(trial.after_trial, asked):
                    return False
        return True

    def _ask(self, names: Iterable[str], asked: Asked) -> bool:
        state = self._session().state
        for name in names:
            questions: list[Item] = [
                q for q in items(name, self.protocol.measures[name])
                if _key(asked, q) not in state.measured
            ]  # fmt: skip
            if not questions:
                continue  # answered (or journaled missing) before
            values = self.answers.answer(questions, asked)
            if values is None:
                return False
            for q, v in zip(questions, values, strict=True):
                problem = None if isinstance(v, Missing) else q.check(v)
                if problem is not None:  # an answer source must never record a bad value
                    raise ValueError(f"measure {q.measure}.{q.item}: {v!r} is not {problem}")
            self._record(questions, values, asked)
            state.measured.update(_key(asked, q) for q in questions)
        return True

    def _record(self, questions: list[Item], values: list[Value | Missing], asked: Asked) -> None:
        pairs = zip(questions, values, strict=True)
        given = [(q, v) for q, v in pairs if not isinstance(v, Missing)]
        if given:
            self.measures.record([q for q, _ in given], [v for _, v in given], asked,
                                 self.answers.answered_by)  # fmt: skip
        self.last_measure = (questions, list(values), asked)
        session = self._session()
        for q, v in zip(questions, values, strict=True):
            if isinstance(v, Missing):
                session.journal("measure_missing", session=self.plan.session, block=asked.block,
                                index=asked.index, attempt=asked.attempt, step=asked.step,
                                measure=q.measure, item=q.item, reason=v.reason,
                                answered_by=self.answers.answered_by)  # fmt: skip

    def last_measure_label(self) -> str | None:
        """What the last saved measure was, in words (None: none yet). A resumed
        session finds it in the journal, so it can be changed after a resume too."""
        if self.last_measure is None:
            self.last_measure = self._recalled()
        if self.last_measure is None:
            return None
        questions, _, asked = self.last_measure
        after = f" after trial {asked.index} attempt {asked.attempt}" if asked.index else ""
        return f"{questions[0].measure}{after}"

    def _recalled(self) -> tuple[list[Item], list[Value | Missing], Asked] | None:
        """The last measure the journal holds (with its amendments), or None."""
        try:
            entries = self._session().store.entries()
        except (JournalError, OSError):
            return None
        answers = [e for e in entries if e.get("event") == "measure"]
        if not answers:
            return None
        last = answers[-1]
        where = tuple(last.get(k) for k in ("step", "index", "attempt", "measure"))
        got: dict[str, Value] = {}
        for e in answers:
            if tuple(e.get(k) for k in ("step", "index", "attempt", "measure")) == where:
                got[str(e["item"])] = e["number"] if e.get("value_kind") == "number" else e["text"]
        for e in entries:  # changed since (journal order: the last change wins)
            if (
                e.get("kind") == "measure_amendment"
                and e.get("item") in got
                and tuple(e.get(k) for k in ("step", "index", "attempt", "measure")) == where
                and not isinstance(e.get("amended"), dict)
            ):
                got[str(e["item"])] = e["amended"]
        name = str(last["measure"])
        if name not in self.protocol.measures:
            return None
        questions = [q for q in items(name, self.protocol.measures[name]) if q.item in got]
        asked = Asked(str(last.get("step", "")), str(last.get("block", "")),
                      int(last.get("index", 0)), int(last.get("attempt", 0)))  # fmt: skip
        return questions, [got[q.item] for q in questions], asked

    def amend_last_measure(self, why: Callable[[str], str | None]) -> str:
        """Ask the last saved measure again; each changed item is journaled as a
        ``deviation`` of kind ``measure_amendment`` with the reason ``why``
        gives; the original stays in the journal and ``/measures``. Returns what
        happened, in words."""
        if self.last_measure is None:
            return "no rating or questionnaire answered yet in this run"
        questions, old, asked = self.last_measure
        new = self.answers.answer(questions, asked, before=old)
        if new is None:
            return "answers not changed"
        changed = [(q, a, b) for q, a, b in zip(questions, old, new, strict=True) if a != b]
        if not changed:
            return "answers not changed"
        reason = why(f"Why change the answers to {questions[0].measure}?")
        if reason is None:
            return "answers not changed"
        session = self._session()
        for q, a, b in changed:
            session.journal("deviation", kind="measure_amendment", step=asked.step,
                            index=asked.index, attempt=asked.attempt, measure=q.measure,
                            item=q.item, original=_plain(a), amended=_plain(b), reason=reason,
                            answered_by=self.answers.answered_by)  # fmt: skip
        self.last_measure = (questions, list(new), asked)
        return f"{questions[0].measure}: {len(changed)} answer(s) changed"

    # ---- stopping rules ---------------------------------------------------------------
    def _count_earlier_run(self) -> bool:
        """Once a run: the rules after the last attempt made before it, whose count a
        Ctrl-C at its rating cut off (counting again is idempotent: a rule that fired
        has nothing left to skip). True if a rule skipped a trial now."""
        if self._counted:
            return False
        self._counted = True
        state = self._session().state
        made = [i for i, done in state.attempts.items() if any(a.attempt > 0 for a in done)]
        if not made:
            return False
        before = sum(len(done) for done in state.attempts.values())
        last = self.plan.trial(max(made))
        for rule in self.protocol.stopping_rules:
            if self._fires(rule, last):
                self._stop(rule, last)
        return sum(len(done) for done in state.attempts.values()) > before

    def _attempts(self, trial: PlannedTrial) -> list[Attempt]:
        return self._session().state.attempts.get(trial.index, [])

    def _watched(self, rule: StoppingRule, trial: PlannedTrial) -> list[PlannedTrial]:
        blocks = set(rule.blocks) or {t.block for t in self.plan.trials if t.kind != "calibration"}
        if trial.block not in blocks:
            return []
        if rule.scope == "block":
            blocks = {trial.block}
        return [t for t in self.plan.trials if t.block in blocks]

    def _fires(self, rule: StoppingRule, trial: PlannedTrial) -> bool:
        state = self._session().state
        done = [a for t in self._watched(rule, trial) for a in state.attempts.get(t.index, [])]
        return rule_fires(rule, done, self.success)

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


def _plain(value: Value | Missing) -> Value | dict[str, str]:
    """A value for the journal: a missing one says why."""
    return {"missing": value.reason} if isinstance(value, Missing) else value


def _key(asked: Asked, item: Item) -> tuple[str, int, int, str, str]:
    return (asked.step, asked.index, asked.attempt, item.measure, item.item)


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
