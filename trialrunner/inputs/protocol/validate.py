"""Validation of a parsed YAML file against a model, with errors at ``FILE:LINE:COL``.

pydantic reports an error at a ``loc``: field names, list indices and, inside a
discriminated union, the tag of the member that was tried (``blocks → 1 → trial →
start_heights_cm → 0``). This module walks the loc through the model's types to drop
those tags, finds the line and column of what remains in the YAML document, and
rewrites pydantic's message into one that says what would be right (the allowed
fields, values or pattern) and shows what was written.
"""

from __future__ import annotations

import difflib
import types
import typing
from dataclasses import dataclass
from typing import Any, Literal, TypeVar, Union, get_args, get_origin

from pydantic import BaseModel, ValidationError
from pydantic_core import ErrorDetails

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.participant import PARTICIPANT_PATTERN_HELP
from trialrunner.inputs.protocol.model import PATTERN_HELP, FieldErrors
from trialrunner.inputs.yamlio import FieldPath, YamlDocument, format_path

M = TypeVar("M", bound=BaseModel)

# What each pattern means, in words: a regular expression is no help to an author.
PATTERNS: dict[str, str] = {**PATTERN_HELP, **PARTICIPANT_PATTERN_HELP}


def validate_document(
    model: type[M], doc: YamlDocument, file: str, *, unknown_field_reason: str = ""
) -> M:
    """``model`` validated from ``doc``; InputError with every problem otherwise."""
    try:
        return model.model_validate(doc.data)
    except ValidationError as exc:
        problems = problems_from(exc, model, doc, file, unknown_field_reason)
        raise InputError(problems) from None


def problems_from(
    exc: ValidationError,
    model: type[BaseModel],
    doc: YamlDocument,
    file: str,
    unknown_field_reason: str = "",
) -> list[Problem]:
    out: list[Problem] = []
    for err in exc.errors():
        out += _problems_for(err, model, doc, file, unknown_field_reason)
    unique = {str(p): p for p in out}
    return sorted(unique.values(), key=lambda p: (p.line, p.col, p.path))


@dataclass
class _Where:
    path: FieldPath  # the data path, union tags removed
    parent_model: type[BaseModel] | None  # model holding the last path element
    final_type: Any  # the type at the end of the loc
    key_error: bool  # the loc ends in pydantic's "[key]": a dict key failed


def _strip(tp: Any) -> Any:
    """Remove Annotated and Optional wrappers."""
    while True:
        if get_origin(tp) is typing.Annotated:
            tp = get_args(tp)[0]
            continue
        members = _union_members(tp)
        if members is not None and len(members) == 1:
            tp = members[0]
            continue
        return tp


def _union_members(tp: Any) -> list[Any] | None:
    if get_origin(tp) in (Union, types.UnionType):
        return [_strip(a) for a in get_args(tp) if a is not type(None)]
    return None


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _literal_fields(member: Any) -> dict[str, set[str]]:
    if not _is_model(member):
        return {}
    return {
        name: {str(a) for a in get_args(f.annotation)}
        for name, f in member.model_fields.items()
        if get_origin(f.annotation) is Literal
    }


def _discriminator(members: list[Any]) -> tuple[str, dict[str, Any]]:
    """A discriminated union's tag field (the Literal field all members share) and
    tag → member; ("", {}) for a union that is not discriminated."""
    fields = [_literal_fields(m) for m in members]
    common = set.intersection(*(set(f) for f in fields)) if fields else set()
    if len(common) != 1:
        return "", {}
    (disc,) = common
    return disc, {tag: m for m, f in zip(members, fields, strict=True) for tag in f[disc]}


def _tags(members: list[Any]) -> dict[str, Any]:
    return _discriminator(members)[1]


def _walk(root: type[BaseModel], loc: tuple[int | str, ...]) -> _Where:
    tp: Any = root
    path: list[str | int] = []
    parent: type[BaseModel] | None = None
    for i, elem in enumerate(loc):
        tp = _strip(tp)
        members = _union_members(tp)
        if members is not None:  # elem names the member tried: a tag, not data
            tp = _tags(members).get(str(elem))
            continue
        if elem == "[key]" and i == len(loc) - 1:
            return _Where(tuple(path), parent, tp, True)
        parent = tp if _is_model(tp) else None
        path.append(elem)
        tp = _step(tp, elem)
    return _Where(tuple(path), parent, tp, False)


def _step(tp: Any, elem: int | str) -> Any:
    if _is_model(tp):
        info = tp.model_fields.get(elem)
        return None if info is None else info.annotation
    origin, args = get_origin(tp), get_args(tp)
    if origin is list and args:
        return args[0]
    if origin is tuple and args:
        if len(args) == 2 and args[1] is Ellipsis:
            return args[0]
        return args[elem] if isinstance(elem, int) and elem < len(args) else None
    if origin is dict and len(args) == 2:
        return args[1]
    return None


def _problems_for(
    err: ErrorDetails, root: type[BaseModel], doc: YamlDocument, file: str, reason: str
) -> list[Problem]:
    where = _walk(root, tuple(err["loc"]))
    ctx = err.get("ctx") or {}
    located = ctx.get("error")
    if err["type"] == "value_error" and isinstance(located, FieldErrors):
        return [
            _at(file, doc, (*where.path, *sub), message, prefer_key=False)
            for sub, message in located.items
        ]
    path, message, prefer_key = _describe(err, where, reason)
    return [_at(file, doc, path, message, prefer_key=prefer_key)]


def _at(
    file: str, doc: YamlDocument, path: FieldPath, message: str, *, prefer_key: bool
) -> Problem:
    line, col = doc.locate(path, prefer_key=prefer_key)
    return Problem(file, line, col, format_path(path), message)


def _shown(value: Any) -> str:
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, list):
        return "a list"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(err: ErrorDetails, where: _Where, reason: str) -> tuple[FieldPath, str, bool]:
    """(path to point at, message, whether to point at the key rather than the value)."""
    kind, msg, ctx = err["type"], err["msg"], err.get("ctx") or {}
    value = err.get("input")
    path = where.path
    got = f" (got {_shown(value)})"
    if kind == "missing":
        name = path[-1] if path else ""
        desc = _field_description(where.parent_model, name)
        text = "required field is missing" + (f": {desc}" if desc else "")
        # Points at the mapping that lacks it (its key's line), since the field has none.
        return path, text, True
    if kind == "extra_forbidden":
        return path, _unknown_field(where, reason), True
    if where.key_error:
        return path, _pattern_or(msg, ctx, value), True
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        disc = str(ctx.get("discriminator", "")).strip("'")
        tags = sorted(_tags(_union_members(_strip(where.final_type)) or []))
        expected = ", ".join(tags) or str(ctx.get("expected_tags", ""))
        if kind == "union_tag_not_found":
            return path, f"missing field {disc!r}; one of: {expected}", False
        return (
            (*path, disc),
            f"unknown {disc} {ctx.get('tag')!r}; expected one of: {expected}",
            False,
        )
    if kind in ("model_type", "dict_type", "model_attributes_type"):
        return (
            path,
            f"expected a mapping of fields (key: value lines){got}{_tag_hint(where, value)}",
            False,
        )
    if kind == "string_pattern_mismatch":
        return path, _pattern_or(msg, ctx, value), False
    if kind == "string_type" and isinstance(value, (int, float, bool)):
        return path, f'expected text{got}; quote it if it is text: "{value}"', False
    if kind == "bool_type":
        hint = " (in YAML 1.2, yes/no/on/off are text)" if isinstance(value, str) else ""
        return path, f"expected true or false, not {_shown(value)}{hint}", False
    if kind in ("int_type", "float_type", "int_from_float"):
        return path, _number_message(kind, value), False
    if kind == "finite_number":
        return path, f"must be a finite number{got}", False
    if kind == "value_error":
        return path, msg.removeprefix("Value error, "), False
    text = msg[0].lower() + msg[1:] if msg else kind
    text = text.replace("input should be", "should be").replace(" after validation", "")
    scalar = not isinstance(value, (dict, list))
    return path, text + (got if scalar else ""), False


def _number_message(kind: str, value: Any) -> str:
    """Numbers are never converted: say what was written and how to write a number."""
    what = "a whole number" if kind != "float_type" else "a number"
    if isinstance(value, bool):
        return f"expected {what}, not {str(value).lower()} (a boolean)"
    if isinstance(value, str) and _numeric(value):
        return f"expected {what}, not the text {value!r}; write it without quotes"
    if isinstance(value, float):
        return f"expected {what}: {value:g} has a fractional part"
    return f"should be a valid {what.removeprefix('a ')} (got {_shown(value)})"


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _tag_hint(where: _Where, value: Any) -> str:
    """``order: alternate`` is a tag written as the whole value: show the mapping form."""
    disc, tags = _discriminator(_union_members(_strip(where.final_type)) or [])
    if not isinstance(value, str) or value not in tags:
        return ""
    return f"; write a mapping: {{{disc}: {value}, …}}"


def _field_description(model: type[BaseModel] | None, name: str | int) -> str:
    if model is None or not isinstance(name, str) or name not in model.model_fields:
        return ""
    return (model.model_fields[name].description or "").rstrip(".")


def _unknown_field(where: _Where, reason: str) -> str:
    name = str(where.path[-1]) if where.path else ""
    allowed = list(where.parent_model.model_fields) if where.parent_model else []
    text = f"unknown field {name!r}"
    close = difflib.get_close_matches(name, allowed, n=1, cutoff=0.75)
    files = [a for a in allowed if a.endswith("_file")]
    if files and any(w in name.lower() for w in ("file", "csv", "tsv", "path", "table")):
        close = files  # a file-like name is a file field, never a lookalike (conditions)
    if close:
        text += f"; did you mean {close[0]!r}?"
    if reason:
        text += f"; {reason}"
    if allowed:
        text += f"; allowed here: {', '.join(allowed)}"
    return text


def _pattern_or(msg: str, ctx: dict[str, Any], value: Any) -> str:
    pattern = str(ctx.get("pattern", ""))
    helptext = PATTERNS.get(pattern)
    if helptext:
        return f"{_shown(value)} is not allowed: use {helptext}"
    return msg[0].lower() + msg[1:] + f" (got {_shown(value)})"
