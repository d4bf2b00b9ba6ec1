"""Simulated participants: a pseudonymous registry entry plus the hidden body truth.

``sample_participant(number, seed)`` draws one adult deterministically. The entry
(``SimParticipant.entry``) is what an operator would measure and type in: arm
length and fist height. The body (``SimParticipant.body``) is what the simulator
knows and the engine never sees: segment lengths, girths, the fist's shape, how
the person couples to the capacitive plate and how they move.

Where the numbers come from (all lengths in metres; the values themselves, with
their provenance, are ``constants.Population``):

- Sex: 7 of the paper's 10 participants were men, so P(woman) = 0.3.
- Shoulder–elbow length 0.36 ± 0.02 (men) / 0.33 ± 0.02 (women); forearm–hand
  (elbow to fingertip) 0.48 ± 0.02 / 0.44 ± 0.02 (ANSUR II means, rounded).
- The trial's arm length runs from the front of the fist to the front of the
  shoulder: shoulder–elbow + forearm–hand − finger curl (≈ 0.45 of the hand
  length, 0.09 / 0.08) − 0.03 (shoulder point in front of the acromion). That gives
  0.72 / 0.67 on average; draws are kept inside the study's 0.65–0.76 m range.
- Hand breadth, which is the fist's vertical extent with the knuckles vertical:
  0.089 ± 0.004 / 0.079 ± 0.004 (ANSUR II). Fist length 0.100 / 0.092 ± 0.005.
- Girths (circumference / 2π gives the radius used for the top surface): wrist
  0.17 / 0.15, forearm 0.29 / 0.25, elbow 0.27 / 0.24, biceps 0.33 / 0.28,
  shoulder (deltoid, as a vertical half-thickness 0.060 / 0.055), each ± 5 %.
- Fist-top-to-forearm offset: the fist stands above the wrist by half the
  difference of hand breadth and wrist thickness, plus the thumb (0.003 ± 0.004).
- Capacitive coupling: the paper found "low variability across participants"
  (distance s.d. < 0.2 cm), so α varies ± 3 % and β ± 5 % between people (fitted
  to that figure, which the sim therefore reproduces rather than predicts).
- Fist height: robot-frame z of the fist top, 0.80 ± 0.04 within 0.70–0.90.
- Motion: how far from the mark a participant holds the fist each trial
  (s.d. 0.5–1.0 cm), how slowly the arm sways when "still" (a few mm), and what
  fraction of the allowed speed they use when asked to tilt (0.9–1.0), and how
  much of a hand movement comes from lifting the whole arm (shoulder girdle and
  trunk) rather than rotating it at the shoulder (0.5–0.9; people raise a
  straight arm with the scapula and trunk as well as the shoulder joint).
"""

from __future__ import annotations

import math
import random
import re
from dataclasses import dataclass

from trialrunner.inputs.participant import Consent, Participant
from trialrunner.sim.constants import DEFAULT, SimConstants

SIM_ID = re.compile(r"^SIM([0-9]{2,6})$")


@dataclass(frozen=True, slots=True)
class Body:
    """The hidden truth about one simulated participant (metres, robot frame)."""

    sex: str  # "m" | "f"
    arm_length_m: float  # front of the fist to the front of the shoulder
    upper_arm_m: float  # shoulder–elbow
    fist_length_m: float  # knuckles to wrist, along the arm
    fist_extent_m: float  # vertical extent of the fist (hand breadth)
    wrist_drop_m: float  # fist top above the forearm top at the wrist
    r_wrist_m: float
    r_forearm_m: float
    r_elbow_m: float
    r_biceps_m: float
    r_shoulder_m: float
    alpha_factor: float  # this person's capacitive coupling relative to the model
    beta_factor: float
    hold_sd_m: float  # s.d. of where the fist is held from the mark, per trial
    sway_m: float  # amplitude of the slow sway of a "still" arm
    sway_period_s: float
    tilt_speed_fraction: float  # share of the allowed hand speed used when tilting
    lift_fraction: float  # share of a hand movement made by lifting the whole arm

    def girth_m(self, radius_m: float) -> float:
        return 2.0 * math.pi * radius_m


@dataclass(frozen=True, slots=True)
class SimParticipant:
    entry: Participant
    body: Body


def sim_id(number: int) -> str:
    return f"SIM{number:02d}"


def parse_sim_id(participant_id: str) -> int:
    """``"SIM03"`` → 3. Raises ``ValueError`` for anything that is not a sim ID."""
    m = SIM_ID.match(participant_id)
    if m is None or int(m.group(1)) < 1:
        raise ValueError(f"{participant_id!r} is not a simulated participant ID (SIM01, SIM02 …)")
    return int(m.group(1))


def _clipped(rng: random.Random, mean: float, sd: float, lo: float, hi: float) -> float:
    """A normal draw redrawn until it lies in [lo, hi] (truncated normal)."""
    for _ in range(100):
        v = rng.gauss(mean, sd)
        if lo <= v <= hi:
            return v
    return min(max(mean, lo), hi)


def sample_participant(number: int, seed: int, constants: SimConstants = DEFAULT) -> SimParticipant:
    """Simulated participant ``number`` for ``seed``: the same inputs, the same person."""
    if number < 1:
        raise ValueError("participant numbers start at 1")
    c = constants.population
    rng = random.Random(f"trialrunner.sim.participant:{seed}:{number}")
    k = 1 if rng.random() < c.p_woman else 0
    sex = "f" if k else "m"
    upper = fist_len = 0.0
    arm = 0.0
    lo, hi = c.arm_length_range_m
    for _ in range(100):  # redraw whole arms until the length is in the study's range
        upper = rng.gauss(c.upper_arm_m[k], c.segment_sd_m)
        forearm_hand = rng.gauss(c.forearm_hand_m[k], c.segment_sd_m)
        curl = rng.gauss(c.curl_m[k], 0.005)
        arm = upper + forearm_hand - curl - c.shoulder_point_m
        if lo <= arm <= hi:
            break
    arm = min(max(arm, lo), hi)
    fist_len = rng.gauss(c.fist_length_m[k], 0.005)
    breadth = rng.gauss(c.hand_breadth_m[k], c.hand_breadth_sd_m)
    girth_sd = c.girth_sd_fraction

    def radius(girth: tuple[float, float]) -> float:
        return rng.gauss(girth[k], girth_sd * girth[k]) / (2.0 * math.pi)

    r_wrist = radius(c.girth_wrist_m)
    thumb = rng.gauss(c.thumb_m, c.thumb_sd_m)
    body = Body(
        sex=sex,
        arm_length_m=arm,
        upper_arm_m=upper,
        fist_length_m=fist_len,
        fist_extent_m=breadth,
        wrist_drop_m=max(0.005, (breadth - 2.0 * r_wrist) / 2.0 + thumb),
        r_wrist_m=r_wrist,
        r_forearm_m=radius(c.girth_forearm_m),
        r_elbow_m=radius(c.girth_elbow_m),
        r_biceps_m=radius(c.girth_biceps_m),
        r_shoulder_m=rng.gauss(c.shoulder_half_m[k], girth_sd * c.shoulder_half_m[k]),
        alpha_factor=rng.gauss(1.0, c.alpha_sd),
        beta_factor=rng.gauss(1.0, c.beta_sd),
        hold_sd_m=rng.uniform(*c.hold_sd_range_m),
        sway_m=rng.uniform(*c.sway_range_m),
        sway_period_s=rng.uniform(*c.sway_period_range_s),
        tilt_speed_fraction=rng.uniform(*c.tilt_speed_fraction_range),
        lift_fraction=rng.uniform(*c.lift_fraction_range),
    )
    fist_height = _clipped(rng, c.fist_height_m, c.fist_height_sd_m, *c.fist_height_range_m)
    entry = Participant(
        format="trialrunner.participant/1",
        id=sim_id(number),
        number=number,
        arm_length_cm=round(arm * 100.0, 1),
        fist_height_cm=round(fist_height * 100.0, 1),
        handedness="left" if rng.random() < c.p_left_handed else "right",
        consent=Consent(status="given", form_version="1"),
    )
    return SimParticipant(entry=entry, body=body)
