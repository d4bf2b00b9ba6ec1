"""The base of every input-file model: unknown keys, NaN and infinity are errors, and
values are never coerced: ``"7"`` is text, not a number, and ``true`` is no number.

A file read with YAML 1.2 already has the types its author wrote; converting them
silently (``"7"`` → 7.0, ``true`` → 1.0) would plan trials the author never wrote.
A whole number written with a decimal point (``repetitions: 2.0``) is still the
whole number it says, as it always was; ``2.5`` is refused.
"""

from __future__ import annotations

import types
import typing
from typing import Annotated, Any, get_args, get_origin

from pydantic import BaseModel, BeforeValidator, ConfigDict, model_validator


class Strict(BaseModel):
    """Base of every file model: unknown keys, NaN, infinity and coercions are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)

    @model_validator(mode="before")
    @classmethod
    def _whole_numbers(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        fixed = {
            name: int(value)
            for name, value in data.items()
            if isinstance(value, float)
            and value.is_integer()
            and name in cls.model_fields
            and _is_int(cls.model_fields[name].annotation)
        }
        return {**data, **fixed} if fixed else data


def _is_int(tp: Any) -> bool:
    """``int``, ``int | None`` or an Annotated int (not ``float | int``, not bool)."""
    while get_origin(tp) is typing.Annotated:
        tp = get_args(tp)[0]
    if get_origin(tp) in (typing.Union, types.UnionType):
        members = [a for a in get_args(tp) if a is not type(None)]
        return len(members) == 1 and _is_int(members[0])
    return tp is int


def _listed(value: Any) -> Any:
    # YAML has no tuples: a fixed-length list is one (its items stay strict).
    return tuple(value) if isinstance(value, list) else value


Listed = BeforeValidator(_listed)
__all__ = ["Annotated", "Listed", "Strict"]
