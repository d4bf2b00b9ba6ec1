"""One attempt's MCAP file as per-topic message lists, torn files included.

Every file, finished or torn, is read front to back (``docs/design.md``, "Reading
recordings"), so a torn file (killed writer: no summary, no footer) yields
everything up to its last complete record, and the file is ``torn`` when its
footer is not reached. File order is enough because each topic is sorted by log
time afterwards, which spares the seeking reader's log-time merge.

The records are walked here with ``struct.unpack_from`` following the MCAP
specification (record = opcode u8, length u64, body; Chunk body = start u64, end
u64, uncompressed size u64, crc u32, compression string, records u64-prefixed;
Message body = channel_id u16, sequence u32, log_time u64, publish_time u64, data):
a chunk is decompressed once and its CRC checked by ``recording.reader.open_chunk``
(a damaged chunk is skipped whole and listed in ``Recording.damage``), message
indexes and the summary are skipped, Channel and Metadata records are parsed by
``mcap`` itself, and only the wanted topics' payloads are JSON-decoded, in one
parse per topic. Reading is 2–4× faster than with the stock seeking reader
(``bench/summary_speed.py``); the tests check it message for message against
``mcap.reader.make_reader``.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Metadata

from trialrunner.recording.reader import (
    KNOWN_OPCODES,
    Damage,
    DamagedRecord,
    EmptyRecordingError,
    ReaderError,
    crcs_hold,
    locate_damage,
    next_chunk,
    open_chunk,
    read_recording_bytes,
)

Msg = tuple[int, dict[str, Any]]  # (log_time_ns, decoded message)
_RECORD = struct.Struct("<BQ")
_MESSAGE = struct.Struct("<HIQQ")
_CHUNK = struct.Struct("<QQQI")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
MAGIC = b"\x89MCAP0\r\n"


@dataclass(slots=True)
class Recording:
    """What one attempt's file holds, as far as it could be read."""

    path: Path
    topics: dict[str, list[Msg]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    torn: bool = False
    error: str | None = None  # why reading stopped early or skipped damaged data
    damage: list[Damage] = field(default_factory=list)  # skipped, never used
    empty: bool = False  # 0 bytes: nothing was recorded (not a torn recording)
    # Lazy topics: log times and undecoded payloads, decoded on demand by ``decode_at``.
    raw: dict[str, tuple[list[int], list[bytes]]] = field(default_factory=dict)

    def messages(self, topic: str) -> list[Msg]:
        return self.topics.get(topic, [])

    def decode_at(self, topic: str, indices: Iterable[int]) -> list[Msg]:
        """Messages ``indices`` (file order) of a lazy topic, decoded."""
        times, payloads = self.raw.get(topic, ([], []))
        out = [(times[i], _decode_or_none(payloads[i])) for i in indices]
        return [(t, m) for t, m in out if isinstance(m, dict)]


def _body(data: bytes, body: int, length: int) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(data[body : body + length]))


class _Reader:
    """Collects the wanted channels' payloads; decodes each topic in one JSON call."""

    def __init__(self, rec: Recording, wanted: frozenset[str] | None, lazy: frozenset[str]) -> None:
        self.rec, self.wanted, self.lazy = rec, wanted, lazy
        self.topic: dict[int, str] = {}  # channel id → topic, for wanted channels
        self.times: dict[int, list[int]] = {}
        self.payloads: dict[int, list[bytes]] = {}

    def channel(self, ch: Channel) -> None:
        wanted = self.wanted is None or ch.topic in self.wanted or ch.topic in self.lazy
        if ch.message_encoding == "json" and wanted:
            self.topic[ch.id] = ch.topic
            self.times.setdefault(ch.id, [])
            self.payloads.setdefault(ch.id, [])

    def message(self, data: bytes | memoryview, body: int, length: int) -> None:
        channel_id, _, log_time, _ = _MESSAGE.unpack_from(data, body)
        times = self.times.get(channel_id)
        if times is not None:
            times.append(log_time)
            self.payloads[channel_id].append(bytes(data[body + _MESSAGE.size : body + length]))

    def decode(self) -> None:
        for cid, topic in self.topic.items():
            payloads = self.payloads[cid]
            if topic in self.lazy:
                times, kept = self.rec.raw.setdefault(topic, ([], []))
                times.extend(self.times[cid])
                kept.extend(payloads)
                continue
            try:  # one parse per topic: per-message calls cost more than the parsing
                values = orjson.loads(b"[" + b",".join(payloads) + b"]")  # UTF-8 checked too
            except ValueError:  # orjson.JSONDecodeError is one
                values = [_decode_or_none(p) for p in payloads]
            msgs = self.rec.topics.setdefault(topic, [])
            msgs.extend(zip(self.times[cid], values, strict=True))
            if not all(type(v) is dict for v in values):  # only a damaged file has others
                msgs[:] = [m for m in msgs if isinstance(m[1], dict)]

    def records(self, data: bytes, top: bool) -> None:
        """Walk the records in ``data``; at the top level stop at a cut-off record."""
        view, offset, end = memoryview(data), 0, len(data)
        while offset + _RECORD.size <= end:
            opcode, length = _RECORD.unpack_from(data, offset)
            body = offset + _RECORD.size
            if body + length > end:
                resume = next_chunk(data, offset) if top else None
                if resume is None:
                    break  # the record the kill cut off
                self.damaged(data, offset, resume - offset, "record framing is broken")
                offset = resume
                continue
            if opcode == Opcode.MESSAGE:
                self.message(view, body, length)
            elif opcode == Opcode.CHUNK:
                self.chunk(data, body, length)
            elif opcode == Opcode.CHANNEL:
                self.channel(Channel.read(_body(data, body, length)))
            elif opcode == Opcode.METADATA and top:
                m = Metadata.read(_body(data, body, length))
                self.rec.metadata[m.name] = dict(m.metadata)
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER) and top:
                if opcode == Opcode.FOOTER:
                    self.rec.torn = False
                if opcode == Opcode.DATA_END:
                    self.rec.torn = not data.endswith(MAGIC)  # the footer closes the file
                return  # the summary only repeats and indexes what came before
            elif top and opcode not in KNOWN_OPCODES:  # a flipped opcode: not skipped silently
                self.damaged(data, offset, _RECORD.size + length, f"unknown opcode 0x{opcode:02x}")
            offset = body + length

    def chunk(self, data: bytes, body: int, length: int) -> None:
        """Open a chunk, its CRC checked; a damaged one is reported and skipped whole."""
        try:
            _, _, records = open_chunk(data, body, length)
            self.records(records, False)
        except (DamagedRecord, struct.error) as exc:
            self.damaged(data, body - _RECORD.size, _RECORD.size + length, str(exc))

    def damaged(self, data: bytes, offset: int, length: int, reason: str) -> None:
        start_ns = end_ns = None
        if data[offset] == Opcode.CHUNK and length >= _RECORD.size + _CHUNK.size:
            start_ns, end_ns, _, _ = _CHUNK.unpack_from(data, offset + _RECORD.size)
        at = offset + len(MAGIC)  # ``data`` starts after the magic
        self.rec.damage.append(Damage(at, length, reason, start_ns, end_ns))


def _decode_or_none(payload: bytes) -> Any:
    try:
        return orjson.loads(payload)
    except ValueError:
        return None  # one damaged payload; the others stand


def load_recording(
    path: Path, topics: Iterable[str] | None = None, lazy: Iterable[str] = ()
) -> Recording:
    """Read ``path``; ``topics`` limits which topics are decoded (all when None);
    ``lazy`` topics are kept undecoded in ``Recording.raw`` (see ``decode_at``)."""
    rec = Recording(path=path, torn=True)
    reader = _Reader(rec, None if topics is None else frozenset(topics), frozenset(lazy))
    try:
        data = read_recording_bytes(path)  # the magic first: a huge wrong file is not read
    except OSError as exc:  # unreadable (permissions, I/O error): say so, read the rest
        rec.error = f"cannot read: {exc}"
        return rec
    except EmptyRecordingError:
        rec.error, rec.empty, rec.torn = "empty (0 bytes): nothing was recorded in it", True, False
        return rec
    except ReaderError:
        rec.error = "not an MCAP file (bad magic)"
        return rec
    if not data.startswith(MAGIC):
        return rec  # killed while writing the magic: torn, nothing in it
    try:
        reader.records(data[len(MAGIC) :], True)
    except (McapError, struct.error, ValueError, EOFError, zstandard.ZstdError) as exc:
        # A record damaged by the tear: keep what was read before it.
        rec.error = f"{type(exc).__name__}: {exc}"
        rec.torn = True
    reader.decode()
    rec.topics = {t: m for t, m in rec.topics.items() if m}
    if not crcs_hold(data):  # torn, or a CRC fails: find every damaged record
        rec.damage, dropped = locate_damage(data)
        for name in dropped:
            rec.metadata.pop(name, None)
    if rec.damage and rec.error is None:
        rec.error = "; ".join(d.describe() for d in rec.damage)
    return rec
