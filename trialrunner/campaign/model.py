"""The campaign file (``trialrunner.campaign/1``): which sessions, which faults, drawn how.

A campaign runs ``sessions`` dry runs of ``protocol`` on ``rig`` (a simulated rig),
each under faults drawn at random for it: a kind (by ``weight``), an onset time
(uniform in ``at_s``) and a duration (uniform in the kind's ``duration_s``), and
for the force spike its size. Everything is drawn from ``seed`` and the session's
number, so a campaign (and each of its sessions) runs again exactly. The schema is
``docs/campaign.schema.json`` (``python -m trialrunner.campaign.model`` writes it);
the campaign reference is in ``docs/safety.md``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.files import load_file
from trialrunner.sim.faults import KINDS

FORMAT = "trialrunner.campaign/1"
Range = Annotated[tuple[float, float], Field(description="[low, high], inclusive")]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _check_range(value: tuple[float, float] | None, what: str) -> tuple[float, float] | None:
    if value is not None and not 0 <= value[0] <= value[1]:
        raise ValueError(f"{what} must be [low, high] with 0 <= low <= high")
    return value


class FaultDraw(_Strict):
    kind: str = Field(
        description="A simulated fault, 'DEVICE COMMAND' (dry-run --help lists them)."
    )
    weight: float = Field(1.0, gt=0, description="Relative chance of this kind.")
    duration_s: Range | None = Field(
        None, description="Duration drawn uniformly in this range (s); kinds without one ignore it."
    )
    magnitude: Range | None = Field(
        None, description="ati-rdt spike: the added force (N); touchboard spike: counts."
    )

    @field_validator("kind")
    @classmethod
    def _known(cls, value: str) -> str:
        if value not in KINDS:
            raise ValueError(f"unknown fault kind {value!r}; one of: {', '.join(KINDS)}")
        return value

    @model_validator(mode="after")
    def _ranges(self) -> FaultDraw:
        _check_range(self.duration_s, "duration_s")
        _check_range(self.magnitude, "magnitude")
        return self


class Campaign(_Strict):
    format: Literal["trialrunner.campaign/1"] = Field(description="The file format.")
    protocol: Path = Field(description="The protocol, relative to the campaign file.")
    rig: Path = Field(Path("rigs/sim.yaml"), description="A simulated rig, relative to the file.")
    sessions: int = Field(ge=1, le=1_000_000, description="How many sessions to run.")
    seed: int = Field(0, ge=0, description="Seed of every draw.")
    participants: int = Field(
        20, ge=1, le=99, description="Simulated participants drawn from SIM01…SIMnn."
    )
    at_s: Range = Field((5.0, 200.0), description="Fault onset, session time (s).")
    faults_per_session: int = Field(1, ge=0, le=5, description="Faults drawn per session.")
    control_fraction: float = Field(
        0.0, ge=0, le=1, description="Share of sessions run with no fault (a baseline)."
    )
    faults: list[FaultDraw] = Field(
        default_factory=list, description="The kinds to draw; empty: every simulated kind."
    )

    @model_validator(mode="after")
    def _ranges(self) -> Campaign:
        _check_range(self.at_s, "at_s")
        return self


def load_campaign(path: Path) -> Campaign:
    """The campaign file, validated (located errors, exit 2); its paths made absolute."""
    file = str(path)
    loaded = load_file(Campaign, path, "campaign")
    campaign, doc = loaded.model, loaded.document
    base = path.resolve().parent
    for name in ("protocol", "rig"):
        target = base / getattr(campaign, name)
        if not target.is_file():
            line, col = doc.locate((name,))
            raise InputError([Problem(file, line, col, name, f"no such file: {target}")])
    return campaign.model_copy(
        update={"protocol": (base / campaign.protocol).resolve(),
                "rig": (base / campaign.rig).resolve()}
    )  # fmt: skip


def write_schema(path: Path) -> None:
    schema = Campaign.model_json_schema()
    schema["$schema"] = "https://json-schema.org/draft/2020-12/schema"
    schema["title"] = "trialrunner campaign file (trialrunner.campaign/1)"
    path.write_text(json.dumps(schema, indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    write_schema(Path(sys.argv[1] if len(sys.argv) > 1 else "docs/campaign.schema.json"))
