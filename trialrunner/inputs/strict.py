"""The base of every input-file model: unknown keys, NaN and infinity are errors, and
values are never coerced: ``"7"`` is text, not a number, and ``true`` is no number.

A file read with YAML 1.2 already has the types its author wrote; converting them
silently (``"7"`` → 7.0, ``true`` → 1.0) would plan trials the author never wrote.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict


class Strict(BaseModel):
    """Base of every file model: unknown keys, NaN, infinity and coercions are errors."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def _listed(value: Any) -> Any:
    # YAML has no tuples: a fixed-length list is one (its items stay strict).
    return tuple(value) if isinstance(value, list) else value


Listed = BeforeValidator(_listed)
__all__ = ["Annotated", "Listed", "Strict"]
