"""A pydantic model's fields as a JSON Schema Foxglove's parser reads.

pydantic's own ``model_json_schema`` uses ``$ref``, ``anyOf`` and type arrays for
optional fields, none of which Foxglove's JSON-schema parser accepts (see
``topics.py``). This walks the model's fields instead: each becomes one plain
``type`` (an optional field the type it has when present), a nested model an
object, a ``Literal`` of text a string. A field Foxglove cannot type at all (a list
of pairs, a free-keyed mapping) is left out of the declaration, not guessed.
"""

from __future__ import annotations

import types
import typing
from typing import Any, Literal, Union

from pydantic import BaseModel

_SCALARS: dict[type, str] = {bool: "boolean", int: "integer", float: "number", str: "string"}


def model_schema(model: type[BaseModel], title: str) -> dict[str, Any]:
    """An object schema with one property per field of ``model`` Foxglove can type."""
    properties: dict[str, Any] = {}
    for name, info in model.model_fields.items():
        field = _field(info.annotation)
        if field is None:
            continue
        if info.description:
            field = {**field, "description": info.description}
        properties[name] = field
    return {"type": "object", "title": title, "properties": properties}


def _field(annotation: Any) -> dict[str, Any] | None:
    annotation = _strip(annotation)
    origin = typing.get_origin(annotation)
    if origin in (Union, types.UnionType):
        present = [a for a in typing.get_args(annotation) if a is not type(None)]
        return _field(present[0]) if len(present) == 1 else None
    if origin is Literal:
        values = typing.get_args(annotation)
        if all(isinstance(v, str) for v in values):
            return {"type": "string", "enum": list(values)}
        return None
    if origin is list:
        (item,) = typing.get_args(annotation) or (Any,)
        items = _field(item)
        if items is None or items["type"] == "array":
            return None  # Foxglove reads no arrays of arrays
        return {"type": "array", "items": items}
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return model_schema(annotation, annotation.__name__)
    for kind, name in _SCALARS.items():
        if isinstance(annotation, type) and issubclass(annotation, kind):
            return {"type": name}
    return None


def _strip(annotation: Any) -> Any:
    """``Annotated[float, Field(...)]`` → ``float``."""
    while typing.get_origin(annotation) is typing.Annotated:
        annotation = typing.get_args(annotation)[0]
    return annotation
