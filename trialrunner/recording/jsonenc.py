"""Deterministic JSON for recordings and the journal: same data, same bytes.

Keys sorted, no spaces, ASCII. JSON has no NaN or infinity; a non-finite number
(an unknown value, e.g. the pose of an adapter that failed) is written as null.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from typing import Any


def _not_json(value: object) -> Any:
    raise TypeError(f"{type(value).__name__} is not JSON-serializable")


def _make_encoder() -> Callable[[Any], str]:
    """Sorted keys, no spaces, no NaN. The C encoder built once is ~25 % faster than
    ``JSONEncoder.encode``, which rebuilds it per call; the output is identical."""
    c_make_encoder = getattr(json.encoder, "c_make_encoder", None)
    if c_make_encoder is None:  # an interpreter without the C accelerator
        return json.JSONEncoder(separators=(",", ":"), sort_keys=True, allow_nan=False).encode
    iterencode = c_make_encoder(
        None,  # no cycle check: messages are trees (a cycle raises RecursionError)
        _not_json,
        json.encoder.encode_basestring_ascii,
        None,  # no indent
        ":",
        ",",
        True,  # sort_keys
        False,  # skipkeys
        False,  # allow_nan
    )
    join = "".join
    return lambda message: join(iterencode(message, 0))


_encode = _make_encoder()


def finite(value: Any) -> Any:
    """``value`` with every NaN or infinity replaced by None (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def encode_message(message: Mapping[str, Any]) -> bytes:
    """Deterministic JSON bytes of a message: sorted keys, no spaces, and NaN or
    infinity (an unknown value, e.g. a pose a failed adapter cannot report) as null.

    Raises TypeError for a value JSON cannot hold and RecursionError for a cycle."""
    try:
        return _encode(message).encode()
    except ValueError:  # a non-finite float: the rare path re-encodes a cleaned copy
        return _encode(finite(message)).encode()
