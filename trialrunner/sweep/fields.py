"""Setting one protocol field by its dotted path, as if the author had written it.

The value goes into a copy of the protocol file's data (what was written, not the
validated model with its defaults), which is then validated again: an override
behaves exactly like the same line in the file — a block's ``controller.kp``
overrides the study's, the study's ``controller.kp`` does not reach a block or a
method that sets its own. Where the path passes a part the author did not write
(``methods.capacitive`` from the defaults, a block without ``controller``), that
part is filled in from the validated model first, fields it had set only.

Path parts are field names, mapping keys (``methods.capacitive``) and, in a list,
an index (``blocks.2``) or the ``id`` of an item (``blocks.tilt``).
"""

from __future__ import annotations

import copy
import types
import typing
from typing import Any, Union, get_args, get_origin

from pydantic import BaseModel

from trialrunner.errors import TrialrunnerError
from trialrunner.inputs.protocol.model import Protocol


class FieldPathError(TrialrunnerError, ValueError):
    """A dotted path that names no field of the protocol."""


def _model_class(annotation: Any) -> type[BaseModel] | None:
    """The pydantic model inside ``X | None`` / ``Annotated[X, …]``, if one."""
    if get_origin(annotation) is typing.Annotated:
        return _model_class(get_args(annotation)[0])
    if get_origin(annotation) in (Union, types.UnionType):
        found = [m for a in get_args(annotation) if (m := _model_class(a)) is not None]
        return found[0] if len(found) == 1 else None
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    return None


def _written(value: Any) -> Any:
    """The file form of a validated part: only the fields it had set."""
    if isinstance(value, BaseModel):
        return value.model_dump(mode="json", exclude_unset=True)
    if isinstance(value, dict):
        return {k: _written(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_written(v) for v in value]
    return value


def _list_index(items: list[Any], part: str, where: str) -> int:
    if part.isdigit():
        if int(part) >= len(items):
            raise FieldPathError(f"{where} has {len(items)} items; {part} is out of range")
        return int(part)
    ids = [getattr(item, "id", None) for item in items]
    if part not in ids:
        known = ", ".join(str(i) for i in ids if i is not None)
        raise FieldPathError(f"{where} has no item with id {part!r}; ids: {known or 'none'}")
    return ids.index(part)


def _child(node: Any, part: str, where: str) -> tuple[str | int, Any, type[BaseModel] | None]:
    """(key in the file data, validated child, model class of a missing child)."""
    if isinstance(node, BaseModel):
        fields = type(node).model_fields
        if part not in fields:
            raise FieldPathError(
                f"{where or 'the protocol'} has no field {part!r}; fields: {', '.join(fields)}"
            )
        return part, getattr(node, part), _model_class(fields[part].annotation)
    if isinstance(node, dict):
        if part not in node:
            raise FieldPathError(f"{where} has no {part!r}; defined: {', '.join(node) or 'none'}")
        return part, node[part], None
    if isinstance(node, list | tuple):
        return _list_index(list(node), part, where), None, None
    raise FieldPathError(f"{where} is a value ({node!r}); it has no field {part!r}")


def set_field(data: dict[str, Any], protocol: Protocol, dotted: str, value: Any) -> dict[str, Any]:
    """A copy of the file data ``data`` with ``dotted`` set to ``value`` (not validated).

    ``protocol`` is ``data`` validated: it says which parts exist and what they are."""
    out = copy.deepcopy(data)
    raw: Any = out
    node: Any = protocol
    parts = dotted.split(".")
    where = ""
    for k, part in enumerate(parts):
        key, child, cls = _child(node, part, where)
        if isinstance(key, int):
            child = node[key]
        where = f"{where}.{part}" if where else part
        if k == len(parts) - 1:
            raw[key] = value
            break
        if isinstance(raw, dict) and raw.get(key) is None:
            # not written by the author: fill in what the validated model holds
            raw[key] = _written(child) if child is not None else {}
        if child is None:
            if cls is None:
                raise FieldPathError(f"{where} is not set, so it has no field {parts[k + 1]!r}")
            child = cls.model_construct()
        raw, node = raw[key], child
    return out


def get_field(protocol: Protocol, dotted: str) -> Any:
    """The value ``dotted`` has in the validated protocol (for levels given as factors
    of it, and the baseline of a one-at-a-time design)."""
    node: Any = protocol
    where = ""
    for part in dotted.split("."):
        key, child, _ = _child(node, part, where)
        if isinstance(key, int):
            child = node[key]
        where = f"{where}.{part}" if where else part
        if child is None:
            raise FieldPathError(
                f"{where} is not set in the protocol, so it has no default here; write it "
                "in the protocol or give values:"
            )
        node = child
    return _written(node)


def index_path(protocol: Protocol, dotted: str) -> str:
    """``dotted`` with list items named by index (``blocks.tilt.x`` → ``blocks.1.x``),
    as validation errors name them; unchanged where it names nothing."""
    node: Any = protocol
    out: list[str] = []
    where = ""
    try:
        for part in dotted.split("."):
            key, child, _ = _child(node, part, where)
            if isinstance(key, int):
                child = node[key]
            out.append(str(key))
            where = f"{where}.{part}" if where else part
            node = child
    except FieldPathError:
        return dotted
    return ".".join(out)
