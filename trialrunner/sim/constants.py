"""Every constant of the simulated rig in one typed, frozen model, with its provenance.

``SimConstants()`` is the simulation the project ships; a study of the simulation
itself changes constants by dotted name::

    SimConstants().with_overrides({"garment.hang_fraction": 0.75})

An unknown name is refused with the list of valid ones; a value out of its range is
refused naming the constant. The dry run (``dryrun.DryRunJob.constants``) threads
the model through the participants, arm, motion, manipulator, garment, sensing,
world and device models, and a session's manifest records the overrides
(``sim_constants``), so a resumed dry run runs the same simulation.

Each constant says where its value comes from (``Provenance``):

- ``paper``: stated in Erickson et al. 2018 (or the lab's study script);
- ``literature``: a published reference other than the paper (ANSUR II
  anthropometry, sensor datasheets, textbook material properties);
- ``measured``: measured from the real calibration sweeps shipped in
  ``tests/data/hrl-calibration``;
- ``fitted``: tuned so that the simulation reproduces one of the paper's outcomes
  (which one is in its description): such a finding is *not* a prediction of the sim;
- ``chosen``: a plausible value picked by the modeller, neither measured nor fitted;
- ``assumed``: a behaviour no source quantifies (drift, learning, a wrong answer,
  drop-out): off (0) by default, or a guess, and there to be swept.

``docs/validation.md`` lists them all, and which of the paper's findings each one
moves (``bench/validate_sim.py`` measures it).
"""

from __future__ import annotations

import difflib
import json
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass
from enum import StrEnum
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, JsonValue, ValidationError

from trialrunner.errors import InputError

_NonNegative = Annotated[float, Field(ge=0)]
Pair = tuple[_NonNegative, _NonNegative]  # (men, women) or (low, high)


class Provenance(StrEnum):
    PAPER = "paper"
    LITERATURE = "literature"
    MEASURED = "measured"
    FITTED = "fitted"
    CHOSEN = "chosen"
    ASSUMED = "assumed"


def _c(default: Any, unit: str, provenance: Provenance, source: str, **bounds: Any) -> Any:
    """A constant: its default, unit, provenance and where the number comes from."""
    extra: dict[str, JsonValue] = {"unit": unit, "provenance": provenance.value}
    return Field(default, description=source, json_schema_extra=extra, **bounds)


P, L, M, F, C, A = (
    Provenance.PAPER,
    Provenance.LITERATURE,
    Provenance.MEASURED,
    Provenance.FITTED,
    Provenance.CHOSEN,
    Provenance.ASSUMED,
)


class _Group(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Population(_Group):
    """Who the simulated participants are (``participants.py``)."""

    p_woman: float = _c(0.3, "1", P, "3 of the paper's 10 participants were women", ge=0, le=1)
    arm_length_range_m: Pair = _c((0.65, 0.76), "m", P, "the paper's arm lengths, 65-76 cm")
    upper_arm_m: Pair = _c((0.36, 0.33), "m", L, "shoulder-elbow length, ANSUR II means (m, f)")
    forearm_hand_m: Pair = _c((0.48, 0.44), "m", L, "elbow-fingertip, ANSUR II means (m, f)")
    segment_sd_m: float = _c(0.02, "m", L, "s.d. of both segment lengths, ANSUR II", ge=0)
    curl_m: Pair = _c((0.09, 0.08), "m", C, "fist shortens the arm by ~0.45 hand length")
    shoulder_point_m: float = _c(0.03, "m", C, "shoulder point in front of the acromion", ge=0)
    hand_breadth_m: Pair = _c((0.089, 0.079), "m", L, "fist's vertical extent, ANSUR II")
    hand_breadth_sd_m: float = _c(0.004, "m", L, "s.d. of hand breadth, ANSUR II", ge=0)
    fist_length_m: Pair = _c((0.100, 0.092), "m", C, "knuckles to wrist")
    girth_wrist_m: Pair = _c((0.17, 0.15), "m", L, "wrist circumference, ANSUR II")
    girth_forearm_m: Pair = _c((0.29, 0.25), "m", L, "forearm circumference, ANSUR II")
    girth_elbow_m: Pair = _c((0.27, 0.24), "m", L, "elbow circumference, ANSUR II")
    girth_biceps_m: Pair = _c((0.33, 0.28), "m", L, "biceps circumference, ANSUR II")
    shoulder_half_m: Pair = _c((0.060, 0.055), "m", C, "deltoid vertical half-thickness")
    girth_sd_fraction: float = _c(0.05, "1", L, "relative s.d. of each girth", ge=0, le=0.5)
    thumb_m: float = _c(0.003, "m", C, "the thumb above the fist's knuckle row (mean)")
    thumb_sd_m: float = _c(0.004, "m", C, "s.d. of the thumb's height", ge=0)
    alpha_sd: float = _c(
        0.03, "1", F, "between-person s.d. of the coupling alpha; fitted to the paper's "
        "'distance s.d. < 0.2 cm' across participants", ge=0, le=0.5,
    )  # fmt: skip
    beta_sd: float = _c(
        0.05, "1", F, "between-person s.d. of beta; fitted with alpha_sd to the same "
        "< 0.2 cm", ge=0, le=0.5,
    )  # fmt: skip
    fist_height_m: float = _c(0.80, "m", C, "robot-frame z of the fist top (mean)")
    fist_height_sd_m: float = _c(0.04, "m", C, "s.d. of the fist height", ge=0)
    fist_height_range_m: Pair = _c((0.70, 0.90), "m", C, "fist heights kept within")
    hold_sd_range_m: Pair = _c(
        (0.005, 0.010), "m", C, "per-person s.d. of where the fist is held from the mark"
    )
    sway_range_m: Pair = _c((0.001, 0.004), "m", C, "amplitude of a 'still' arm's sway")
    sway_period_range_s: Pair = _c((3.0, 8.0), "s", C, "period of the sway")
    tilt_speed_fraction_range: Pair = _c(
        (0.9, 1.0), "1", C, "share of the protocol's max hand speed used when tilting"
    )
    lift_fraction_range: Pair = _c(
        (0.5, 0.9), "1", C, "share of a hand movement made by lifting the whole arm"
    )
    p_left_handed: float = _c(0.1, "1", C, "recorded handedness only", ge=0, le=1)


class ArmShape(_Group):
    """The tapered arm and the plate (``arm.py``)."""

    plate_length_m: float = _c(0.115, "m", P, "the paper's electrode, 11.5 cm along", gt=0)
    wrist_gap_m: float = _c(0.02, "m", C, "fist's back edge to the wrist's narrowest", gt=0)
    shoulder_cap_m: float = _c(0.08, "m", C, "flat shoulder cap past the shoulder", ge=0)


class Motion(_Group):
    """How participants move in the random-tilt demos (``motion.py``)."""

    start_delay_range_s: Pair = _c(
        (1.3, 2.5), "s", C, "the tilt starts this long after the robot starts pulling"
    )
    pause_range_s: Pair = _c((0.0, 0.2), "s", C, "pause between moves")
    ramp_s: float = _c(0.3, "s", C, "speed ramp at each end of a move", gt=0)
    min_move_m: float = _c(0.04, "m", C, "smallest move to a new target", gt=0)
    cruise_fraction_range: Pair = _c((0.85, 1.0), "1", C, "per-move share of the speed")


class ManipulatorModel(_Group):
    """The compliant low-gain arm (``manipulator.py``)."""

    tau_s: float = _c(
        0.12, "s", C, "each of two lags; the PR2 on low gains ('~0.1-0.2 s')", gt=0, le=2
    )
    sag_tau_s: float = _c(0.8, "s", C, "how fast the z loop's integral catches up", gt=0)
    kappa0_s: float = _c(
        0.35, "s", F, "start-of-motion sag gain; fitted to the paper's 1.2 cm start bump",
        ge=0,
    )  # fmt: skip
    reach0_m: float = _c(0.75, "m", C, "reach at which the sag gain is kappa0", gt=0)
    sag_trial_sd: float = _c(
        0.45, "1", F, "trial-to-trial s.d. of the sag; fitted to the bump's +-0.5 cm", ge=0
    )
    position_decimals: int = _c(
        6, "digits", C, "measured pose reported to 1 um (finer than any arm's kinematics)",
        ge=0, le=9,
    )  # fmt: skip


class Garment(_Group):
    """The sleeve on the tool: what the fist does to it and its forces (``garment.py``)."""

    top_below_plate_m: float = _c(
        0.03, "m", F, "opening's top edge below the plate; with hang_fraction fitted so "
        "open loop succeeds from 5 and 10 cm and fails from 15 and 20 cm", ge=0,
    )  # fmt: skip
    hang_fraction: float = _c(
        0.75, "1", F, "held opening hangs this share of its width below its top; fitted "
        "(0.6 fails 10 cm starts, 0.9 makes 15 cm starts succeed)", gt=0, le=2,
    )  # fmt: skip
    slide_top_m: float = _c(
        0.02, "m", F, "a hem within this of the fist top rides over (missed); fitted to "
        "'15 cm caught, 20 cm missed'", ge=0,
    )  # fmt: skip
    slide_bottom_m: float = _c(
        0.03, "m", F, "a hem this close to the fist bottom slides under (entered); fitted "
        "with slide_top_m", ge=0,
    )  # fmt: skip
    shoulder_margin_m: float = _c(
        0.06, "m", C, "success: the armhole within this of the shoulder", ge=0
    )
    catch_slack_m: float = _c(0.01, "m", C, "slack before a caught sleeve goes taut", ge=0)
    catch_stiffness_n_m: float = _c(
        400.0, "N/m", C, "woven fabric in series with a yielding arm (~10 N 10 cm after a "
        "catch)", gt=0,
    )  # fmt: skip
    held_weight_n: float = _c(2.0, "N", L, "half a ~0.4 kg hospital gown", ge=0)
    body_drag_n: float = _c(0.3, "N", C, "drag of the gown body", ge=0)
    drag_q0_n_m: float = _c(5.0, "N/m", C, "sleeve drag per engaged metre at girth = circ.")
    missed_drag_n: float = _c(0.3, "N", C, "a missed sleeve dragging over the arm", ge=0)


class Sensing(_Group):
    """The Touch Board's FDAT from distance (``sensing.py``); a rig may override some."""

    alpha_m: float = _c(0.8438, "m*count", P, "the paper's fit, alpha = 84.38 (cm)", gt=0)
    beta_counts: float = _c(4.681, "count", P, "the paper's fit, beta = 4.681", gt=0)
    d0_m: float = _c(
        0.002, "m", M, "keeps contact finite: saturation ~417 counts, the real sweeps read "
        "240-450 at contact", gt=0,
    )  # fmt: skip
    cotton_eps_r: float = _c(1.6, "1", L, "relative permittivity of dry cotton", ge=1)
    baseline_counts: float = _c(640.0, "count", C, "raw FDAT with nothing near", ge=100)
    noise_counts: float = _c(
        0.5, "count", M, "s.d. of the far-field noise (real sweeps: 0.45-0.7)", ge=0
    )
    noise_tau_s: float = _c(0.05, "s", M, "noise correlation (real FDAT steps ~20/s)", ge=0)
    filter_tau_s: float = _c(0.015, "s", C, "the MPR121's own filter", gt=0)
    drift_counts: float = _c(1.0, "count", C, "slow baseline drift (temperature)", ge=0)
    drift_period_s: float = _c(300.0, "s", C, "period of the drift", gt=0)


class ForceTorque(_Group):
    """The simulated ATI Mini45 (``devices.py``); a rig may override these."""

    noise_n: float = _c(0.05, "N", L, "white noise s.d. (Mini45 resolution 1/16 N)", ge=0)
    noise_nm: float = _c(0.002, "N*m", L, "torque noise s.d.", ge=0)
    bias_n: float = _c(2.0, "N", C, "scale of the untared offset per axis", ge=0)
    force_decimals: int = _c(
        3, "digits", C, "reported resolution 1 mN, 50x finer than the noise", ge=0, le=9
    )
    torque_decimals: int = _c(
        5, "digits", C, "reported resolution 0.01 mN*m, 200x finer than the noise", ge=0, le=9
    )


class Contact(_Group):
    """The tool, the plate touching the arm, and how participants react (``world.py``)."""

    tool_mass_kg: float = _c(0.45, "kg", C, "tool below the F/T sensor", ge=0)
    gripper_below_sensor_m: float = _c(0.06, "m", C, "lever arm of garment forces", ge=0)
    skin_stiffness_n_m: float = _c(1500.0, "N/m", L, "soft tissue over the forearm", gt=0)
    skin_friction: float = _c(0.4, "1", L, "plate on skin", ge=0)
    start_vx_m_s: float = _c(0.01, "m/s", C, "robot pulling along the arm: the motion cue")
    place_clearance_m: float = _c(0.20, "m", C, "robot this high: the fist is re-placed")
    withdraw_press_m: float = _c(0.002, "m", C, "pressed this deep (~3 N), a person reacts")
    withdraw_clear_m: float = _c(0.01, "m", C, "and lowers the arm until this clear", ge=0)
    withdraw_reaction_s: float = _c(0.3, "s", L, "reaction time", ge=0)
    withdraw_speed_m_s: float = _c(0.10, "m/s", C, "speed of pulling the arm away", gt=0)
    withdraw_max_m: float = _c(0.15, "m", C, "furthest the arm is pulled down", ge=0)


class Behaviour(_Group):
    """How participants and the operator behave beyond body size (``behaviour.py``).

    Each is a rate or a probability a sweep can set; the defaults are what the paper
    supports, or off where the model does not yet match the paper: no sudden movements
    (no setting measured by ``bench/fit_sudden.py`` gives the paper's few contacts in
    the demos with all of them under 5 N: docs/validation.md), no drift, learning,
    wrong answers or drop-out (the paper reports none)."""

    sudden_rate_per_min: float = _c(
        0.0, "1/min", A, "sudden arm movements while the participant moves the arm "
        "(random-tilt demos). Off by default: no setting measured gives the paper's count "
        "(3 in its gown demo, 2 in the cardigan's) with every contact under 5 N "
        "(bench/fit_sudden.py, seeds 0-3: at 3/min with the amplitude and speed below, "
        "0.8 gown-tilt contacts per 10 demos and half the gown contacts 6-11 N; at 12/min, "
        "4-6 cm, 6-10 cm/s, 0.8 per 10, still one of 8.7 N)", ge=0, le=600,
    )  # fmt: skip
    sudden_static_rate_per_min: float = _c(
        0.0, "1/min", A, "sudden movements while the arm is held still (static trials); "
        "the paper reports contacts only in the demos, so none", ge=0, le=600,
    )  # fmt: skip
    sudden_amplitude_range_m: Pair = _c(
        (0.04, 0.07), "m", A, "how far a sudden movement lifts (or drops) the hand"
    )
    sudden_speed_range_m_s: Pair = _c(
        (0.08, 0.15), "m/s", A, "peak hand speed of a sudden movement (a quick reach)"
    )
    sudden_hold_range_s: Pair = _c(
        (0.1, 0.4), "s", C, "how long the hand stays displaced before it comes back (the "
        "paper's contacts lasted 0.1-0.4 s)",
    )  # fmt: skip
    sudden_p_up: float = _c(
        0.5, "1", A, "share of sudden movements toward the plate (up)", ge=0, le=1
    )
    height_drift_sd_m: float = _c(
        0.0, "m", A, "fist-height drift: s.d. of the random walk of where the fist is held, "
        "per trial, over a session (fatigue, posture); none reported", ge=0, le=0.05,
    )  # fmt: skip
    learning_fraction: float = _c(
        0.0, "1", A, "learning: the share by which the placement error shrinks over the "
        "session (0: none, 0.5: to half)", ge=0, le=1,
    )  # fmt: skip
    learning_trials: float = _c(
        10.0, "trials", A, "learning: trials for the placement error to shrink by 63 % of "
        "learning_fraction", gt=0,
    )  # fmt: skip
    p_operator_wrong: float = _c(
        0.0, "1", A, "probability the operator records another outcome than what happened "
        "(the simulated operator's answer; the truth stays in the record's note)", ge=0, le=1,
    )  # fmt: skip
    p_dropout_per_trial: float = _c(
        0.0, "1", P, "probability a participant withdraws before each trial; all 10 of the "
        "paper's participants completed", ge=0, le=1,
    )  # fmt: skip


class SimConstants(_Group):
    """Every simulation constant, by group. Frozen: derive changed copies with
    ``with_overrides``."""

    population: Population = Population()
    arm: ArmShape = ArmShape()
    motion: Motion = Motion()
    manipulator: ManipulatorModel = ManipulatorModel()
    garment: Garment = Garment()
    sensing: Sensing = Sensing()
    force_torque: ForceTorque = ForceTorque()
    contact: Contact = Contact()
    behaviour: Behaviour = Behaviour()

    def with_overrides(self, overrides: Mapping[str, Any]) -> SimConstants:
        """A copy with the dotted names in ``overrides`` set (validated)."""
        valid = names()
        unknown = sorted(n for n in overrides if n not in valid)
        if unknown:
            raise SimConstantError("; ".join(_unknown_name(n, valid) for n in unknown))
        data = self.model_dump()
        for name, value in overrides.items():
            group, field = name.split(".")
            data[group][field] = value
        try:
            return SimConstants.model_validate(data)
        except ValidationError as exc:
            msgs = "; ".join(
                f"{'.'.join(str(p) for p in e['loc'])} = {overrides.get(_dotted(e['loc']))!r}: "
                f"{e['msg']}"
                for e in exc.errors()
            )
            raise SimConstantError(f"simulation constants: {msgs}") from None

    def get(self, name: str) -> Any:
        """The value of one constant by dotted name."""
        if name not in names():
            raise SimConstantError(_unknown_name(name, names()))
        group, field = name.split(".")
        return getattr(getattr(self, group), field)

    def overrides(self) -> dict[str, Any]:
        """The constants that differ from the shipped ones, by dotted name (JSON-able)."""
        base = SimConstants()
        out: dict[str, Any] = {}
        for c in constants():
            value = self.get(c.name)
            if value != base.get(c.name):
                out[c.name] = list(value) if isinstance(value, tuple) else value
        return out


class SimConstantError(InputError):
    """A simulation-constant override that names no constant or has a bad value."""


@dataclass(frozen=True, slots=True)
class ConstantInfo:
    name: str  # dotted
    default: Any
    unit: str
    provenance: Provenance
    source: str


def constants() -> Iterator[ConstantInfo]:
    """Every constant with its shipped value, unit, provenance and source, in order."""
    for group, gfield in SimConstants.model_fields.items():
        model = gfield.annotation
        assert isinstance(model, type) and issubclass(model, _Group)
        for name, field in model.model_fields.items():
            extra = field.json_schema_extra
            assert isinstance(extra, dict)
            yield ConstantInfo(
                f"{group}.{name}",
                field.default,
                str(extra["unit"]),
                Provenance(str(extra["provenance"])),
                field.description or "",
            )


def names() -> frozenset[str]:
    return _NAMES


def parse_override(text: str) -> tuple[str, Any]:
    """``"garment.hang_fraction=0.75"`` → (name, value); the value is JSON
    (a number, or ``[0.36,0.33]`` for a pair)."""
    name, sep, raw = text.partition("=")
    if not sep:
        raise SimConstantError(f"{text!r}: expected NAME=VALUE, e.g. garment.hang_fraction=0.75")
    try:
        value = json.loads(raw)
    except json.JSONDecodeError:
        raise SimConstantError(
            f"{text!r}: the value must be a number or a JSON list like [0.36,0.33]"
        ) from None
    return name.strip(), value


def _dotted(loc: tuple[int | str, ...]) -> str:
    return ".".join(str(p) for p in loc[:2])


_NAMES = frozenset(c.name for c in constants())
DEFAULT = SimConstants()


def _unknown_name(name: str, valid: Collection[str]) -> str:
    """'unknown constant' with the nearest names, or the group's names, not all ~90."""
    close = difflib.get_close_matches(name, valid, n=3, cutoff=0.6)
    if close:
        return f"unknown simulation constant {name!r}; did you mean {', '.join(close)}?"
    group = name.split(".")[0]
    same_group = sorted(n for n in valid if n.split(".")[0] == group)
    if same_group:
        return f"unknown simulation constant {name!r}; {group}.* has: {', '.join(same_group)}"
    groups = sorted({n.split(".")[0] for n in valid})
    return (
        f"unknown simulation constant {name!r}; names are GROUP.NAME with GROUP one of "
        f"{', '.join(groups)} (docs/validation.md lists them all)"
    )
