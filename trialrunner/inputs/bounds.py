"""Bounds for values people write into input files: free text and physical quantities.

Every field of a file model should say what a sane value is, so that a typo such as
``rate_hz: 1e-300`` or a pasted paragraph in a version field is an error at its line
instead of a stalled loop or a polluted recording. Use these types as field
annotations and narrow them at the field when it needs tighter limits::

    class Sensor(Strict):
        label: ShortText
        version: ShortText = Field(max_length=16)  # narrower than 80 characters
        notes: Paragraph = ""
        rate_hz: RateHz = Field(100.0, le=1000)   # the field's `le` replaces 100 kHz
        force_limit_n: ForceN = 10.0

Text types refuse control characters (and the invisible Unicode bidirectional
controls that can make a text read differently from what it holds); only
:data:`Paragraph` allows line breaks and tabs. Physical types refuse NaN and infinity
and carry a range far wider than any real rig needs yet narrow enough that a
mistyped exponent is caught. The unit is in the name (``…Hz``, ``…Cm``, ``…N``),
matching the ``_hz``, ``_cm``, ``_n`` suffix of the field that holds it.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass
from typing import Annotated, Any

from pydantic import GetCoreSchemaHandler, GetJsonSchemaHandler
from pydantic.json_schema import JsonSchemaValue
from pydantic_core import CoreSchema, core_schema

__all__ = [
    "AccelerationCmS2",
    "AngleDeg",
    "AngularRateDegS",
    "Counts",
    "DurationS",
    "ForceN",
    "LengthCm",
    "Paragraph",
    "PositionCm",
    "Range",
    "RateHz",
    "ShortText",
    "SpeedCmS",
    "Text",
    "TextBound",
    "TorqueNm",
    "check_text",
]

# Bidirectional embedding, override and isolate controls (Unicode category Cf): they
# reorder how a text is displayed, so what an operator reads would not be what is stored.
_BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def _bad_char(text: str, allowed: str) -> tuple[int, str] | None:
    for i, ch in enumerate(text):
        if ch in allowed:
            continue
        if unicodedata.category(ch) in ("Cc", "Cs") or ch in _BIDI_CONTROLS:
            return i, ch
    return None


def check_text(text: str, *, multiline: bool = False) -> str:
    """``text`` unchanged, or ValueError naming the first control character and where.

    Also refuses text that is only whitespace (a required field left blank).
    """
    found = _bad_char(text, "\n\t" if multiline else "")
    if found is not None:
        i, ch = found
        kind = "control character" if ch not in _BIDI_CONTROLS else "bidirectional control"
        hint = " (this field is one line)" if ch in "\n\r" and not multiline else ""
        raise ValueError(
            f"contains a {kind} U+{ord(ch):04X} at character {i + 1}{hint}; write plain text"
        )
    if text and not text.strip():
        raise ValueError("is only whitespace; write the text or leave the field out")
    return text


@dataclass(frozen=True, slots=True)
class TextBound:
    """Annotated metadata: a str of ``min_length``..``max_length`` characters without
    control characters (``multiline`` allows line breaks and tabs)."""

    min_length: int
    max_length: int
    multiline: bool = False

    def check(self, text: str) -> str:
        if len(text) < self.min_length:
            raise ValueError(
                "must not be empty"
                if self.min_length == 1
                else f"must have at least {self.min_length} characters"
            )
        if len(text) > self.max_length:
            raise ValueError(f"is {len(text)} characters long; at most {self.max_length}")
        return check_text(text, multiline=self.multiline)

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        return core_schema.no_info_after_validator_function(self.check, handler(source))

    def __get_pydantic_json_schema__(
        self, schema: CoreSchema, handler: GetJsonSchemaHandler
    ) -> JsonSchemaValue:
        out = handler(schema)
        out.setdefault("minLength", self.min_length)
        out.setdefault("maxLength", self.max_length)
        return out


@dataclass(frozen=True, slots=True)
class Range:
    """Annotated metadata: a finite number from ``lo`` to ``hi`` (inclusive).

    Added to the number's own schema only where the field sets no bound of its own,
    so ``Field(gt=0.5, le=1000)`` at the field narrows it whichever way it is written.
    """

    lo: float
    hi: float

    def __get_pydantic_core_schema__(
        self, source: Any, handler: GetCoreSchemaHandler
    ) -> CoreSchema:
        schema = handler(source)
        if schema["type"] not in ("float", "int"):
            raise TypeError(f"Range applies to a number, not {schema['type']}")
        bounded: dict[str, Any] = dict(schema)
        if "ge" not in bounded and "gt" not in bounded:
            bounded["ge"] = self.lo
        if "le" not in bounded and "lt" not in bounded:
            bounded["le"] = self.hi
        bounded.setdefault("allow_inf_nan", False)
        return bounded


# --- free text -----------------------------------------------------------------------

ShortText = Annotated[str, TextBound(1, 80)]
"""One line, 1–80 characters: a label, a version, a name of a thing."""

Text = Annotated[str, TextBound(1, 200)]
"""One line, 1–200 characters: a title, a prompt, a question."""

Paragraph = Annotated[str, TextBound(0, 4000, multiline=True)]
"""Up to 4000 characters, line breaks and tabs allowed, may be empty: a description."""

# --- physical quantities ---------------------------------------------------------------
# Wide on purpose: a field narrows its own range with Field(gt=…, le=…) at the use site.

RateHz = Annotated[float, Range(0.01, 100_000)]
"""A rate or frequency in Hz (0.01 Hz to 100 kHz)."""

DurationS = Annotated[float, Range(0, 86_400)]
"""A duration in s (0 to one day)."""

LengthCm = Annotated[float, Range(0, 1_000)]
"""A length or distance in cm (0 to 10 m)."""

PositionCm = Annotated[float, Range(-1_000, 1_000)]
"""A coordinate in cm in a rig's frame (±10 m)."""

SpeedCmS = Annotated[float, Range(0, 1_000)]
"""A speed in cm/s (0 to 10 m/s)."""

AccelerationCmS2 = Annotated[float, Range(0, 10_000)]
"""An acceleration in cm/s² (0 to about 10 g)."""

ForceN = Annotated[float, Range(0, 2_000)]
"""A force magnitude or limit in N (0 to 2 kN)."""

TorqueNm = Annotated[float, Range(0, 500)]
"""A torque magnitude or limit in N·m (0 to 500 N·m)."""

AngleDeg = Annotated[float, Range(-360, 360)]
"""An angle in degrees (±360°)."""

AngularRateDegS = Annotated[float, Range(0, 3_600)]
"""An angular rate magnitude or limit in °/s (0 to 10 turns per second)."""

Counts = Annotated[float, Range(-(2**31), 2**32)]
"""A raw sensor reading in ADC counts (what a 32-bit register can hold)."""
