"""Participants and an operator who behave like people, beyond body size.

Every behaviour is a constant of ``constants.Behaviour`` (rate or probability, with
its provenance) and draws from its own random stream, keyed by (world, trial,
attempt, behaviour), so switching one on or changing an unrelated parameter leaves
the others' draws as they were (common random numbers per stream).

- Sudden movements (``sudden_pulses``): a Poisson process of quick hand movements
  while the participant moves the arm (random-tilt demos) or, at its own rate, while
  the arm is held still. Each lifts (or drops) the hand by an amplitude at a peak
  speed with a half-cosine speed profile, holds it there briefly and brings it back
  the same way. The paper's few contacts (0.1-0.4 s, under 5 N, 2 of 10 people in
  the gown demos) came from such human motion.
- Fist-height drift and learning (``Placement``): where the participant puts the fist
  each trial is the mark + a random walk (drift) + a placement error whose s.d.
  shrinks with practice (learning).
- An operator who answers wrong (``FallibleOperator``): with a probability the
  recorded outcome is another of the protocol's outcomes; the record's note keeps
  what happened.
- Drop-out (``DropOut``): before each trial the participant may withdraw; the
  session ends there (resumably, like an operator ending it), so the rows stop.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass

from trialrunner.engine.scene import Answer, GroundTruthOutcomes, OutcomeSource
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.sim.constants import DEFAULT, Behaviour
from trialrunner.sim.seeds import derive_seed

PHYSICAL = ("success", "caught", "missed")  # a /1 trial's outcomes are the physical ones
HORIZON_S = 600.0  # pulses are drawn this far ahead (trials last ~20 s)


@dataclass(frozen=True, slots=True)
class Pulse:
    """One sudden movement: starts at ``start`` (s after the motion starts)."""

    start: float
    amplitude_m: float  # signed: + up, toward the plate
    ramp_s: float  # rise (and fall) time
    hold_s: float

    @property
    def end(self) -> float:
        return self.start + 2.0 * self.ramp_s + self.hold_s

    def offset(self, tau: float) -> float:
        r = tau - self.start
        if r <= 0.0 or r >= 2.0 * self.ramp_s + self.hold_s:
            return 0.0
        a, ramp = self.amplitude_m, self.ramp_s
        if r < ramp:
            return a * 0.5 * (1.0 - math.cos(math.pi * r / ramp))
        r -= ramp + self.hold_s
        if r <= 0.0:
            return a
        return a * 0.5 * (1.0 + math.cos(math.pi * r / ramp))


def sudden_pulses(rng: random.Random, rate_per_min: float, c: Behaviour) -> list[Pulse]:
    """Sudden movements over the horizon at ``rate_per_min`` (a Poisson process; a
    movement does not start before the previous one is over)."""
    if rate_per_min <= 0.0:
        return []
    rate = rate_per_min / 60.0
    out: list[Pulse] = []
    t = rng.expovariate(rate)
    while t < HORIZON_S:
        amp = rng.uniform(*c.sudden_amplitude_range_m)
        speed = rng.uniform(*c.sudden_speed_range_m_s)
        sign = 1.0 if rng.random() < c.sudden_p_up else -1.0
        # half-cosine rise: peak speed = amplitude * pi / (2 * ramp)
        ramp = math.pi * amp / (2.0 * speed) if speed > 0 else 0.0
        pulse = Pulse(t, sign * amp, max(ramp, 1e-3), rng.uniform(*c.sudden_hold_range_s))
        out.append(pulse)
        t = pulse.end + rng.expovariate(rate)
    return out


class Placement:
    """Where the participant holds the fist each trial, relative to the mark."""

    def __init__(self, key: str, hold_sd_m: float, c: Behaviour = DEFAULT.behaviour) -> None:
        self.key, self.hold_sd_m, self.c = key, hold_sd_m, c
        self.drift_m = 0.0
        self.trials = 0  # attempts placed so far in this session

    def sd_now(self) -> float:
        """The placement s.d. after the attempts so far (learning)."""
        c = self.c
        learned = c.learning_fraction * (1.0 - math.exp(-self.trials / c.learning_trials))
        return self.hold_sd_m * (1.0 - learned)

    def place(self, z: float, trial_seed: int) -> float:
        """This attempt's placement from its standard-normal draw ``z`` (the trial's
        own stream) plus the drift (a stream of its own)."""
        if self.c.height_drift_sd_m > 0.0:
            rng = random.Random(f"trialrunner.sim.drift:{self.key}:{trial_seed}")
            self.drift_m += rng.gauss(0.0, self.c.height_drift_sd_m)
        out = self.drift_m + z * self.sd_now()
        self.trials += 1
        return out


class FallibleOperator(OutcomeSource):
    """The simulator's truth, as an operator who answers wrong with ``p_wrong``: the
    wrong answer is drawn among the protocol's other outcomes; the note keeps the
    truth, so a reader can measure what the errors did."""

    def __init__(self, seed: int, participant: str, p_wrong: float) -> None:
        self.seed, self.participant, self.p_wrong = seed, participant, p_wrong
        self.truth = GroundTruthOutcomes()

    def ask(
        self, trial: PlannedTrial, attempt: int, suggestion: str | None, truth: str | None
    ) -> Answer:
        right = self.truth.ask(trial, attempt, suggestion, truth)
        if self.p_wrong <= 0.0:
            return right
        rng = random.Random(
            derive_seed(self.seed, "operator", self.participant, trial.index, attempt)
        )
        if rng.random() >= self.p_wrong:
            return right
        answers = {o for _, o in trial.sim_outcomes} or set(PHYSICAL)
        others = sorted(answers - {right.outcome})
        if not others:
            return right
        wrong = rng.choice(others)
        note = f"simulated operator answered wrong; the simulator's truth: {truth}"
        return Answer(wrong, "simulator", note)


class DropOut:
    """A session hook (``before_attempt``): before each trial's first attempt the
    participant withdraws with ``p``; from then on every decision is to end."""

    def __init__(self, seed: int, participant: str, p: float) -> None:
        self.seed, self.participant, self.p = seed, participant, p
        self.at_trial: int | None = None  # the trial before which they withdrew

    def withdraws(self, trial: PlannedTrial, attempt: int) -> bool:
        if self.at_trial is not None:
            return True
        if self.p <= 0.0 or attempt != 1:
            return False
        rng = random.Random(derive_seed(self.seed, "dropout", self.participant, trial.index))
        if rng.random() < self.p:
            self.at_trial = trial.index
            return True
        return False
