"""Every channel schema passes the rules of Foxglove's JSON-schema parser.

The rules are ported from ``parseJsonSchema`` in foxglove/studio,
``packages/mcap-support/src/parseJsonSchema.ts`` (commit 9abf665): Foxglove turns a
``jsonschema`` channel into message definitions with it, and a schema it throws on
means the topic cannot be shown. It requires, recursively:

- every object schema has ``"type": "object"`` and a ``properties`` map (it iterates
  ``Object.entries(schema.properties)``, which throws when there is none);
- every field is either a ``oneOf`` whose alternatives all have a numeric ``const``
  (an enum such as ``foxglove.LogLevel``), or has one ``type`` among ``boolean``,
  ``string`` (``contentEncoding`` absent or ``base64``), ``number``, ``integer``,
  ``object`` (recursing) or ``array``; anything else — ``"null"``, a type array such
  as ``["number", "null"]``, a missing type (``{"enum": [...]}``) — throws
  "Unsupported type";
- an array's ``items`` has one type among ``boolean``, ``string`` (without
  ``contentEncoding``), ``number``, ``integer`` or ``object`` (recursing).
"""

from __future__ import annotations

from typing import Any

import pytest

from trialrunner.recording import topics
from trialrunner.recording.topics import TOPICS


class Unsupported(Exception):
    pass


def foxglove_parse(schema: dict[str, Any], type_name: str, key_path: tuple[str, ...] = ()) -> None:
    """Raise Unsupported where Foxglove's ``addFieldsRecursive`` would throw."""
    if schema.get("type") != "object":
        raise Unsupported(f'Expected "type": "object" for schema {type_name}')
    properties = schema.get("properties")
    if not isinstance(properties, dict):
        raise Unsupported(f"{type_name}: no properties (Object.entries(undefined) throws)")
    for name, field in properties.items():
        where = ".".join((*key_path, name))
        if isinstance(field.get("oneOf"), list):
            if not all(isinstance(alt.get("const"), (int, float)) for alt in field["oneOf"]):
                raise Unsupported(f"Unsupported type for {where}: oneOf alternatives")
            continue
        kind = field.get("type")
        if kind in ("boolean", "number", "integer"):
            continue
        if kind == "string":
            if field.get("contentEncoding") not in (None, "base64"):
                raise Unsupported(f"Unsupported contentEncoding in {where}")
        elif kind == "object":
            foxglove_parse(field, f"{type_name}.{name}", (*key_path, name))
        elif kind == "array":
            _array_items(field.get("items") or {}, f"{type_name}.{name}", (*key_path, name))
        else:
            raise Unsupported(f"Unsupported type {kind!r} for {where}")


def _array_items(items: dict[str, Any], type_name: str, key_path: tuple[str, ...]) -> None:
    kind = items.get("type")
    if kind == "string" and items.get("contentEncoding") is not None:
        raise Unsupported(f"Unsupported contentEncoding for array item {'.'.join(key_path)}")
    if kind == "object":
        foxglove_parse(items, type_name, key_path)
    elif kind not in ("boolean", "string", "number", "integer"):
        raise Unsupported(f"Unsupported type {kind!r} for array item {'.'.join(key_path)}")


@pytest.mark.parametrize("topic", sorted(TOPICS))
def test_foxglove_parses_every_channel_schema(topic: str) -> None:
    spec = TOPICS[topic]
    foxglove_parse(spec.json_schema, spec.schema_name)


@pytest.mark.parametrize(
    "field",
    [
        {"type": ["number", "null"]},  # the old nullable fields
        {"enum": ["start", "end"]},  # the old /trial marker
        {"type": "null"},
        {"type": "object"},  # no properties: the old /trial spec
        {"type": "array", "items": {"type": ["string", "null"]}},
        {"oneOf": [{"const": "a"}]},
    ],
)
def test_the_port_rejects_what_foxglove_rejects(field: dict[str, Any]) -> None:
    with pytest.raises(Unsupported):
        foxglove_parse({"type": "object", "properties": {"f": field}}, "t")


def _walk(node: Any) -> list[Any]:
    out = [node]
    if isinstance(node, dict):
        for v in node.values():
            out += _walk(v)
    elif isinstance(node, list):
        for v in node:
            out += _walk(v)
    return out


@pytest.mark.parametrize("topic", sorted(TOPICS))
def test_no_schema_has_a_type_array_or_a_null_type(topic: str) -> None:
    for node in _walk(TOPICS[topic].json_schema):
        # (a properties map may name a field "type": SceneUpdate's line type)
        if isinstance(node, dict) and "type" in node and not isinstance(node["type"], dict):
            assert isinstance(node["type"], str) and node["type"] != "null", (topic, node)


def test_foxglove_topics_have_no_optional_field() -> None:
    """A well-known schema is Foxglove's: every field present, so an unknown value
    cannot be left out, and the recorder withholds such a message instead."""
    for topic in topics.WELL_KNOWN:
        for node in _walk(TOPICS[topic].json_schema):
            if isinstance(node, dict) and "required" in node:  # (time: as Foxglove's, none)
                assert sorted(node["required"]) == sorted(node["properties"]), topic
