"""The participant registry entry (format ``trialrunner.participant/1``).

A participant is a pseudonym and the few body measurements the trials need. The
key that links a pseudonym to a person is kept outside this tool (see
``participants/README.md``); the schema forbids every field it does not name, so
no name, e-mail, birth date or free-text note can slip into a registry file.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from trialrunner.protocol.model import Strict

PARTICIPANT_FORMAT = "trialrunner.participant/1"
DEFAULT_ID_PATTERN = r"^P[0-9]{1,6}$"
SIM_ID_PATTERN = r"^SIM[0-9]{2,6}$"


class Consent(Strict):
    status: Literal["given", "pending", "withdrawn"] = Field(
        description="Consent status; trials run only with 'given'."
    )
    form_version: str = Field(min_length=1, description="Version of the consent form signed.")


class Participant(Strict):
    format: Literal["trialrunner.participant/1"] = Field(description="Format and version.")
    id: str = Field(
        pattern=r"^[A-Z][A-Z0-9]{1,15}$",
        description="Pseudonymous ID (default pattern P + digits, e.g. P07).",
    )
    number: int = Field(ge=1, le=100000, description="Enrollment number (parity, Latin square).")
    arm_length_cm: float = Field(
        gt=30, le=120, description="Fist to shoulder along the arm (cm): the trial length."
    )
    fist_height_cm: float = Field(
        ge=0, le=250, description="Height of the top of the fist in the robot frame (cm)."
    )
    handedness: Literal["right", "left", "ambidextrous"] = Field(description="Dominant hand.")
    consent: Consent

    def consents_to(self, form_version: str) -> bool:
        return self.consent.status == "given" and self.consent.form_version == form_version
