"""ATI Net CAN OEM (the F/T sensor's own CAN board): a pure codec of its frames.

From ATI's Net CAN OEM manual (9610-05-1030) as reproduced by public drivers
(e.g. ati_netcanoem_ft_driver, ati-netcanoem-cpp) and docs/design.md: standard
11-bit IDs ``(base << 4) | opcode`` with a 7-bit base (0x20 by common use), all
values big-endian. The host's request and the board's answer share an ID and
are told apart by length:

========  =====================  ================================================
opcode    request (data)         answer
========  =====================  ================================================
0x0       read SG data ()        0x0: status u16, SG0, SG2, SG4 i16 (8 bytes);
                                 0x1: SG1, SG3, SG5 i16 (6 bytes)
0x2       matrix row (row 0–5)   0x2, 0x3, 0x4: two float32 each (SG0…SG5 columns)
0x5       serial number ()       8 ASCII bytes
0x6       active calib. (i)      1 byte echoing the index
0x7       counts per unit ()     counts/force u32, counts/torque u32
0x8       unit codes ()          force code u8, torque code u8 (``units.py``)
0xF       firmware version ()    major u8, minor u8, build u16
========  =====================  ================================================

F/T = M · (SG − bias) / counts-per-unit. The board keeps no bias, so the bias is
zero here and the host tares. Status bits (manual, as quoted by the same drivers):
bit 15 = any error; 1–7, 11, 12 critical (ADC/DAC, ground, supply, calibration,
EEPROM, temperature); 0 watchdog reset; 8 configuration invalid; 14 CAN bus error.
Assumed, not from the manual: that answers come in the order listed above.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from trialrunner.errors import OperationError

OP_SG_DATA = 0x0
OP_SG_DATA_B = 0x1
OP_MATRIX = 0x2
OP_MATRIX_B = 0x3
OP_MATRIX_C = 0x4
OP_SERIAL = 0x5
OP_CALIBRATION = 0x6
OP_COUNTS = 0x7
OP_UNITS = 0x8
OP_FIRMWARE = 0xF

MAX_BASE = 0x7F
STATUS_BITS = {
    0: "watchdog reset",
    1: "DAC/ADC check too high",
    2: "DAC/ADC check too low",
    3: "artificial analog ground out of range",
    4: "power supply too high",
    5: "power supply too low",
    6: "bad active calibration",
    7: "EEPROM failure",
    8: "configuration invalid",
    11: "sensor temperature too high",
    12: "sensor temperature too low",
    14: "CAN bus error",
    15: "any error",
}

_SG_A = struct.Struct(">Hhhh")
_SG_B = struct.Struct(">hhh")
_FLOATS = struct.Struct(">ff")
_COUNTS = struct.Struct(">II")
_FIRMWARE = struct.Struct(">BBH")


class CanFormatError(OperationError, ValueError):
    """A frame on a Net CAN OEM ID that is not a valid answer."""


def can_id(base: int, opcode: int) -> int:
    if not 0 <= base <= MAX_BASE:
        raise ValueError(f"base ID 0x{base:x} does not fit 7 bits")
    return (base << 4) | opcode


def split_id(arbitration_id: int) -> tuple[int, int]:
    """(base, opcode) of an 11-bit ID."""
    return (arbitration_id >> 4) & MAX_BASE, arbitration_id & 0xF


def describe_status(status: int) -> str:
    names = [name for bit, name in STATUS_BITS.items() if status >> bit & 1]
    return ", ".join(names) or "unknown bits"


@dataclass(frozen=True, slots=True)
class Firmware:
    major: int
    minor: int
    build: int

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}.{self.build}"


def _need(data: bytes, n: int, what: str) -> None:
    if len(data) != n:
        raise CanFormatError(f"{what} answer has {len(data)} bytes, expected {n}")


def encode_sg(status: int, sg: tuple[int, int, int, int, int, int]) -> tuple[bytes, bytes]:
    """The two answer payloads (on ``|0x0`` and ``|0x1``) for a strain-gauge reading."""
    return _SG_A.pack(status, sg[0], sg[2], sg[4]), _SG_B.pack(sg[1], sg[3], sg[5])


def decode_sg(a: bytes, b: bytes) -> tuple[int, tuple[int, int, int, int, int, int]]:
    _need(a, 8, "SG data (0x0)")
    _need(b, 6, "SG data (0x1)")
    status, sg0, sg2, sg4 = _SG_A.unpack(a)
    sg1, sg3, sg5 = _SG_B.unpack(b)
    return status, (sg0, sg1, sg2, sg3, sg4, sg5)


def encode_matrix_row(row: tuple[float, ...]) -> tuple[bytes, bytes, bytes]:
    return _FLOATS.pack(row[0], row[1]), _FLOATS.pack(row[2], row[3]), _FLOATS.pack(row[4], row[5])


def decode_matrix_row(parts: tuple[bytes, bytes, bytes]) -> tuple[float, ...]:
    out: list[float] = []
    for part in parts:
        _need(part, 8, "matrix row")
        out.extend(_FLOATS.unpack(part))
    return tuple(out)


def encode_counts(per_force: int, per_torque: int) -> bytes:
    return _COUNTS.pack(per_force, per_torque)


def decode_counts(data: bytes) -> tuple[int, int]:
    _need(data, 8, "counts per unit (0x7)")
    per_force, per_torque = _COUNTS.unpack(data)
    if per_force == 0 or per_torque == 0:
        raise CanFormatError("counts per unit of zero")
    return per_force, per_torque


def decode_units(data: bytes) -> tuple[int, int]:
    _need(data, 2, "unit codes (0x8)")
    return data[0], data[1]


def encode_firmware(fw: Firmware) -> bytes:
    return _FIRMWARE.pack(fw.major, fw.minor, fw.build)


def decode_firmware(data: bytes) -> Firmware:
    _need(data, 4, "firmware version (0xF)")
    return Firmware(*_FIRMWARE.unpack(data))


class AnswerCollector:
    """Collects the answer to one request from the frames seen on the bus.

    An answer is a list of (opcode, length) that must arrive in order on the
    board's base ID as standard frames; any other frame is counted in ``ignored``
    and skipped. A frame with the right ID and length cannot be told from the real
    answer: CAN frames carry no request tag (the driver drains before each request).
    """

    def __init__(self, base: int, answers: list[tuple[int, int]]) -> None:
        self.base = base
        self.answers = answers
        self.parts: list[bytes] = []
        self.ignored = 0

    @property
    def done(self) -> bool:
        return len(self.parts) == len(self.answers)

    def offer(self, arbitration_id: int, is_extended_id: bool, data: bytes) -> bool:
        if self.done:
            self.ignored += 1
            return False
        fbase, fop = split_id(arbitration_id)
        want = self.answers[len(self.parts)]
        if (
            is_extended_id
            or arbitration_id > 0x7FF
            or fbase != self.base
            or (fop, len(data)) != want
        ):
            self.ignored += 1
            return False
        self.parts.append(bytes(data))
        return True
