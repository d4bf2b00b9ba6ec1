"""ATI Net F/T / Axia "RDT" (raw data transfer) over UDP: a pure codec.

From ATI's Net F/T manual (9620-05-NET FT) and its sample code (docs/design.md): the
host sends an 8-byte request ``>HHI`` = (header 0x1234, command, sample count) to
UDP port 49152; command 0x0002 starts high-speed real-time streaming of ``count``
records (0 = until stopped), 0x0000 stops, 0x0042 sets the box's software bias.
Each record is 36 bytes ``>IIIiiiiii``: rdt_sequence (one per RDT packet),
ft_sequence (the box's internal sample counter), status (0 = healthy), then Fx, Fy,
Fz, Tx, Ty, Tz in counts; divide by counts-per-force / counts-per-torque (set on
the box's configuration page, so given in the rig) for the configured units.
Buffered mode packs several records in one packet, so a packet is a multiple of 36.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

from trialrunner.errors import OperationError

PORT = 49152
HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_STREAMING = 0x0002
CMD_SET_BIAS = 0x0042
COMMANDS = frozenset({CMD_STOP, CMD_START_STREAMING, CMD_SET_BIAS})

_REQUEST = struct.Struct(">HHI")
_RECORD = struct.Struct(">IIIiiiiii")
REQUEST_SIZE = _REQUEST.size  # 8
RECORD_SIZE = _RECORD.size  # 36


class RdtFormatError(OperationError, ValueError):
    """Bytes that are not a valid RDT request or record packet."""


@dataclass(frozen=True, slots=True)
class RdtRecord:
    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]  # Fx, Fy, Fz, Tx, Ty, Tz


def encode_request(command: int, count: int = 0) -> bytes:
    return _REQUEST.pack(HEADER, command, count)


def decode_request(data: bytes) -> tuple[int, int]:
    """(command, count) of a request; raises ``RdtFormatError`` for anything else."""
    if len(data) != REQUEST_SIZE:
        raise RdtFormatError(f"request is {len(data)} bytes, expected {REQUEST_SIZE}")
    header, command, count = _REQUEST.unpack(data)
    if header != HEADER:
        raise RdtFormatError(f"request header 0x{header:04x}, expected 0x{HEADER:04x}")
    if command not in COMMANDS:
        raise RdtFormatError(f"unknown RDT command 0x{command:04x}")
    return command, count


def encode_record(record: RdtRecord) -> bytes:
    return _RECORD.pack(record.rdt_sequence, record.ft_sequence, record.status, *record.counts)


def decode_packet(data: bytes) -> list[RdtRecord]:
    """Every record in one UDP payload; raises ``RdtFormatError`` if it is not whole records."""
    if not data or len(data) % RECORD_SIZE:
        raise RdtFormatError(f"RDT packet of {len(data)} bytes is not a multiple of {RECORD_SIZE}")
    out = []
    for offset in range(0, len(data), RECORD_SIZE):
        rs, fs, status, *counts = _RECORD.unpack_from(data, offset)
        out.append(
            RdtRecord(
                rs, fs, status, (counts[0], counts[1], counts[2], counts[3], counts[4], counts[5])
            )
        )
    return out


def sequence_delta(last: int, current: int) -> int:
    """Signed distance from ``last`` to ``current`` rdt_sequence, mod 2**32 (wraps)."""
    delta = (current - last) % (1 << 32)
    return delta - (1 << 32) if delta >= (1 << 31) else delta
