"""The ATI Net F/T box's own CAN interface: a pure codec.

From docs/design.md (after ATI's Net F/T manual, 9620-05-NET FT): the host sends a
1-byte request to the box's base ID — 0x01 long data, 0x02 short data, 0x04 bias —
and the box answers with the six axes Fx, Fy, Fz, Tx, Ty, Tz in counts,
little-endian, on IDs base+1 … base+6; counts per force/torque come from the
box's configuration (the rig). Assumed here, not from the manual: one axis per
frame, a signed 32-bit count in long data and a signed 16-bit count in short data,
and no status word (a box in error stops answering). Check against the manual of
the box on the bench before trusting it; the emulator speaks exactly this.
"""

from __future__ import annotations

import struct
from typing import Literal

from trialrunner.errors import OperationError

REQ_LONG = 0x01
REQ_SHORT = 0x02
REQ_BIAS = 0x04
AXES = 6
MAX_ID = 0x7FF

Mode = Literal["long", "short"]
_FORMAT = {"long": struct.Struct("<i"), "short": struct.Struct("<h")}
REQUEST = {"long": REQ_LONG, "short": REQ_SHORT}


class NetFtCanFormatError(OperationError, ValueError):
    """A frame on an answer ID that is not a valid axis count."""


def answer_ids(base: int) -> range:
    if not 0 <= base <= MAX_ID - AXES:
        raise ValueError(f"base ID 0x{base:x} leaves no room for six answer IDs in 11 bits")
    return range(base + 1, base + 1 + AXES)


def encode_axis(mode: Mode, counts: int) -> bytes:
    return _FORMAT[mode].pack(counts)


def decode_axis(mode: Mode, data: bytes) -> int:
    fmt = _FORMAT[mode]
    if len(data) != fmt.size:
        raise NetFtCanFormatError(f"{mode} axis has {len(data)} bytes, expected {fmt.size}")
    value: int = fmt.unpack(data)[0]
    return value


class AxisCollector:
    """The six axes of one answer, from frames in any order; others are counted and ignored."""

    def __init__(self, base: int, mode: Mode) -> None:
        self.ids = answer_ids(base)
        self.mode = mode
        self.counts: dict[int, int] = {}
        self.ignored = 0

    @property
    def done(self) -> bool:
        return len(self.counts) == AXES

    def offer(self, arbitration_id: int, is_extended_id: bool, data: bytes) -> bool:
        if is_extended_id or arbitration_id not in self.ids or arbitration_id in self.counts:
            self.ignored += 1
            return False
        try:
            self.counts[arbitration_id] = decode_axis(self.mode, data)
        except NetFtCanFormatError:
            self.ignored += 1
            return False
        return True

    def values(self) -> tuple[int, int, int, int, int, int]:
        c = [self.counts[i] for i in self.ids]
        return (c[0], c[1], c[2], c[3], c[4], c[5])
