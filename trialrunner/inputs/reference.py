"""The field reference of the authoring guide, generated from the JSON Schema.

``docs/protocols.md`` holds the output of :func:`reference_markdown` between two
marker comments; a test fails when the models change and the guide does not. To
update the guide: ``python -m trialrunner.inputs.reference docs/protocols.md``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from trialrunner.inputs.schema import Kind, json_schema

BEGIN = "<!-- BEGIN GENERATED REFERENCE (python -m trialrunner.inputs.reference) -->"
END = "<!-- END GENERATED REFERENCE -->"
SECTIONS: list[tuple[Kind, str]] = [
    ("protocol", "Protocol files (`protocols/*.yaml`)"),
    ("participant", "Participant files (`participants/<ID>.yaml`)"),
    ("rig", "Rig files (`rigs/*.yaml`)"),
]


def reference_markdown() -> str:
    parts: list[str] = []
    for kind, title in SECTIONS:
        schema = json_schema(kind)
        defs: dict[str, Any] = schema.get("$defs", {})
        parts.append(f"### {title}\n")
        order = [("", schema), *_reachable(schema, defs)]
        for name, model in order:
            parts.append(_table(name or kind, model, defs, top=not name))
    return "\n".join(parts)


def _refs(node: Any) -> list[str]:
    """Names of the $defs a schema fragment refers to, in order of appearance."""
    if isinstance(node, dict):
        found = [node["$ref"].rsplit("/", 1)[-1]] if "$ref" in node else []
        for value in node.values():
            found += _refs(value)
        return found
    if isinstance(node, list):
        return [r for item in node for r in _refs(item)]
    return []


def _reachable(schema: dict[str, Any], defs: dict[str, Any]) -> list[tuple[str, dict[str, Any]]]:
    seen: list[str] = []
    queue = _refs(schema.get("properties", {}))
    while queue:
        name = queue.pop(0)
        if name in seen:
            continue
        seen.append(name)
        queue += _refs(defs[name].get("properties", {}))
    return [(name, defs[name]) for name in seen]


def _table(name: str, model: dict[str, Any], defs: dict[str, Any], *, top: bool) -> str:
    heading = "top level" if top else f"`{name}`"
    lines = [f"#### {heading}\n"]
    if model.get("description") and not top:
        lines.append(_one_line(model["description"]) + "\n")
    lines.append("| field | type | default | meaning |")
    lines.append("| --- | --- | --- | --- |")
    required = set(model.get("required", []))
    for field, spec in model.get("properties", {}).items():
        default = "*required*" if field in required else _default(spec)
        meaning = _one_line(spec.get("description", ""))
        lines.append(f"| `{field}` | {_type(spec, defs)} | {default} | {meaning} |")
    return "\n".join(lines) + "\n"


def _one_line(text: str) -> str:
    return " ".join(text.split()).replace("|", "\\|")


def _default(spec: dict[str, Any]) -> str:
    if "default" not in spec:  # a default factory: a section's defaults, or an empty map
        return "built in"
    value = spec["default"]
    text = json.dumps(value, ensure_ascii=False)
    return "none" if value is None else f"`{text}`" if len(text) <= 40 else "built in"


def _type(spec: dict[str, Any], defs: dict[str, Any]) -> str:
    if "$ref" in spec:
        return f"`{spec['$ref'].rsplit('/', 1)[-1]}`"
    if "const" in spec:
        return f"`{spec['const']}`"
    if "enum" in spec:
        return " \\| ".join(f"`{v}`" for v in spec["enum"])
    for key in ("anyOf", "oneOf"):
        if key in spec:
            options = [_type(s, defs) for s in spec[key] if s.get("type") != "null"]
            nullable = any(s.get("type") == "null" for s in spec[key])
            return " or ".join(options) + (" (or null)" if nullable else "")
    kind = spec.get("type", "any")
    if kind == "array":
        items = spec.get("items") or spec.get("prefixItems")
        if isinstance(items, list):
            inner = ", ".join(_type(i, defs) for i in items)
            return f"[{inner}]"
        text = f"list of {_type(items or {}, defs)}"
        if "minItems" in spec:
            text += f" (≥ {spec['minItems']})"
        return text
    if kind == "object":
        values = spec.get("additionalProperties")
        for pattern_values in spec.get("patternProperties", {}).values():
            values = pattern_values
        if isinstance(values, dict) and values:
            return f"map of name → {_type(values, defs)}"
        return "mapping"
    return f"{kind}{_bounds(spec)}"


def _bounds(spec: dict[str, Any]) -> str:
    marks = [
        ("exclusiveMinimum", ">"),
        ("minimum", "≥"),
        ("exclusiveMaximum", "<"),
        ("maximum", "≤"),
        ("minLength", "length ≥"),
        ("maxLength", "length ≤"),
    ]
    found = [f"{sign} {spec[key]:g}" for key, sign in marks if key in spec]
    if "pattern" in spec:
        found.append(f"pattern `{spec['pattern']}`")
    return f", {', '.join(found)}" if found else ""


def update_guide(path: Path) -> bool:
    """Rewrite the generated section of ``path``; True if it changed."""
    text = path.read_text(encoding="utf-8")
    head, _, rest = text.partition(BEGIN)
    _, _, tail = rest.partition(END)
    new = f"{head}{BEGIN}\n\n{reference_markdown()}\n{END}{tail}"
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def generated_section(text: str) -> str:
    """What a guide currently holds between the markers."""
    _, _, rest = text.partition(BEGIN)
    body, _, _ = rest.partition(END)
    return body.strip("\n")


if __name__ == "__main__":
    raise SystemExit(1 if update_guide(Path(sys.argv[1])) else 0)
