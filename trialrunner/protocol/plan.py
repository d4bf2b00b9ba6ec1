"""Planning: a pure function of (protocol, participant number, seed) → ordered trials.

The plan carries its seed and the SHA-256 of the protocol's canonical content, so a
session can be re-planned later (on resume, in analysis) and checked for identity.
"""

from __future__ import annotations

import hashlib
import json
import random
from dataclasses import dataclass
from typing import Any

from trialrunner.protocol.model import (
    AlternateOrder,
    CalibrationBlock,
    ControllerSpec,
    CounterbalancedOrder,
    FixedOrder,
    MotionSpec,
    Protocol,
    RandomizedOrder,
    RepeatPolicy,
    SafetySpec,
    SensorModelSpec,
    TrialBlock,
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

    def summary(self) -> dict[str, Any]:
        """The fields of ``protocol plan --json`` (a stable contract)."""
        return {
            "index": self.index,
            "block": self.block,
            "kind": self.kind,
            "method": self.method,
            "start_height_cm": self.start_height_cm,
            "condition": self.condition,
            "repetition": self.repetition,
            "recorded": self.recorded,
        }

    def spec(self) -> dict[str, Any]:
        """Everything about the trial, JSON-ready (stored in each recording)."""
        d = self.summary()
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
class Plan:
    protocol_sha256: str
    seed: int
    participant: str
    participant_number: int
    trials: tuple[PlannedTrial, ...]

    def to_json(self) -> dict[str, Any]:
        return {
            "protocol_sha256": self.protocol_sha256,
            "seed": self.seed,
            "participant": self.participant,
            "participant_number": self.participant_number,
            "trials": [t.summary() for t in self.trials],
        }

    def trial(self, index: int) -> PlannedTrial:
        return self.trials[index - 1]


def canonical_sha256(protocol: Protocol) -> str:
    """SHA-256 of the protocol's validated content as canonical JSON.

    Comments, key order and formatting do not change it; any value that changes
    what runs (including a default filled in) does.
    """
    data = protocol.model_dump(mode="json")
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
    heights, methods = list(block.start_heights_cm), list(block.methods)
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


def plan_session(protocol: Protocol, participant: str, number: int, seed: int) -> Plan:
    """Every trial of a session for this participant, in order. Pure and deterministic."""
    trials: list[PlannedTrial] = []
    for block in protocol.blocks:
        controller = merge(protocol.controller, block.controller)
        safety = merge(protocol.safety, block.safety)
        sensor = merge(protocol.sensor_model, block.sensor_model)
        repeat = block.repeat or protocol.repeat
        if isinstance(block, CalibrationBlock):
            for rep, loc in enumerate(block.locations_cm, start=1):
                trials.append(
                    PlannedTrial(
                        index=len(trials) + 1,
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
                        controller=controller,
                        safety=safety,
                        sensor_model=sensor,
                        repeat=repeat,
                        sweep=block,
                    )
                )
            continue
        # One stream per block, so editing one block never reshuffles another. A str
        # seed is hashed with SHA-512 (random.seed version 2): stable across processes
        # and platforms, unlike hash().
        rng = random.Random(f"{seed}:{block.id}")
        for height, method, rep in order_cells(block, number, rng):
            spec = protocol.methods[method]
            trials.append(
                PlannedTrial(
                    index=len(trials) + 1,
                    block=block.id,
                    kind=block.kind,
                    method=method,
                    law=spec.law,
                    start_height_cm=height,
                    condition=block.condition,
                    repetition=rep,
                    recorded=block.is_recorded,
                    garment=block.garment,
                    clothing=block.clothing,
                    motion=block.motion,
                    location_cm=None,
                    instructions=block.instructions,
                    controller=merge(controller, spec.controller),
                    safety=safety,
                    sensor_model=sensor,
                    repeat=repeat,
                )
            )
    return Plan(
        protocol_sha256=canonical_sha256(protocol),
        seed=seed,
        participant=participant,
        participant_number=number,
        trials=tuple(trials),
    )
