"""The participant registry entry (format ``trialrunner.participant/1``).

A participant is a pseudonym and the few body measurements the trials need. The
key that links a pseudonym to a person is kept outside this tool (see
``participants/README.md``); the schema forbids every field it does not name, so
no name, e-mail, birth date or free-text note can slip into a registry file.
"""

from __future__ import annotations

import re
from typing import Literal

from pydantic import Field

from trialrunner.errors import InputError
from trialrunner.inputs.bounds import LengthCm, PositionCm, ShortText
from trialrunner.inputs.strict import Strict

PARTICIPANT_FORMAT = "trialrunner.participant/1"
ID_PATTERN = r"^[A-Z][A-Z0-9]{1,15}$"  # any pseudonym the format can hold
DEFAULT_ID_PATTERN = r"^P[0-9]{1,6}$"  # what a registry accepts unless told otherwise
SIM_ID_PATTERN = r"^SIM[0-9]{2,6}$"  # simulated participants: never in a registry
PARTICIPANT_PATTERN_HELP = {
    ID_PATTERN: "an upper-case letter, then 1 to 15 upper-case letters or digits "
    "(a pseudonym such as P07, never a name)",
    DEFAULT_ID_PATTERN: "'P' and 1 to 6 digits, e.g. P07",
}
# Simulated participants span the paper's arm lengths (0.65–0.76 m), deterministically.
SIM_ARM_LENGTHS_CM = tuple(float(cm) for cm in range(65, 77))
SIM_FIST_HEIGHT_CM = 80.0
# ASSUMPTION: a simulated forearm (fist to elbow) is 52 % of the fist-to-shoulder
# length, the upper arm the rest; simulated legs are not given (the simulator has none).
SIM_FOREARM_SHARE = 0.52
# Registry numbers a protocol (format /2.1) may use as values: `participant.<name>`.
PARTICIPANT_VALUES = ("arm_length_cm", "fist_height_cm", "forearm_length_cm",
                      "upper_arm_length_cm", "leg_length_cm", "lower_leg_length_cm")  # fmt: skip
MAX_NUMBER = 100_000


class Consent(Strict):
    status: Literal["given", "pending", "withdrawn"] = Field(
        description="Consent status; trials run only with 'given'."
    )
    form_version: ShortText = Field(
        max_length=32, description="Version of the consent form signed."
    )


class Participant(Strict):
    format: Literal["trialrunner.participant/1"] = Field(description="Format and version.")
    id: str = Field(
        pattern=ID_PATTERN,
        description="Pseudonymous ID (default pattern P + digits, e.g. P07).",
    )
    number: int = Field(
        ge=1, le=MAX_NUMBER, description="Enrollment number (parity, Latin square)."
    )
    arm_length_cm: LengthCm = Field(
        gt=30, le=120, description="Fist to shoulder along the arm (cm): the trial length."
    )
    fist_height_cm: PositionCm = Field(
        ge=0, le=250, description="Height of the top of the fist in the robot frame (cm)."
    )
    forearm_length_cm: LengthCm | None = Field(
        None,
        gt=5,
        le=80,
        description="Fist to elbow along the forearm (cm), for pulls "
        "that end at the elbow (optional).",
    )
    upper_arm_length_cm: LengthCm | None = Field(
        None, gt=5, le=80, description="Elbow to shoulder (cm), optional."
    )
    leg_length_cm: LengthCm | None = Field(
        None, gt=30, le=150, description="Heel to hip along the leg (cm), optional."
    )
    lower_leg_length_cm: LengthCm | None = Field(
        None, gt=10, le=80, description="Heel to knee (cm), optional."
    )
    handedness: Literal["right", "left", "ambidextrous"] = Field(description="Dominant hand.")
    consent: Consent = Field(description="Consent status and the form version signed.")

    def values(self) -> dict[str, float]:
        """The measurements a protocol may use as ``participant.<name>`` (those given)."""
        return {n: float(v) for n in PARTICIPANT_VALUES if (v := getattr(self, n)) is not None}

    def consents_to(self, form_version: str) -> bool:
        return self.consent.status == "given" and self.consent.form_version == form_version


def simulated_participant(pid: str, consent_form_version: str = "1") -> Participant:
    """A participant for dry runs: SIMnn has number nn and an arm length from the
    paper's range (65 + (nn-1) mod 12 cm); no registry entry needed."""
    if not re.fullmatch(SIM_ID_PATTERN, pid):
        raise InputError(f"{pid!r} is not a simulated participant id (SIM01, SIM02, …)")
    number = int(pid[3:])
    if not 1 <= number <= MAX_NUMBER:
        raise InputError(f"{pid}: simulated participant numbers run from 1 to {MAX_NUMBER}")
    arm = SIM_ARM_LENGTHS_CM[(number - 1) % len(SIM_ARM_LENGTHS_CM)]
    return Participant(
        format="trialrunner.participant/1",
        id=pid,
        number=number,
        arm_length_cm=arm,
        fist_height_cm=SIM_FIST_HEIGHT_CM,
        forearm_length_cm=round(arm * SIM_FOREARM_SHARE, 1),
        upper_arm_length_cm=round(arm * (1 - SIM_FOREARM_SHARE), 1),
        handedness="right",
        consent=Consent(status="given", form_version=consent_form_version),
    )
