"""The authoring guide and the shipped JSON Schema cannot drift from the models."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from trialrunner.inputs.files import parse_file
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.reference import generated_section, reference_markdown
from trialrunner.inputs.schema import MODELS, json_schema, schema_text

REPO = Path(__file__).resolve().parent.parent.parent
GUIDE = REPO / "docs" / "protocols.md"


def test_shipped_schema_matches_the_models() -> None:
    assert (REPO / "docs" / "protocol.schema.json").read_text() == schema_text("protocol"), (
        "docs/protocol.schema.json is stale: "
        "trialrunner protocol schema > docs/protocol.schema.json"
    )


def test_guide_reference_matches_the_models() -> None:
    assert generated_section(GUIDE.read_text()) == reference_markdown().strip("\n"), (
        "docs/protocols.md is stale: python -m trialrunner.inputs.reference docs/protocols.md"
    )


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_every_field_has_a_meaning_in_the_guide(kind: str) -> None:
    schema = json_schema(kind)  # type: ignore[arg-type]
    text = GUIDE.read_text()
    for name, model in [("", schema), *schema.get("$defs", {}).items()]:
        for field, spec in model.get("properties", {}).items():
            assert spec.get("description"), f"{kind} {name}.{field} has no description"
            assert re.search(rf"^\| `{field}` \|", text, re.MULTILINE), field


def test_guide_shows_the_schema_line_the_shipped_protocols_use() -> None:
    line = "# yaml-language-server: $schema=../docs/protocol.schema.json"
    assert line in GUIDE.read_text()
    for protocol in (REPO / "protocols").glob("*.yaml"):
        assert protocol.read_text().splitlines()[0] == line, protocol


def test_schema_rejects_what_the_models_reject() -> None:
    schema = json_schema("protocol")
    assert schema["additionalProperties"] is False
    defs = schema["$defs"]
    assert all(d.get("additionalProperties") is False for d in defs.values() if "properties" in d)
    assert defs["SafetySpec"]["properties"]["force_limit_n"]["exclusiveMinimum"] == 0


def test_registry_readme_example_is_a_valid_entry() -> None:
    text = (REPO / "participants" / "README.md").read_text()
    example = re.search(r"```yaml\n(.*?)```", text, re.DOTALL)
    assert example is not None
    participant, _ = parse_file(Participant, example.group(1), "README example")
    assert participant.id == "P07" and participant.consents_to("1")
