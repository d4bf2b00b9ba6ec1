"""Planning: a pure function of (protocol, participant number, seed, session) → trials.

Format ``/2`` adds, per trial block, the rows of its factors and conditions (each
planned cell of methods × heights × repetitions runs every row), the group's fixed
parameters, the session's blocks in the design's block order, and the steps that are
not trials (instructions, breaks, questionnaires, measures after a block or the
session), each placed before the trial it precedes. A ``/1`` protocol plans exactly
as before: no rows, no steps, the same random draws.

The plan carries its seed and the SHA-256 of the protocol's canonical content, so a
session can be re-planned later (on resume, in analysis) and checked for identity.
"""

from __future__ import annotations

import hashlib
import json
import random
from dataclasses import dataclass, field
from typing import Any

from trialrunner.errors import TrialrunnerError
from trialrunner.inputs.protocol.design import Group
from trialrunner.inputs.protocol.factors import CONTROLLER_PARAMETERS, Level
from trialrunner.inputs.protocol.model import (
    FORMAT,
    V2_BLOCK_FIELDS,
    V2_QUESTION_FIELDS,
    V2_TOP_FIELDS,
    AlternateOrder,
    BreakStep,
    CalibrationBlock,
    ControllerSpec,
    CounterbalancedOrder,
    FixedOrder,
    InstructionsStep,
    MotionSpec,
    Protocol,
    QuestionnaireStep,
    RandomizedOrder,
    RepeatPolicy,
    SafetySpec,
    SensorModelSpec,
    TrialBlock,
    condition_rows,
    merge,
)


@dataclass(frozen=True, slots=True)
class PlannedTrial:
    """One planned trial with every parameter it runs with already resolved."""

    index: int  # 1-based position in the session
    block: str
    kind: str  # practice | trial | demo | calibration
    method: str | None  # None for calibration sweeps
    law: str | None  # fixed_height | capacitive_pd | None
    start_height_cm: float
    condition: str
    repetition: int  # 1-based
    recorded: bool  # counts toward the study's analysis (every attempt is written anyway)
    garment: str | None
    clothing: str | None
    motion: MotionSpec
    location_cm: float | None  # calibration: where along the arm
    instructions: str
    controller: ControllerSpec
    safety: SafetySpec
    sensor_model: SensorModelSpec
    repeat: RepeatPolicy
    sweep: CalibrationBlock | None = None
    # --- format /2 (defaults: what a /1 trial is) ---
    v2: bool = False
    session: int = 1
    group: str | None = None
    factors: dict[str, Level] = field(default_factory=dict)  # this trial's factor values
    lateral_offset_cm: float = 0.0
    pull_end_cm: float | None = None  # None: the whole limb
    limb: str = "arm"
    side: str = "right"
    task: str = "dressing"
    after_trial: tuple[str, ...] = ()
    # The protocol's answer for each physical result of a simulator (not part of the
    # spec: a fact about the protocol's words, used only where a simulator answers).
    sim_outcomes: tuple[tuple[str, str], ...] = ()

    def summary(self) -> dict[str, Any]:
        """The fields of ``protocol plan --json`` (a stable contract; /2 adds three)."""
        d: dict[str, Any] = {
            "index": self.index,
            "block": self.block,
            "kind": self.kind,
            "method": self.method,
            "start_height_cm": self.start_height_cm,
            "condition": self.condition,
            "repetition": self.repetition,
            "recorded": self.recorded,
        }
        if self.v2:
            d.update(session=self.session, group=self.group, factors=dict(self.factors))
        return d

    def spec(self) -> dict[str, Any]:
        """Everything about the trial, JSON-ready (stored in each recording)."""
        d = self.summary()
        if self.v2:
            d.update(
                lateral_offset_cm=self.lateral_offset_cm,
                pull_end_cm=self.pull_end_cm,
                limb=self.limb,
                side=self.side,
                task=self.task,
                after_trial=list(self.after_trial),
            )
        d.update(
            law=self.law,
            garment=self.garment,
            clothing=self.clothing,
            location_cm=self.location_cm,
            instructions=self.instructions,
            motion=self.motion.model_dump(mode="json"),
            controller=self.controller.model_dump(mode="json"),
            safety=self.safety.model_dump(mode="json"),
            sensor_model=self.sensor_model.model_dump(mode="json"),
            repeat=self.repeat.model_dump(mode="json"),
            sweep=None if self.sweep is None else self.sweep.model_dump(mode="json"),
        )
        return d


@dataclass(frozen=True, slots=True)
class PlannedStep:
    """A step that is not a trial, run before trial ``before`` (last + 1: at the end)."""

    id: str
    kind: str  # instructions | break | questionnaire | measures (after a block/session)
    before: int
    block: str | None = None  # the block whose end a `measures` step follows
    title: str = ""
    text: str = ""
    duration_s: float = 0.0
    measures: tuple[str, ...] = ()

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "before": self.before,
            "block": self.block,
            "title": self.title,
            "text": self.text,
            "duration_s": self.duration_s,
            "measures": list(self.measures),
        }


@dataclass(frozen=True, slots=True)
class Plan:
    protocol_sha256: str
    seed: int
    participant: str
    participant_number: int
    trials: tuple[PlannedTrial, ...]
    # --- format /2 ---
    v2: bool = False
    session: int = 1
    group: str | None = None
    block_order: tuple[str, ...] = ()
    steps: tuple[PlannedStep, ...] = ()

    def to_json(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "protocol_sha256": self.protocol_sha256,
            "seed": self.seed,
            "participant": self.participant,
            "participant_number": self.participant_number,
            "trials": [t.summary() for t in self.trials],
        }
        if self.v2:
            d.update(session=self.session, group=self.group, block_order=list(self.block_order),
                     steps=[s.to_json() for s in self.steps])  # fmt: skip
        return d

    def steps_before(self, index: int) -> list[PlannedStep]:
        return [s for s in self.steps if s.before == index]

    def trial(self, index: int) -> PlannedTrial:
        return self.trials[index - 1]


def canonical_sha256(protocol: Protocol) -> str:
    """SHA-256 of the protocol's validated content as canonical JSON.

    Comments, key order and formatting do not change it; any value that changes
    what runs (including a default filled in) does.
    """
    data = protocol.model_dump(mode="json")
    if protocol.format == FORMAT:  # /2's fields (all defaulted) are not part of a /1 file
        for name in V2_TOP_FIELDS:
            data.pop(name, None)
        for name in V2_QUESTION_FIELDS:
            data["outcome_question"].pop(name, None)
        for block in data["blocks"]:
            for name in V2_BLOCK_FIELDS:
                block.pop(name, None)
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def balanced_latin_square(n: int) -> list[list[int]]:
    """Rows of a balanced Latin square over 0..n-1 (Williams design).

    For even n each level follows every other exactly once across the n rows; for
    odd n that holds over 2n rows (the square followed by its mirror images).
    """
    first: list[int] = []
    lo, hi = 0, n - 1
    for i in range(n):
        if i % 2 == 0:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(v + r) % n for v in first] for r in range(n)]
    if n % 2 == 1:
        rows += [list(reversed(row)) for row in rows]
    return rows


def _latin_order(levels: list[Any], participant_number: int) -> list[Any]:
    rows = balanced_latin_square(len(levels))
    row = rows[(participant_number - 1) % len(rows)]
    return [levels[i] for i in row]


def _lead_rotation(methods: list[str], even_leads: str | None, number: int) -> list[str]:
    if even_leads is None:
        return list(methods)
    start = methods.index(even_leads)
    if number % 2 == 1:
        start = (start + 1) % len(methods)
    return methods[start:] + methods[:start]


Cell = tuple[float, str, int]  # (height, method, repetition)


def order_cells(block: TrialBlock, number: int, rng: random.Random) -> list[Cell]:
    """The block's (height, method, repetition) cells in the order they are run."""
    # A height or method set by a factor or conditions column is filled in per row.
    heights: list[Any] = list(block.start_heights_cm) if block.start_heights_cm else [None]
    methods: list[Any] = list(block.methods) if block.methods else [None]
    reps = range(1, block.repetitions + 1)
    order = block.order
    if isinstance(order, FixedOrder):
        if order.methods_first:
            return [(h, m, r) for h in heights for m in methods for r in reps]
        return [(h, m, r) for h in heights for r in reps for m in methods]
    if isinstance(order, AlternateOrder):
        ms = _lead_rotation(methods, order.even_leads, number)
        return [(h, m, r) for h in heights for r in reps for m in ms]
    if isinstance(order, RandomizedOrder):
        if order.within == "block":
            cells = [(h, m, r) for h in heights for r in reps for m in methods]
            rng.shuffle(cells)
            return cells
        out: list[Cell] = []
        for h in heights:
            group = [(h, m, r) for r in reps for m in methods]
            rng.shuffle(group)
            out += group
        return out
    assert isinstance(order, CounterbalancedOrder)
    if order.factor == "method":
        ms = _latin_order(methods, number)
        return [(h, m, r) for h in heights for m in ms for r in reps]
    hs = _latin_order(heights, number)
    return [(h, m, r) for h in hs for r in reps for m in methods]


def plan_session(
    protocol: Protocol, participant: str, number: int, seed: int, session: int = 1
) -> Plan:
    """Every trial of one session for this participant, in order. Pure and deterministic."""
    v2 = protocol.format != FORMAT
    group = _group(protocol, number)
    blocks = _session_blocks(protocol, session, number, seed)
    trials: list[PlannedTrial] = []
    steps: list[PlannedStep] = []
    for block in blocks:
        here = len(trials) + 1
        if isinstance(block, InstructionsStep):
            steps.append(PlannedStep(block.id, block.kind, here, title=block.title,
                                     text=block.text))  # fmt: skip
            continue
        if isinstance(block, BreakStep):
            steps.append(PlannedStep(block.id, block.kind, here, text=block.text,
                                     duration_s=block.duration_s))  # fmt: skip
            continue
        if isinstance(block, QuestionnaireStep):
            steps.append(PlannedStep(block.id, block.kind, here, title=block.title,
                                     measures=tuple(block.measures)))  # fmt: skip
            continue
        ctx = _Context(protocol, session, group, v2)
        if isinstance(block, CalibrationBlock):
            trials += _calibration_trials(ctx, block, here)
            continue
        trials += _block_trials(ctx, block, here, number, seed)
        if block.after_block:
            after = tuple(block.after_block)
            steps.append(
                PlannedStep(f"{block.id}.after_block", "measures", len(trials) + 1,
                            block=block.id, measures=after)
            )  # fmt: skip
    if protocol.after_session:
        steps.append(PlannedStep("session.after_session", "measures", len(trials) + 1,
                                 measures=tuple(protocol.after_session)))  # fmt: skip
    return Plan(
        protocol_sha256=canonical_sha256(protocol),
        seed=seed,
        participant=participant,
        participant_number=number,
        trials=tuple(trials),
        v2=v2,
        session=session,
        group=None if group is None else group.id,
        block_order=tuple(b.id for b in blocks) if v2 else (),
        steps=tuple(steps),
    )


class PlanError(TrialrunnerError, ValueError):
    """A plan that cannot be made (e.g. a session number the design does not have)."""


def session_count(protocol: Protocol) -> int:
    return max(1, len(protocol.design.sessions))


def _group(protocol: Protocol, number: int) -> Group | None:
    groups = protocol.design.groups
    return groups[(number - 1) % len(groups)] if groups else None


def _session_blocks(protocol: Protocol, session: int, number: int, seed: int) -> list[Any]:
    """The session's blocks and steps, in the order the design gives them."""
    if not 1 <= session <= session_count(protocol):
        raise PlanError(f"session {session}: the protocol has {session_count(protocol)} "
                        "session(s)")  # fmt: skip
    by_id = {b.id: b for b in protocol.blocks}
    sessions = protocol.design.sessions
    ids = list(sessions[session - 1].blocks) if sessions else list(by_id)
    order = protocol.design.block_order
    chosen = [b for b in (order.blocks or ids) if b in ids]
    if order.mode == "latin_square" and chosen:
        permuted = _latin_order(chosen, number)
    elif order.mode == "randomized" and chosen:
        permuted = list(chosen)
        random.Random(f"{seed}:block-order:{session}").shuffle(permuted)
    else:
        permuted = chosen
    slots = iter(permuted)
    ids = [next(slots) if b in chosen else b for b in ids]  # the chosen swap places
    return [by_id[b] for b in ids]


@dataclass(frozen=True, slots=True)
class _Context:
    protocol: Protocol
    session: int
    group: Group | None
    v2: bool


def _calibration_trials(ctx: _Context, block: CalibrationBlock, first: int) -> list[PlannedTrial]:
    p = ctx.protocol
    return [
        PlannedTrial(
            index=first + rep - 1,
            block=block.id,
            kind="calibration",
            method=None,
            law=None,
            start_height_cm=block.start_height_cm,
            condition="calibration",
            repetition=rep,
            recorded=block.recorded,
            garment=None,
            clothing=None,
            motion=MotionSpec(),
            location_cm=loc,
            instructions=block.instructions,
            controller=merge(p.controller, block.controller),
            safety=merge(p.safety, block.safety),
            sensor_model=merge(p.sensor_model, block.sensor_model),
            repeat=block.repeat or p.repeat,
            sweep=block,
            v2=ctx.v2,
            session=ctx.session,
            group=None if ctx.group is None else ctx.group.id,
            side=p.study.arm,
        )
        for rep, loc in enumerate(block.locations_cm, start=1)
    ]


def _block_trials(
    ctx: _Context, block: TrialBlock, first: int, number: int, seed: int
) -> list[PlannedTrial]:
    # One stream per block, so editing one block never reshuffles another. A str
    # seed is hashed with SHA-512 (random.seed version 2): stable across processes
    # and platforms, unlike hash().
    rng = random.Random(f"{seed}:{block.id}")
    cells = order_cells(block, number, rng)
    rows = condition_rows(block)
    expanded = [(cell, row) for cell in cells for row in rows]
    if len(rows) > 1 and isinstance(block.order, RandomizedOrder):
        if block.order.within == "block":
            rng.shuffle(expanded)
        else:  # within each start height, as the cells were
            groups: dict[Any, list[Any]] = {}
            for item in expanded:
                groups.setdefault(item[0][0], []).append(item)
            expanded = []
            for group in groups.values():
                rng.shuffle(group)
                expanded += group
    return [_trial(ctx, block, first + k, cell, row) for k, (cell, row) in enumerate(expanded)]


def _trial(
    ctx: _Context, block: TrialBlock, index: int, cell: Cell, row: dict[str, Level]
) -> PlannedTrial:
    p = ctx.protocol
    height, method, rep = cell
    values: dict[str, Level] = {}
    if block.start_heights_cm is not None:
        values["start_height_cm"] = height
    if block.methods is not None:
        values["method"] = method
    values.update(row)
    fixed = dict(ctx.group.sets) if ctx.group is not None else {}
    every = {**values, **fixed}
    method = str(every["method"])
    spec = p.methods[method]
    controller = merge(merge(p.controller, block.controller), spec.controller)
    update: dict[str, Any] = {CONTROLLER_PARAMETERS[k]: float(v) for k, v in every.items()
                              if k in CONTROLLER_PARAMETERS}  # fmt: skip
    if "speed_cm_s" in every:
        update["step_along_arm_cm"] = float(every["speed_cm_s"]) / controller.rate_hz
    if update:
        controller = ControllerSpec.model_validate({**controller.model_dump(), **update})
    motion = p.motions[str(every["motion"])] if "motion" in every else block.motion
    garment = every.get("garment", block.garment)
    clothing = every.get("clothing", block.clothing)
    pull_end = every.get("pull_end_cm")
    return PlannedTrial(
        index=index,
        block=block.id,
        kind=block.kind,
        method=method,
        law=spec.law,
        start_height_cm=float(every["start_height_cm"]),
        condition=block.condition,
        repetition=rep,
        recorded=block.is_recorded,
        garment=None if garment is None else str(garment),
        clothing=None if clothing is None else str(clothing),
        motion=motion,
        location_cm=None,
        instructions=block.instructions,
        controller=controller,
        safety=merge(p.safety, block.safety),
        sensor_model=merge(p.sensor_model, block.sensor_model),
        repeat=block.repeat or p.repeat,
        v2=ctx.v2,
        session=ctx.session,
        group=None if ctx.group is None else ctx.group.id,
        factors=values if ctx.v2 else {},
        lateral_offset_cm=float(every.get("lateral_offset_cm", 0.0)),
        pull_end_cm=None if pull_end is None else float(pull_end),
        limb=str(every.get("limb", "arm")),
        side=str(every.get("side", p.study.arm)),
        task=block.task,
        after_trial=tuple(block.after_trial),
        sim_outcomes=_sim_outcomes(p) if ctx.v2 else (),
    )


def _sim_outcomes(p: Protocol) -> tuple[tuple[str, str], ...]:
    q = p.outcome_question
    pairs = ((r, q.simulated(r)) for r in ("success", "caught", "missed"))
    return tuple((r, o) for r, o in pairs if o is not None)
