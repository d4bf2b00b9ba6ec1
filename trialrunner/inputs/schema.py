"""JSON Schemas of the input formats, generated from the models (never written by hand).

``docs/protocol.schema.json`` is ``schema_text("protocol")``; a test keeps the file
equal to it, and another checks that it and ``protocol check`` agree on a corpus of
valid and invalid files (``tests/protocol/test_schema_agrees.py``). Editors use it
through the YAML language server's first-line comment
``# yaml-language-server: $schema=<path or URL>``.

pydantic's schema is the base. The protocol's is then given what the models check
in validators, wherever JSON Schema can say it:

- a discriminated union (a block by ``kind``, an order by ``mode``, a measure by
  ``type``) becomes ``if``/``then`` on the tag: a validator (and an editor) reports
  the wrong field inside the one member the tag names, not "not valid under any of
  the given schemas"; the ``discriminator`` annotation stays for tools that read it;
- factor levels, conditions cells and group values of each trial parameter carry its
  type and range (``d_desired_cm: [true, 5]`` and ``[99]`` fail), a choice its enum;
- exactly one of a stopping rule's counts, stop reasons as an enum, a block order
  that names at least two blocks or units (and none with ``listed``), a session
  order over at least two sessions, Likert anchors on the scale with both ends,
  at least one successful answer and no outcome the engine assigns, a motion's
  fields by its profile.

What no JSON Schema can say stays with ``check``: names that must refer to another
part of the file (methods, garments, blocks, measures, outcomes), uniqueness of ids
and keys, relations between numbers (the sensor model's pole, the workspace's reach,
``max`` above ``min``), the conditions file's contents, a format's version gating
nested fields, and YAML-level rules (duplicate keys, aliases, YAML 1.2 booleans).
"""

from __future__ import annotations

import json
from typing import Any, Literal

from pydantic import BaseModel

from trialrunner.inputs.participant import PARTICIPANT_FORMAT, PARTICIPANT_VALUES, Participant
from trialrunner.inputs.protocol.factors import PARAMETERS, Parameter, unit_of
from trialrunner.inputs.protocol.model import (
    FORMAT,
    FORMAT_2,
    FORMAT_21,
    PARTICIPANT_PREFIX,
    REPETITIONS_COLUMN,
    RESERVED_OUTCOMES,
    V2_BLOCK_FIELDS,
    V2_TOP_FIELDS,
    Protocol,
)
from trialrunner.inputs.rig import RIG_FORMAT, Rig
from trialrunner.types import StopReason

Kind = Literal["protocol", "participant", "rig"]
MODELS: dict[Kind, tuple[type[BaseModel], str]] = {
    "protocol": (Protocol, FORMAT_21),
    "participant": (Participant, PARTICIPANT_FORMAT),
    "rig": (Rig, RIG_FORMAT),
}
TITLES: dict[Kind, str] = {
    "protocol": f"{FORMAT_21} (protocol file; also reads /2 and /1)",
    "participant": f"{PARTICIPANT_FORMAT} (participant file)",
    "rig": f"{RIG_FORMAT} (rig file)",
}
DIALECT = "https://json-schema.org/draft/2020-12/schema"
Schema = dict[str, Any]


def json_schema(kind: Kind = "protocol") -> Schema:
    model, _ = MODELS[kind]
    schema = model.model_json_schema(mode="validation")
    schema = _tagged_unions(schema, schema.get("$defs", {}))
    schema = _closed_keys(schema)
    if kind == "protocol":
        _protocol_rules(schema["$defs"])
        schema["allOf"] = [_v1_rules(), _v2_rules()]
    return {"$schema": DIALECT, "title": TITLES[kind], **_without_title(schema)}


def _without_title(schema: Schema) -> Schema:
    return {k: v for k, v in schema.items() if k != "title"}


def schema_text(kind: Kind = "protocol") -> str:
    """The schema as stable, diff-friendly JSON text (ends with a newline)."""
    return json.dumps(json_schema(kind), indent=2, ensure_ascii=False) + "\n"


# --- discriminated unions ------------------------------------------------------------


def _tagged_unions(node: Any, defs: Schema) -> Any:
    """Every ``oneOf`` + ``discriminator`` rewritten as ``if``/``then`` on the tag."""
    if isinstance(node, list):
        return [_tagged_unions(x, defs) for x in node]
    if not isinstance(node, dict):
        return node
    node = {k: _tagged_unions(v, defs) for k, v in node.items()}
    disc = node.get("discriminator")
    if isinstance(disc, dict) and "oneOf" in node:
        node.pop("oneOf")
        node.update(_by_tag(disc["propertyName"], disc["mapping"], defs))
    return node


def _by_tag(tag: str, mapping: dict[str, str], defs: Schema) -> Schema:
    tags = sorted(mapping)
    targets: dict[str, list[str]] = {}
    for value, ref in mapping.items():
        targets.setdefault(ref, []).append(value)
    branches = []
    for ref, values in targets.items():
        member = defs[ref.rsplit("/", 1)[1]]
        named: Schema = {"required": [tag], "properties": {tag: {"enum": sorted(values)}}}
        default = member.get("properties", {}).get(tag, {}).get("default")
        cond = {"anyOf": [named, {"not": {"required": [tag]}}]} if default in values else named
        branches.append({"if": cond, "then": {"$ref": ref}})
    needs_tag = all(
        "default" not in defs[r.rsplit("/", 1)[1]].get("properties", {}).get(tag, {})
        for r in targets
    )
    out: Schema = {"type": "object", "properties": {tag: {"enum": tags}}, "allOf": branches}
    if needs_tag:
        out["required"] = [tag]
    return out


def _closed_keys(node: Any) -> Any:
    """A map whose keys have a pattern (names you define) refuses other keys too:
    pydantic writes ``patternProperties``, which alone lets any other key through."""
    if isinstance(node, list):
        return [_closed_keys(x) for x in node]
    if not isinstance(node, dict):
        return node
    node = {k: _closed_keys(v) for k, v in node.items()}
    patterns = node.get("patternProperties")
    if isinstance(patterns, dict) and len(patterns) == 1:
        (pattern,) = patterns
        node["propertyNames"] = {**node.get("propertyNames", {}), "pattern": pattern}
    return node


# --- what the models check in validators, said in JSON Schema --------------------------


def _parameter(p: Parameter, name: str) -> Schema:
    if p.kind == "number":
        number: Schema = {"type": "number", "minimum": p.low, "maximum": p.high}
        fields = [PARTICIPANT_PREFIX + f for f in PARTICIPANT_VALUES if unit_of(f) == unit_of(name)]
        if not fields:
            return {**number, "description": p.description}
        return {"anyOf": [number, {"enum": fields}], "description": p.description}
    if p.kind == "choice":
        return {"enum": list(p.choices), "description": p.description}
    return {"type": "string", "description": p.description}


ROW_REPETITIONS: Schema = {"type": "integer", "minimum": 1, "maximum": 100,
                           "description": "/2.1: how often this row runs"}  # fmt: skip


def _protocol_rules(defs: Schema) -> None:
    params = {name: _parameter(p, name) for name, p in PARAMETERS.items()}
    block = defs["TrialBlock"]["properties"]
    block["factors"]["properties"] = {
        **{n: {"type": "array", "items": s} for n, s in params.items()},
        REPETITIONS_COLUMN: False,  # per block or per row, never a factor
    }
    block["factors"]["additionalProperties"]["uniqueItems"] = True
    for name in ("methods", "start_heights_cm"):
        block[name]["anyOf"][0]["uniqueItems"] = True
    defs["Variable"]["properties"]["levels"]["anyOf"][0]["uniqueItems"] = True
    defs["BlockOrder"]["properties"]["blocks"]["uniqueItems"] = True
    block["conditions"]["items"]["properties"] = {**params, REPETITIONS_COLUMN: ROW_REPETITIONS}
    defs["Group"]["properties"]["sets"]["properties"] = params
    defs["RuleCount"]["oneOf"] = [
        {"required": ["stop_reason"], "properties": {"stop_reason": {"type": "string"}}},
        {"required": ["outcome"], "properties": {"outcome": {"minItems": 1}}},
        {"required": ["failure"], "properties": {"failure": {"const": True}}},
    ]
    defs["RuleCount"]["properties"]["stop_reason"]["anyOf"] = [
        {"enum": sorted(str(r) for r in StopReason)},
        {"type": "null"},
    ]
    defs["BlockOrder"]["allOf"] = [_block_order()]
    defs["Design"]["allOf"] = [
        {
            "if": _has(
                "session_order",
                {"properties": {"mode": {"const": "latin_square"}}, "required": ["mode"]},
            ),
            "then": {"required": ["sessions"], "properties": {"sessions": {"minItems": 2}}},
        }
    ]
    defs["LikertMeasure"]["allOf"] = [_anchors(k) for k in range(2, 12)]
    answers = defs["OutcomeQuestion"]["properties"]["answers"]
    answers["contains"] = {"required": ["success"], "properties": {"success": {"const": True}}}
    defs["Answer"]["properties"]["outcome"]["not"] = {"enum": sorted(RESERVED_OUTCOMES)}
    defs["MotionSpec"]["allOf"] = _motion()


def _v1_rules() -> Schema:
    """Format /1: no field of a later format; a trial block names its methods, start
    heights and garment (/2 may set them as factors)."""
    trial = {"required": ["kind"], "properties": {"kind": {"enum": ["practice", "trial", "demo"]}}}
    block: Schema = {
        "properties": {**{f: False for f in V2_BLOCK_FIELDS}, "outcome_question": False,
                       "kind": {"enum": ["practice", "trial", "demo", "calibration"]}},
        "if": trial,
        "then": {"required": ["methods", "start_heights_cm", "garment"]},
    }  # fmt: skip
    return {
        "if": {"required": ["format"], "properties": {"format": {"const": FORMAT}}},
        "then": {"properties": {**{f: False for f in V2_TOP_FIELDS},
                                "blocks": {"items": block}}},
    }  # fmt: skip


def _v2_rules() -> Schema:
    """Format /2: none of the fields /2.1 adds."""
    no: Schema = {"properties": {"simulation": False}}
    return {
        "if": {"required": ["format"], "properties": {"format": {"const": FORMAT_2}}},
        "then": {"properties": {
            "blocks": {"items": {"properties": {"outcome_question": False}}},
            "variables": {"additionalProperties": {"properties": {"levels": False}}},
            "measures": {"additionalProperties": no, "patternProperties": {".*": no}},
            "design": {"properties": {"session_order": False,
                                      "block_order": {"properties": {"units": False}}}},
        }},
    }  # fmt: skip


def _has(field: str, schema: Schema) -> Schema:
    return {"required": [field], "properties": {field: schema}}


def _block_order() -> Schema:
    permuting = {"required": ["mode"],
                 "properties": {"mode": {"enum": ["latin_square", "randomized"]}}}  # fmt: skip
    none = {"maxItems": 0}
    return {
        "if": permuting,
        "then": {"anyOf": [
            {"required": ["blocks"], "properties": {"blocks": {"minItems": 2}, "units": none}},
            {"required": ["units"], "properties": {"units": {"minItems": 2}, "blocks": none}},
        ]},
        "else": {"properties": {"blocks": none, "units": none}},
    }  # fmt: skip


def _anchors(points: int) -> Schema:
    def end(k: int) -> Schema:
        return {"contains": {"properties": {"point": {"const": k}}}}

    return {
        "if": {"required": ["points"], "properties": {"points": {"const": points}}},
        "then": {"properties": {"anchors": {
            "items": {"properties": {"point": {"maximum": points}}},
            "allOf": [end(1), end(points)],
        }}},
    }  # fmt: skip


def _motion() -> list[Schema]:
    def profile(name: str) -> Schema:
        return {"required": ["profile"], "properties": {"profile": {"const": name}}}

    return [
        {"if": profile("random_tilt"),
         "then": {"required": ["amplitude_cm"],
                  "properties": {"amplitude_cm": {"exclusiveMinimum": 0}}}},
        {"if": profile("scripted"),
         "then": {"required": ["waypoints"], "properties": {"waypoints": {"minItems": 2}}},
         "else": {"properties": {"waypoints": {"maxItems": 0}}}},
    ]  # fmt: skip
