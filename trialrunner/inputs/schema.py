"""JSON Schemas of the input formats, generated from the models (never written by hand).

``docs/protocol.schema.json`` is ``schema_text("protocol")``; a test keeps the file
equal to it. Editors use it through the YAML language server's first-line comment
``# yaml-language-server: $schema=<path or URL>``.
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel

from trialrunner.inputs.participant import PARTICIPANT_FORMAT, Participant
from trialrunner.inputs.protocol.model import FORMAT, Protocol
from trialrunner.inputs.rig import RIG_FORMAT, Rig

Kind = Literal["protocol", "participant", "rig"]
MODELS: dict[Kind, tuple[type[BaseModel], str]] = {
    "protocol": (Protocol, FORMAT),
    "participant": (Participant, PARTICIPANT_FORMAT),
    "rig": (Rig, RIG_FORMAT),
}
DIALECT = "https://json-schema.org/draft/2020-12/schema"


def json_schema(kind: Kind = "protocol") -> dict[str, Any]:
    model, fmt = MODELS[kind]
    schema = model.model_json_schema(mode="validation")
    return {"$schema": DIALECT, "title": f"{fmt} ({kind} file)", **_without_title(schema)}


def _without_title(schema: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in schema.items() if k != "title"}


def schema_text(kind: Kind = "protocol") -> str:
    """The schema as stable, diff-friendly JSON text (ends with a newline)."""
    return json.dumps(json_schema(kind), indent=2, ensure_ascii=False) + "\n"
