"""Study design (format ``/2``): block order, groups, sessions and stopping rules.

- ``block_order``: the blocks a participant runs, in the listed order, counterbalanced
  by a balanced Latin square row chosen by participant number, or shuffled with the
  plan's (recorded) seed. Blocks not named keep their place around them.
- ``groups``: between-participant groups, assigned by participant number in turn
  ((number - 1) mod groups), so enrolment keeps them balanced. A group fixes trial
  parameters for every trial of its members (e.g. ``side: left``).
- ``sessions``: several sessions per participant, each naming its blocks; the session
  number is in the plan, the journal and every recording.
- ``stopping_rules``: end a block or the session when a count of attempts with a
  stop reason or outcome is reached; the stop is journaled as a deviation naming the
  rule, and the trials it skips are journaled too.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, StrictBool, model_validator

from trialrunner.inputs.bounds import Paragraph, TextBound
from trialrunner.inputs.protocol.factors import LevelValue
from trialrunner.inputs.strict import Strict

SlugKey = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]*$", max_length=64)]


class BlockOrder(Strict):
    mode: Literal["listed", "latin_square", "randomized"] = Field(
        "listed",
        description="listed: as written; latin_square: a balanced Latin square row by "
        "participant number; randomized: shuffled with the plan's seed.",
    )
    blocks: list[SlugKey] = Field(
        default_factory=list,
        description="The blocks whose places are permuted (at least two; the others keep "
        "their places).",
    )
    units: list[Annotated[list[SlugKey], Field(min_length=1)]] = Field(
        default_factory=list,
        description="/2.1: instead of `blocks`, groups of blocks that move as a unit (a "
        "unit's practice, trials, rests and questionnaires stay together, in their "
        "written order); each unit's blocks are written next to each other.",
    )

    def unit_list(self) -> list[list[str]]:
        """What is permuted: the units, or each named block on its own."""
        return [list(u) for u in self.units] if self.units else [[b] for b in self.blocks]


class SessionOrder(Strict):
    mode: Literal["listed", "latin_square"] = Field(
        "listed",
        description="/2.1: listed: a participant's session n runs the n-th of `sessions`; "
        "latin_square: a balanced Latin square row by participant number says which.",
    )


class Group(Strict):
    id: SlugKey = Field(description="Group name, recorded with every trial.")
    description: Paragraph = Field("", description="What differs.")
    sets: dict[str, LevelValue] = Field(
        default_factory=dict,
        description="Trial parameters fixed for this group's members, e.g. {side: left}.",
    )


class SessionSpec(Strict):
    blocks: list[SlugKey] = Field(min_length=1, description="Block ids this session runs.")
    title: Annotated[str, TextBound(0, 200)] = Field("", description="Shown at the start.")


class Design(Strict):
    block_order: BlockOrder = Field(
        default_factory=BlockOrder, description="Order of the blocks within a session."
    )
    groups: list[Group] = Field(
        default_factory=list, description="Between-participant groups (balanced by number)."
    )
    sessions: list[SessionSpec] = Field(
        default_factory=list,
        description="Sessions per participant, each with its blocks (default: one session "
        "with every block).",
    )
    session_order: SessionOrder = Field(
        default_factory=SessionOrder,
        description="/2.1: which of `sessions` a participant runs first, second, ...",
    )

    @model_validator(mode="after")
    def _unique_groups(self) -> Design:
        ids = [g.id for g in self.groups]
        if len(set(ids)) != len(ids):
            raise ValueError("two groups share an id")
        return self


class RuleCount(Strict):
    stop_reason: str | None = Field(
        None, description="Count attempts that ended with this stop reason (e.g. force_limit)."
    )
    outcome: list[str] = Field(
        default_factory=list, description="Count attempts with one of these outcomes."
    )
    failure: StrictBool = Field(False, description="Count attempts whose outcome is not a success.")

    @model_validator(mode="after")
    def _one(self) -> RuleCount:
        given = sum([self.stop_reason is not None, bool(self.outcome), self.failure])
        if given != 1:
            raise ValueError("count exactly one of: stop_reason, outcome, failure")
        return self


class StoppingRule(Strict):
    id: SlugKey = Field(description="Rule name, recorded in the deviation it causes.")
    scope: Literal["block", "session"] = Field(
        description="block: skip the rest of the block; session: end the session."
    )
    count: RuleCount = Field(description="Which attempts count.")
    threshold: int = Field(ge=1, le=1000, description="How many counted attempts trigger it.")
    consecutive: StrictBool = Field(
        False, description="Only an unbroken run of counted attempts triggers it."
    )
    blocks: list[SlugKey] = Field(
        default_factory=list, description="Blocks the rule watches (default: every trial block)."
    )
