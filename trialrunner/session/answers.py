"""Who answers a participant measure: the participant (through the console) or, in a
dry run, the simulated participant — reproducibly from a seed, and marked so.

Every source returns one value per item; the record says who answered.
"""

from __future__ import annotations

import hashlib
import random
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from trialrunner.inputs.protocol.measures import Item, ResponseModel
from trialrunner.recording.measures import Asked, Value

if TYPE_CHECKING:
    from trialrunner.inputs.protocol.plan import Plan

# How a step on screen ended: read / waited out, ended early by the operator (a break
# cut short, journaled), or the operator ended the session there (resumably).
StepEnd = Literal["done", "ended_early", "end_session"]


@dataclass(frozen=True, slots=True)
class Missing:
    """An item the participant declined, or that was left unanswered: journaled as
    ``measure_missing`` with the reason, never as a value."""

    reason: str


class AnswerSource(ABC):
    answered_by: str  # "participant" or "simulator"
    # how long the last ``show`` was on screen, in s (None: it was not shown, e.g. a
    # dry run, where a break takes its planned time without waiting)
    shown_s: float | None = None

    @abstractmethod
    def answer(
        self, items: Sequence[Item], asked: Asked, before: Sequence[Value | Missing] = ()
    ) -> list[Value | Missing] | None:
        """One valid value (or ``Missing``) per item, or None: the operator ended the
        session here (resumably: nothing of this measure is saved, it is asked again).
        ``before``: the answers being changed (shown with each item)."""

    def show(self, kind: str, title: str, text: str, duration_s: float) -> StepEnd:
        """Instructions or a break, on screen (a dry run shows nothing and waits not)."""
        return "done"

    def bind(self, plan: Plan) -> None:
        """The session's plan, given before the first question (the conductor's hook)."""


class SimulatedAnswers(AnswerSource):
    """The simulated participant answers from a seed, the session and where it is
    asked, so a dry run's answers repeat exactly and session 2 does not repeat
    session 1's. An item with a response model (format /2.1 ``simulation``) answers
    from the trial's factors plus noise; any other answers uniformly within its range:
    such answers carry no signal."""

    answered_by = "simulator"

    def __init__(self, seed: int, participant: str) -> None:
        self.key = f"{seed}:{participant}"
        self.plan: Plan | None = None

    def bind(self, plan: Plan) -> None:
        self.plan = plan

    def answer(
        self, items: Sequence[Item], asked: Asked, before: Sequence[Value | Missing] = ()
    ) -> list[Value | Missing]:
        text = f"{self.key}:{asked.step}:{asked.index}:{asked.attempt}"
        if self.plan is not None and self.plan.session != 1:  # session 1 draws as before
            text += f":session{self.plan.session}"
        rng = random.Random(hashlib.sha256(text.encode()).hexdigest())
        factors = self._factors(asked)
        return [_draw(item, rng, factors) for item in items]

    def _factors(self, asked: Asked) -> Mapping[str, object]:
        if self.plan is None or not 1 <= asked.index <= len(self.plan.trials):
            return {}
        trial = self.plan.trial(asked.index)
        return {**trial.factors, "start_height_cm": trial.start_height_cm,
                "pull_end_cm": trial.pull_end_cm, "d_desired_cm": trial.controller.d_desired_cm,
                "speed_cm_s": trial.controller.step_along_arm_cm * trial.controller.rate_hz,
                "lateral_offset_cm": trial.lateral_offset_cm}  # fmt: skip


def _modelled(model: ResponseModel, rng: random.Random, factors: Mapping[str, object]) -> float:
    value = model.mean + rng.gauss(0.0, model.noise_sd)
    for name, slope in model.slopes.items():
        x = factors.get(name)
        if isinstance(x, int | float) and not isinstance(x, bool):
            value += slope * float(x)
    for name, offsets in model.levels.items():
        level = factors.get(name)
        value += offsets.get(str(level), 0.0)
    return value


def _draw(item: Item, rng: random.Random, factors: Mapping[str, object]) -> Value:
    if item.simulation is not None and item.kind in ("likert", "number"):
        value = min(max(_modelled(item.simulation, rng, factors), item.low), item.high)
        if item.step:
            value = item.low + item.step * round((value - item.low) / item.step)
        return round(value, 3)
    if item.kind == "choice":
        return rng.choice([v for v, _ in item.labels])
    if item.kind == "text":
        return "simulated answer"[: item.max_length]
    if item.step:
        steps = round((item.high - item.low) / item.step)
        return item.low + item.step * rng.randint(0, steps)
    return round(rng.uniform(item.low, item.high), 3)
