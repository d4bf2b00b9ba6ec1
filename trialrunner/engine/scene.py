"""What the engine cannot observe itself: the scene around the robot, and the answer
to the protocol's outcome question.

In a dry run the simulator sets the scene (garment, clothing, the arm's motion) and
its ground truth answers the question; in a live session the operator does both.
Either way the record says who answered.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

from trialrunner.inputs.protocol.plan import PlannedTrial


@dataclass(frozen=True, slots=True)
class Answer:
    outcome: str
    answered_by: str  # "operator", "simulator", "engine"
    note: str = ""


class Scene(ABC):
    @abstractmethod
    def begin_trial(self, trial: PlannedTrial, attempt: int) -> None:
        """The garment is on the end effector and the participant is in posture."""

    @abstractmethod
    def end_trial(self) -> str | None:
        """The ground-truth dressing outcome if the scene knows it (simulation)."""

    def truth(self) -> dict[str, Any] | None:
        """Ground truth for the ``/sim/truth`` stream, if any."""
        return None

    def settle(self) -> None:
        """What ``truth`` does to the scene, without building the truth (when nothing
        records it): a scene whose ``truth`` brings it up to now must be brought there."""
        self.truth()


class NoScene(Scene):
    """A live rig: the operator prepares each trial; nothing to simulate."""

    def begin_trial(self, trial: PlannedTrial, attempt: int) -> None:
        return None

    def end_trial(self) -> str | None:
        return None


class OutcomeSource(ABC):
    @abstractmethod
    def ask(
        self, trial: PlannedTrial, attempt: int, suggestion: str | None, truth: str | None
    ) -> Answer:
        """Answer the outcome question for a trial that ran to its end or was force-stopped.

        ``suggestion`` is what the data suggest (e.g. "caught" after a force stop);
        ``truth`` the scene's ground truth when it has one (simulation)."""


class GroundTruthOutcomes(OutcomeSource):
    """Dry runs: the simulator's ground truth answers; the record says so.

    The simulator's physical result (success, caught, missed) is given in the
    protocol's words: the trial's ``sim_outcomes`` (the protocol's
    ``outcome_question.from_simulation``, planned into every format /2 trial), so
    every simulated path answers in the protocol's vocabulary; a /1 trial has none and
    records the physical result, as it always did."""

    def ask(
        self, trial: PlannedTrial, attempt: int, suggestion: str | None, truth: str | None
    ) -> Answer:
        if truth is None:
            raise RuntimeError("the scene gave no ground truth for this trial")
        if not trial.sim_outcomes:
            return Answer(truth, "simulator")
        mapped = dict(trial.sim_outcomes).get(truth)
        if mapped is None:  # a dry run refuses such a protocol before it starts
            raise RuntimeError(f"no protocol outcome for the simulator's {truth!r}")
        # the physical result stays in the record when the protocol words it otherwise
        return Answer(mapped, "simulator", "" if mapped == truth else f"simulator: {truth}")
