"""Who answers a participant measure: the participant (through the console) or, in a
dry run, the simulated participant — reproducibly from a seed, and marked so.

Every source returns one value per item; the record says who answered.
"""

from __future__ import annotations

import hashlib
import random
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

from trialrunner.inputs.protocol.measures import Item
from trialrunner.recording.measures import Asked, Value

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


class SimulatedAnswers(AnswerSource):
    """The simulated participant answers at random within each item's range, from a
    seed and where it is asked, so a dry run's answers repeat exactly."""

    answered_by = "simulator"

    def __init__(self, seed: int, participant: str) -> None:
        self.key = f"{seed}:{participant}"

    def answer(
        self, items: Sequence[Item], asked: Asked, before: Sequence[Value | Missing] = ()
    ) -> list[Value | Missing]:
        text = f"{self.key}:{asked.step}:{asked.index}:{asked.attempt}"
        rng = random.Random(hashlib.sha256(text.encode()).hexdigest())
        return [_draw(item, rng) for item in items]


def _draw(item: Item, rng: random.Random) -> Value:
    if item.kind == "choice":
        return rng.choice([v for v, _ in item.labels])
    if item.kind == "text":
        return "simulated answer"[: item.max_length]
    if item.step:
        steps = round((item.high - item.low) / item.step)
        return item.low + item.step * rng.randint(0, steps)
    return round(rng.uniform(item.low, item.high), 3)
