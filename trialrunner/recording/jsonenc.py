"""Deterministic JSON for recordings and the journal: same data, same bytes.

Keys sorted, no spaces, UTF-8. JSON has no NaN or infinity; a non-finite number
(an unknown value, e.g. the pose of an adapter that failed) is written as null.

Encoding is ``orjson``'s: 0.46 µs a message against 3.9 µs for the standard
library's C encoder on the paper's topic mix (``bench/json_encoding.py``, 8.5×),
and a dry run encodes some 600,000 messages per simulated participant. Floats are written as the shortest
text that reads back as the same float, as ``repr`` does, but without an exponent
for small numbers (``0.00003``, not ``3e-05``): the same value to every JSON reader.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import orjson

# sorted keys; numpy scalars as numbers; int, enum and other non-str keys as text
# (as the standard library writes them)
_OPTIONS = orjson.OPT_SORT_KEYS | orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def _default(value: object) -> Any:
    """What orjson leaves to us: named tuples (as arrays, like the standard library)
    and subclasses of float or int."""
    if isinstance(value, tuple):
        return list(value)
    if isinstance(value, float):
        return float(value)
    if isinstance(value, int):
        return int(value)
    raise TypeError(f"{type(value).__name__} is not JSON-serializable")


def encode_message(message: Mapping[str, Any]) -> bytes:
    """Deterministic JSON bytes of a message: sorted keys, no spaces, and NaN or
    infinity (an unknown value, e.g. a pose a failed adapter cannot report) as null.

    Raises TypeError for a value JSON cannot hold, a cycle or nesting deeper than
    254 levels (``orjson.JSONEncodeError`` is a TypeError)."""
    return orjson.dumps(message, default=_default, option=_OPTIONS)
