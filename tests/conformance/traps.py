"""Interruptions delivered in-process, exactly where Ctrl-C would land.

A ``Trap`` names one point of a session; the wrappers below raise ``Interrupt`` (a
``KeyboardInterrupt``) the first time the session reaches it, in the thread that
runs the session, as a Ctrl-C in that process's main thread would: at a rating or
inside a questionnaire (the answer source), at instructions or a break (the step on
screen), at the outcome question (the outcome source), and 3 s into an attempt's
motion (the clock the engine sleeps on, from the scene's ``begin_trial``). The same
wrappers trap a simulated-clock spec and a wall-clock one (``trapped``).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Sequence
from typing import Any

from trialrunner.clock import Clock, SimClock
from trialrunner.engine import OutcomeSource, Scene
from trialrunner.inputs.protocol.measures import Item
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.recording.measures import Asked
from trialrunner.session.answers import AnswerSource, Missing, StepEnd, Value
from trialrunner.session.spec import SessionSpec

MOVING_S = 3.0  # how far into an attempt "while moving" is, in session seconds
# In-process points, and the points that need a process of their own (real signals),
# and the one a session reaches by ending (resumably) before its next trial.
IN_PROCESS = ["at_rating", "in_questionnaire", "in_break", "in_instructions", "at_outcome",
              "while_moving"]  # fmt: skip
ALL_POINTS = [*IN_PROCESS, "between_trials", "ctrl_c", "sigkill"]
# The order one session meets every point (a wall-clock mode's gauntlet): the
# instructions come first; then trial 1's attempts, each interrupted while it moves
# (two by real signals) or at its outcome; its rating; the block's questionnaire
# and the break after the stopping rule; then the gate of the last trial.
GAUNTLET = ["in_instructions", "sigkill", "ctrl_c", "while_moving", "at_outcome", "at_rating",
            "in_questionnaire", "in_break", "between_trials"]  # fmt: skip


class Interrupt(KeyboardInterrupt):
    """Ctrl-C, delivered at one chosen point."""


@dataclasses.dataclass
class Trap:
    point: str
    armed: bool = True
    passes: int = 0  # times the session passes the point before the trap springs

    def spring(self, point: str) -> None:
        if self.armed and point == self.point:
            if self.passes > 0:
                self.passes -= 1
                return
            self.armed = False
            raise Interrupt(point)


class TrappedAnswers(AnswerSource):
    def __init__(self, inner: AnswerSource, trap: Trap) -> None:
        self.inner, self.trap = inner, trap
        self.answered_by = inner.answered_by

    def bind(self, plan: Plan) -> None:
        self.inner.bind(plan)

    def answer(
        self, items: Sequence[Item], asked: Asked, before: Sequence[Value | Missing] = ()
    ) -> list[Value | Missing] | None:
        self.trap.spring("at_rating" if asked.step == "after_trial" else "in_questionnaire")
        return self.inner.answer(items, asked, before)

    def show(self, kind: str, title: str, text: str, duration_s: float) -> StepEnd:
        self.trap.spring(f"in_{kind}")
        end = self.inner.show(kind, title, text, duration_s)
        self.shown_s = self.inner.shown_s
        return end


class TrappedOutcomes(OutcomeSource):
    def __init__(self, inner: OutcomeSource, trap: Trap) -> None:
        self.inner, self.trap = inner, trap

    def ask(self, trial: Any, attempt: int, suggestion: str | None, truth: str | None) -> Any:
        self.trap.spring("at_outcome")
        return self.inner.ask(trial, attempt, suggestion, truth)


class Motion:
    """Springs ``while_moving`` once an attempt has moved ``MOVING_S``, in the thread
    that began it (the engine's; never a device's or a watchdog's)."""

    def __init__(self, trap: Trap) -> None:
        self.trap = trap
        self.since: float | None = None
        self.thread: int | None = None

    def begin(self, now: float) -> None:
        self.since, self.thread = now, threading.get_ident()

    def end(self) -> None:
        self.since = None

    def check(self, t: float) -> None:
        moving = self.since is not None and t - self.since > MOVING_S
        if moving and threading.get_ident() == self.thread:
            self.trap.spring("while_moving")


class TrappedClock(SimClock):
    """The dry run's simulated clock, trapped (the world schedules on it)."""

    def __init__(self, trap: Trap, **kw: Any) -> None:
        super().__init__(**kw)
        self.motion = Motion(trap)

    def sleep_until(self, t: float) -> None:
        self.motion.check(t)
        super().sleep_until(t)


class TrappedWallClock(Clock):
    """A rehearsal's wall clock as the engine sees it: the same time (the world and
    the emulators keep the clock they were built on), and the engine's sleep trapped."""

    def __init__(self, inner: Clock, trap: Trap) -> None:
        self.inner = inner
        self.wall_anchor_ns = inner.wall_anchor_ns
        self.motion = Motion(trap)

    def now(self) -> float:
        return self.inner.now()

    def sleep_until(self, t: float) -> None:
        self.motion.check(t)
        self.inner.sleep_until(t)


class MovingScene(Scene):
    def __init__(self, inner: Scene, clock: TrappedClock | TrappedWallClock) -> None:
        self.inner, self.clock = inner, clock

    def begin_trial(self, trial: Any, attempt: int) -> None:
        self.clock.motion.begin(self.clock.now())
        self.inner.begin_trial(trial, attempt)

    def end_trial(self) -> str | None:
        self.clock.motion.end()
        return self.inner.end_trial()

    def truth(self) -> dict[str, Any] | None:
        return self.inner.truth()


def trapped(spec: SessionSpec, trap: Trap) -> SessionSpec:
    """``spec`` with its answers, outcomes, scene and (a wall clock's) clock trapped;
    a ``TrappedClock`` spec (the dry run's) keeps its clock."""
    clock: TrappedClock | TrappedWallClock
    if isinstance(spec.clock, TrappedClock):
        clock = spec.clock
        assert clock.motion.trap is trap, "the dry run's clock is built on the same trap"
    else:  # a simulated clock cannot be wrapped: the world schedules on it
        assert not isinstance(spec.clock, SimClock), "build a simulated spec on a TrappedClock"
        clock = TrappedWallClock(spec.clock, trap)
    return dataclasses.replace(
        spec, clock=clock, answers=TrappedAnswers(spec.answers, trap),
        outcomes=TrappedOutcomes(spec.outcomes, trap), scene=MovingScene(spec.scene, clock),
    )  # fmt: skip
