"""A small XDF 1.0 writer for the tests: what LabRecorder writes from its inlets.

XDF (https://github.com/sccn/xdf/wiki/Specifications): the magic ``XDF:``, then
chunks of ``[length-bytes count][length][tag uint16 LE][content]`` (the length
counts the tag): a FileHeader (1), per stream a StreamHeader (2: stream id uint32 +
the stream's info XML), Samples (3: stream id, sample count, then per sample an
8-byte timestamp and the values: double64 little-endian, or per channel a length
and UTF-8 bytes for strings), ClockOffset (4: stream id, collection time, offset)
and a StreamFooter (6). Enough for ``pyxdf.load_xdf`` to read what pylsl inlets got.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


def _varlen(n: int) -> bytes:
    if n < 256:
        return b"\x01" + struct.pack("<B", n)
    if n < 2**32:
        return b"\x04" + struct.pack("<I", n)
    return b"\x08" + struct.pack("<Q", n)


def _chunk(tag: int, content: bytes) -> bytes:
    return _varlen(len(content) + 2) + struct.pack("<H", tag) + content


@dataclass
class XdfStream:
    info_xml: str  # pylsl StreamInfo.as_xml() of the inlet's stream
    channel_format: str  # "string" or "double64"
    samples: list[tuple[list[Any], float]] = field(default_factory=list)
    clock_offsets: list[tuple[float, float]] = field(default_factory=list)  # (time, offset)


def write_xdf(path: Path, streams: list[XdfStream]) -> None:
    out = bytearray(b"XDF:")
    out += _chunk(1, b'<?xml version="1.0"?><info><version>1.0</version></info>')
    for sid, s in enumerate(streams, start=1):
        out += _chunk(2, struct.pack("<I", sid) + s.info_xml.encode())
    for sid, s in enumerate(streams, start=1):
        body = bytearray(struct.pack("<I", sid) + _varlen(len(s.samples)))
        for values, stamp in s.samples:
            body += b"\x08" + struct.pack("<d", stamp)
            if s.channel_format == "string":
                for v in values:
                    data = str(v).encode()
                    body += _varlen(len(data)) + data
            else:
                body += struct.pack(f"<{len(values)}d", *values)
        if s.samples:
            out += _chunk(3, bytes(body))
        for collected, offset in s.clock_offsets:
            out += _chunk(4, struct.pack("<Idd", sid, collected, offset))
    for sid, s in enumerate(streams, start=1):
        first = s.samples[0][1] if s.samples else 0.0
        last = s.samples[-1][1] if s.samples else 0.0
        footer = (f'<?xml version="1.0"?><info><first_timestamp>{first!r}</first_timestamp>'
                  f"<last_timestamp>{last!r}</last_timestamp>"
                  f"<sample_count>{len(s.samples)}</sample_count></info>")  # fmt: skip
        out += _chunk(6, struct.pack("<I", sid) + footer.encode())
    path.write_bytes(bytes(out))
