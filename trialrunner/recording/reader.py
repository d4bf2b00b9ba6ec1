"""Reading recordings, whole, torn or damaged, and rewriting one into a clean file.

Every file is read front to back, the way only a stream read can: a file whose
writer was killed has no summary or footer, so ``mcap.make_reader`` cannot seek in
it, yet its outer records (chunks, metadata, attachments) are length-prefixed, so
everything up to the last complete record is there. Each chunk is checked before its
messages are used: its CRC (of the decompressed records), its decompressed size and
its framing. A chunk that fails is reported as :class:`Damage` (its byte offset and
the time range it held) and skipped; the walk goes on with the next chunk, found by
its framing even when the damage hit a length field. Nothing from a damaged chunk is
ever passed on, and ``recover`` records what was lost instead of rewriting it with
fresh CRCs.

Every other record is checked too, and damage is located per record, all of it, not
the first: an attachment by its own CRC; a message index against the chunk it
indexes (rebuilt from the chunk's verified records); a metadata record against its
CRC in the ``metadata_crc32`` record (``crc32_of_metadata``). The data section's CRC
in DataEnd covers all of them: when it fails and no located damage explains it, the
records that carry no check of their own (the header, metadata without a CRC) are
the only ones that can hold the damage, so each is reported and left out. The
summary section's CRC (in the footer) is checked as well; the summary is never used
(every read scans), so a damaged one costs nothing but is reported.

The magic is checked before a file is read (a huge file that is not an MCAP is never
read whole), and a 0-byte file is empty, not a torn recording (``EmptyRecordingError``).
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    Channel,
    DataEnd,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.writer import CompressionType, Writer

from trialrunner.errors import OperationError

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_CHUNK_HEADER = struct.Struct("<QQQI")  # start, end, uncompressed size, uncompressed crc
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_FOOTER_BYTES = _RECORD_HEADER.size + 20 + len(MAGIC)  # footer record + closing magic
# A chunk claiming to decompress to more than this is damaged (the recorder closes
# chunks at 256 KiB); the bound keeps a flipped size field from exhausting memory.
MAX_CHUNK_BYTES = 256 * 1024 * 1024
_COMPRESSIONS = (b"zstd", b"lz4", b"")
KNOWN_OPCODES = frozenset(int(op) for op in Opcode)


class ReaderError(OperationError):
    """A file that is not an MCAP recording at all."""


class EmptyRecordingError(ReaderError):
    """A 0-byte file: nothing was ever written to it (not even the magic)."""


METADATA_CRCS = "metadata_crc32"  # the metadata record holding the others' CRCs
RECORDER_STATS = "recorder_stats"  # written at close: checked against /recorder instead


def crc32_of_metadata(name: str, record: Mapping[str, str]) -> str:
    """The CRC-32 (8 hex digits) a ``metadata_crc32`` record keeps for metadata record
    ``name``: of its canonical JSON ``[name, {key: value, ...}]`` (keys sorted, no
    spaces, UTF-8), so it does not depend on how a writer lays out the bytes."""
    text = json.dumps([name, dict(record)], sort_keys=True, separators=(",", ":"),
                      ensure_ascii=False)  # fmt: skip
    return f"{zlib.crc32(text.encode()):08x}"


def read_recording_bytes(path: Path) -> bytes:
    """The bytes of ``path`` once its first bytes are an MCAP magic (or the start of
    one: a file killed while writing it); ``ReaderError`` otherwise, before the rest
    is read, and ``EmptyRecordingError`` for a 0-byte file."""
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        if not head:
            raise EmptyRecordingError(f"{path}: empty (0 bytes): nothing was recorded in it")
        if head != MAGIC and (len(head) == len(MAGIC) or not MAGIC.startswith(head)):
            raise ReaderError(f"{path}: not an MCAP file (bad magic)")
        return head + f.read()


class DamagedRecord(OperationError):
    """A record whose bytes fail their own checks (CRC, size, framing)."""


class CorruptRecordingError(OperationError):
    """A recording with damaged data: read it with ``salvage=True`` to get the rest."""

    def __init__(self, path: Path, damage: list[Damage]) -> None:
        self.path = path
        self.damage = damage
        super().__init__(f"{path}: " + "; ".join(d.describe() for d in damage))


@dataclass(frozen=True, slots=True)
class Damage:
    """A damaged stretch of a file: where, how long, why, and the log times it held."""

    offset: int  # byte offset of the damaged record in the file
    length: int  # bytes skipped
    reason: str
    start_ns: int | None = None  # log times of the messages lost (None: not known)
    end_ns: int | None = None

    def describe(self) -> str:
        if not self.reason.startswith(("chunk", "record", "unknown opcode")):
            # metadata, an attachment, an index, the header, the summary: no message
            return f"damaged at byte {self.offset} ({self.length} bytes): {self.reason}"
        if self.start_ns is None or self.end_ns is None:
            lost = "the messages it held are lost"
        else:
            lost = f"messages logged {self.start_ns / 1e9:.3f}–{self.end_ns / 1e9:.3f} s lost"
        return f"damaged at byte {self.offset} ({self.length} bytes): {self.reason}; {lost}"

    def to_dict(self) -> dict[str, Any]:
        return {
            "offset": self.offset,
            "length": self.length,
            "reason": self.reason,
            "start_ns": self.start_ns,
            "end_ns": self.end_ns,
        }


def open_chunk(data: bytes | memoryview, body: int, length: int) -> tuple[int, int, bytes]:
    """``(message_start_time, message_end_time, records)`` of the Chunk record whose
    body is ``data[body:body+length]``, decompressed and checked; DamagedRecord if its
    framing, decompression, size or CRC is wrong."""
    end = body + length
    if length < _CHUNK_HEADER.size + 4 + 8:
        raise DamagedRecord("chunk record too short")
    start_ns, end_ns, size, crc = _CHUNK_HEADER.unpack_from(data, body)
    at = body + _CHUNK_HEADER.size
    (n,) = _U32.unpack_from(data, at)
    if at + 4 + n + 8 > end:
        raise DamagedRecord("chunk header runs past the chunk")
    compression = bytes(data[at + 4 : at + 4 + n])
    at += 4 + n
    (m,) = _U64.unpack_from(data, at)
    if at + 8 + m != end:
        raise DamagedRecord("chunk records length does not match the chunk length")
    if size > MAX_CHUNK_BYTES:
        raise DamagedRecord(f"chunk claims {size} uncompressed bytes")
    raw = data[at + 8 : end]
    try:
        if compression == b"zstd":
            records = zstandard.ZstdDecompressor().decompress(raw, max_output_size=size)
        elif compression == b"lz4":
            records = lz4.frame.decompress(bytes(raw))
        elif compression == b"":
            records = bytes(raw)
        else:
            raise DamagedRecord(f"unknown chunk compression {compression!r}")
    except (zstandard.ZstdError, RuntimeError, ValueError) as exc:
        raise DamagedRecord(f"{compression.decode()} data does not decompress ({exc})") from None
    if len(records) != size:
        raise DamagedRecord(f"decompresses to {len(records)} bytes, not the {size} recorded")
    if crc != 0 and zlib.crc32(records) != crc:
        raise DamagedRecord(
            f"chunk CRC mismatch (recorded {crc:08x}, computed {zlib.crc32(records):08x})"
        )
    return start_ns, end_ns, records


def _plausible_chunk(data: bytes, offset: int) -> bool:
    """Whether a Chunk record whose framing adds up starts at ``offset``."""
    if offset + _RECORD_HEADER.size + _CHUNK_HEADER.size + 4 > len(data):
        return False
    opcode, length = _RECORD_HEADER.unpack_from(data, offset)
    body = offset + _RECORD_HEADER.size
    if opcode != Opcode.CHUNK or body + length > len(data):
        return False
    (n,) = _U32.unpack_from(data, body + _CHUNK_HEADER.size)
    at = body + _CHUNK_HEADER.size + 4
    if n > 4 or at + n + 8 > body + length or data[at : at + n] not in _COMPRESSIONS:
        return False
    (m,) = _U64.unpack_from(data, at + n)
    return bool(at + n + 8 + m == body + length)


def next_chunk(data: bytes, offset: int) -> int | None:
    """The offset of the next plausible Chunk record after ``offset``, if any."""
    i = offset + 1
    while True:
        i = data.find(b"\x06", i)
        if i < 0:
            return None
        if _plausible_chunk(data, i):
            return i
        i += 1


def _has_footer(data: bytes) -> bool:
    if len(data) < len(MAGIC) + _FOOTER_BYTES or not data.endswith(MAGIC):
        return False
    opcode, length = _RECORD_HEADER.unpack_from(data, len(data) - _FOOTER_BYTES)
    return bool(opcode == Opcode.FOOTER and length == 20)


def _footer_damage(data: bytes) -> str | None:
    """What is wrong with a footer that is there but damaged: two of its three marks
    (opcode, length 20, closing magic) in place and one not. A tear leaves no such
    thing (a kill cuts the file short: neither the magic nor the footer is at the end)."""
    if len(data) < len(MAGIC) * 2 + _FOOTER_BYTES:
        return None
    opcode, length = _RECORD_HEADER.unpack_from(data, len(data) - _FOOTER_BYTES)
    marks = {
        "its opcode": opcode == Opcode.FOOTER,
        "its length": length == 20,
        "the closing magic": data.endswith(MAGIC),
    }
    wrong = [name for name, ok in marks.items() if not ok]
    return f"footer: {wrong[0]} is damaged" if len(wrong) == 1 else None


def _stream(data: bytes, body: int, length: int) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(data[body : body + length]))


@dataclass
class _Walk:
    """The result of walking a file's records."""

    data: bytes
    records: list[Any] = field(default_factory=list)  # data-section records, chunks opened
    damage: list[Damage] = field(default_factory=list)
    valid: int = 0  # bytes read as complete records, from the start of the file
    has_footer: bool = False
    data_end: int | None = None  # offset of the DataEnd record
    # records no check of their own covers: (offset, length, what, record)
    unchecked: list[tuple[int, int, str, Any]] = field(default_factory=list)
    metadata: list[tuple[int, int, Metadata]] = field(default_factory=list)
    # the message index each channel of the last good chunk should have
    expected_index: dict[int, list[tuple[int, int]]] | None = None

    @property
    def torn(self) -> bool:
        return not self.has_footer

    def drop(self, record: Any) -> None:
        """Leave a damaged record out of what is read and recovered."""
        self.records = [r for r in self.records if r is not record]


def _walk(path: Path) -> _Walk:
    return _walk_bytes(read_recording_bytes(path))


def _walk_bytes(data: bytes) -> _Walk:
    walk = _Walk(data)
    if len(data) < len(MAGIC):
        return walk  # killed while the magic was written (read_recording_bytes checked it)
    walk.has_footer = _has_footer(data)
    footer_damage = None if walk.has_footer else _footer_damage(data)
    walk.has_footer = walk.has_footer or footer_damage is not None  # finished, then hit
    end = len(data) - _FOOTER_BYTES if walk.has_footer else len(data)
    offset = walk.valid = len(MAGIC)
    good_ends: list[tuple[int, int]] = []  # (offset, message_end_time) of good chunks
    while offset + _RECORD_HEADER.size <= end:
        opcode, length = _RECORD_HEADER.unpack_from(data, offset)
        body = offset + _RECORD_HEADER.size
        if opcode not in KNOWN_OPCODES or body + length > end:
            resume = next_chunk(data, offset)
            if resume is None and not walk.has_footer:
                break  # the record a kill cut off: a tear, not damage
            skip_to = resume if resume is not None else end
            walk.damage.append(Damage(offset, skip_to - offset, "record framing is broken"))
            walk.expected_index = None
            offset = skip_to
            continue
        if opcode == Opcode.DATA_END:
            walk.data_end = offset
            offset = walk.valid = body + length
            _check_metadata_crcs(walk)
            _check_data_crc(walk, DataEnd.read(_stream(data, body, length)), walk.data_end)
            break
        try:
            _read_record(walk, opcode, offset, length, good_ends)
        except DamagedRecord as exc:
            walk.damage.append(_damage_of(data, offset, opcode, length, str(exc)))
            if opcode == Opcode.CHUNK:
                walk.expected_index = None  # its message indexes cannot be checked
        except (McapError, struct.error, ValueError, EOFError, IndexError) as exc:
            walk.damage.append(_damage_of(data, offset, opcode, length, f"unreadable: {exc}"))
        offset = walk.valid = body + length
    if walk.data_end is None:
        _check_metadata_crcs(walk)  # a torn file: no DataEnd, the metadata CRCs still count
    if walk.has_footer:
        _check_summary(walk, offset)
        walk.valid = len(data)
    if footer_damage is not None:
        why = f"{footer_damage}; the file is complete up to it, read by scanning the records"
        walk.damage.append(Damage(len(data) - _FOOTER_BYTES, _FOOTER_BYTES, why))
    _fill_times(walk, good_ends)
    return walk


def _read_record(
    walk: _Walk, opcode: int, offset: int, length: int, good_ends: list[tuple[int, int]]
) -> None:
    data = walk.data
    body = offset + _RECORD_HEADER.size
    if opcode == Opcode.CHUNK:
        _, end_ns, records = open_chunk(data, body, length)
        walk.records.extend(list(_inner_records(records)))  # all or nothing
        walk.expected_index = _message_index_of(records)
        good_ends.append((body, end_ns))
        return
    if opcode == Opcode.MESSAGE_INDEX:
        _check_message_index(walk, body, length)
        return
    walk.expected_index = None  # message indexes follow their chunk directly
    if opcode == Opcode.ATTACHMENT:
        (crc,) = _U32.unpack_from(data, body + length - 4)
        if crc != 0 and zlib.crc32(data[body : body + length - 4]) != crc:
            raise DamagedRecord("attachment CRC mismatch")
        walk.records.append(Attachment.read(_stream(data, body, length)))
    elif opcode == Opcode.HEADER:
        header = Header.read(_stream(data, body, length))
        walk.records.append(header)
        walk.unchecked.append((offset, _RECORD_HEADER.size + length, "header", header))
    elif opcode == Opcode.METADATA:
        metadata = Metadata.read(_stream(data, body, length))
        walk.records.append(metadata)
        walk.metadata.append((offset, _RECORD_HEADER.size + length, metadata))
    elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
        inner = list(_inner_records(data[offset : body + length]))
        walk.records.extend(inner)
        what = f"record (opcode 0x{opcode:02x}) outside the chunks"
        walk.unchecked.extend((offset, _RECORD_HEADER.size + length, what, r) for r in inner)
    # chunk and metadata indexes and the like only index what the data section holds


def _message_index_of(records: bytes) -> dict[int, list[tuple[int, int]]]:
    """What each channel's MessageIndex after this chunk must hold: (log_time, offset
    in the chunk's records) of every message, sorted."""
    index: dict[int, list[tuple[int, int]]] = {}
    offset = 0
    while offset + _RECORD_HEADER.size <= len(records):
        opcode, length = _RECORD_HEADER.unpack_from(records, offset)
        if opcode == Opcode.MESSAGE:
            body = offset + _RECORD_HEADER.size
            (channel_id,) = struct.unpack_from("<H", records, body)
            (log_time,) = _U64.unpack_from(records, body + 6)
            index.setdefault(channel_id, []).append((log_time, offset))
        offset += _RECORD_HEADER.size + length
    return {c: sorted(v) for c, v in index.items()}


def _check_message_index(walk: _Walk, body: int, length: int) -> None:
    """A MessageIndex must list exactly its channel's messages in the chunk before it."""
    expected = walk.expected_index
    if expected is None:
        return  # after a damaged chunk (already reported) or not after a chunk
    data = walk.data
    if length < 6:
        raise DamagedRecord("message index too short")
    channel_id, n = struct.unpack_from("<HI", data, body)
    if 6 + n != length or n % 16:
        raise DamagedRecord("message index length does not add up")
    flat = struct.unpack_from(f"<{n // 8}Q", data, body + 6)
    entries = sorted(zip(flat[0::2], flat[1::2], strict=True))
    if expected.pop(channel_id, []) != entries:  # an empty index of an absent channel is fine
        raise DamagedRecord(
            f"message index of channel {channel_id} does not match the chunk it indexes"
        )


def _inner_records(data: bytes) -> Iterator[Any]:
    offset = 0
    while offset < len(data):
        if offset + _RECORD_HEADER.size > len(data):
            raise DamagedRecord("a record inside the chunk is cut off")
        opcode, length = _RECORD_HEADER.unpack_from(data, offset)
        body = offset + _RECORD_HEADER.size
        if body + length > len(data):
            raise DamagedRecord("a record inside the chunk runs past its end")
        if opcode == Opcode.SCHEMA:
            yield Schema.read(_stream(data, body, length))
        elif opcode == Opcode.CHANNEL:
            yield Channel.read(_stream(data, body, length))
        elif opcode == Opcode.MESSAGE:
            yield Message.read(_stream(data, body, length), length)
        offset = body + length


_WHAT: dict[int, str] = {
    Opcode.CHUNK: "chunk",
    Opcode.ATTACHMENT: "attachment",
    Opcode.METADATA: "metadata record",
    Opcode.MESSAGE_INDEX: "message index",
    Opcode.HEADER: "header",
}


def _damage_of(data: bytes, offset: int, opcode: int, length: int, reason: str) -> Damage:
    """A Damage for the record at ``offset``, with its chunk's time range if readable."""
    what = _WHAT.get(opcode, f"record (opcode 0x{opcode:02x})")
    start_ns = end_ns = None
    if opcode == Opcode.CHUNK and length >= _CHUNK_HEADER.size:
        start_ns, end_ns, _, _ = _CHUNK_HEADER.unpack_from(data, offset + _RECORD_HEADER.size)
        if start_ns > end_ns:
            start_ns = end_ns = None  # the times themselves are damaged
    return Damage(offset, _RECORD_HEADER.size + length, f"{what}: {reason}", start_ns, end_ns)


def _check_metadata_crcs(walk: _Walk) -> None:
    """Each metadata record named in ``metadata_crc32`` must match its CRC there; a
    record that does not is damage, located, and left out. Records it does not name
    stay unchecked (the data-section CRC is their only check)."""
    crcs = [m for _, _, m in walk.metadata if m.name == METADATA_CRCS]
    listed = dict(crcs[0].metadata) if len(crcs) == 1 else {}
    seen: set[str] = set()
    for offset, length, record in walk.metadata:
        if record.name == METADATA_CRCS:
            continue
        recorded = listed.get(record.name)
        if record.name == RECORDER_STATS and recorded is None:
            _check_recorder_stats(walk, offset, length, record)
            continue
        if recorded is None or record.name in seen:
            walk.unchecked.append((offset, length, f"metadata record {record.name!r}", record))
            continue
        seen.add(record.name)
        computed = crc32_of_metadata(record.name, record.metadata)
        if computed != recorded:
            why = (
                f"metadata record {record.name!r}: CRC mismatch (recorded {recorded}, computed "
                f"{computed} in {METADATA_CRCS!r}): its content is damaged, never used"
            )
            walk.damage.append(Damage(offset, length, why))
            walk.drop(record)
    for name in sorted(set(listed) - seen):
        walk.damage.append(Damage(0, 0, (
            f"metadata record {name!r}: listed in {METADATA_CRCS!r} but not in the file "
            "(lost, or its name is damaged)")))  # fmt: skip


def _check_recorder_stats(walk: _Walk, offset: int, length: int, record: Metadata) -> None:
    """``recorder_stats`` (written at close, after ``metadata_crc32``) repeats the
    ``/recorder`` message, which a chunk's CRC vouches for: it must match it."""
    topics = {r.id: r.topic for r in walk.records if isinstance(r, Channel)}
    stats = [r for r in walk.records if isinstance(r, Message)
             and topics.get(r.channel_id) == "/recorder"]  # fmt: skip
    what = f"metadata record {record.name!r}"
    try:
        message = json.loads(stats[-1].data) if stats else None
    except ValueError:
        message = None
    if not isinstance(message, dict):
        walk.unchecked.append((offset, length, what, record))  # nothing to check it against
        return
    if {k: str(v) for k, v in message.items()} != dict(record.metadata):
        why = f"{what}: does not match the /recorder message it repeats: damaged, never used"
        walk.damage.append(Damage(offset, length, why))
        walk.drop(record)


def _check_data_crc(walk: _Walk, data_end: DataEnd, offset: int) -> None:
    """The data section CRC covers everything before DataEnd. When it fails and no
    damage found so far explains it, the damage is in a record that has no check of
    its own: each such record is reported and left out (none is trusted)."""
    recorded = data_end.data_section_crc
    if recorded == 0:
        return
    computed = zlib.crc32(walk.data[:offset])
    if computed == recorded or walk.damage:
        return  # intact, or the damage already located accounts for the mismatch
    why = (
        f"the data section CRC fails (recorded {recorded:08x}, computed {computed:08x}) "
        "and no record with a check of its own is damaged, so this one, which has none, "
        "may be: not trusted"
    )
    if not walk.unchecked:
        walk.damage.append(Damage(offset, _RECORD_HEADER.size + 4, (
            f"data end: {why.replace('this one, which has none, may be', 'the CRC itself is')}"
        )))  # fmt: skip
        return
    for at, length, what, record in walk.unchecked:
        walk.damage.append(Damage(at, length, f"{what}: {why}"))
        walk.drop(record)


def _check_summary(walk: _Walk, summary_start: int) -> None:
    """The footer's summary CRC covers the summary section and the footer's own
    offsets; ``summary_start`` must point just after DataEnd. Nothing here reads the
    summary (every read scans), so a damaged one is reported and ignored."""
    data = walk.data
    footer = len(data) - _FOOTER_BYTES
    start, offset_start, recorded = struct.unpack_from("<QQI", data, footer + _RECORD_HEADER.size)
    where = "read by scanning the records instead (the summary is not used)"
    problems = []
    if walk.data_end is None:
        return  # no DataEnd: the framing damage before the footer is reported already
    if start not in (0, summary_start) or (start == 0 and footer > summary_start):
        problems.append(f"the footer's summary_start is {start}, but the summary starts at "
                        f"byte {summary_start}")  # fmt: skip
    if recorded != 0:
        computed = zlib.crc32(data[summary_start : footer + _RECORD_HEADER.size + 16])
        if computed != recorded:
            problems.append(f"summary CRC mismatch (recorded {recorded:08x}, computed "
                            f"{computed:08x})")  # fmt: skip
    del offset_start  # covered by the CRC
    if problems:
        walk.damage.append(Damage(summary_start, len(data) - summary_start, (
            f"summary section: {'; '.join(problems)}: its indexes and statistics are damaged "
            f"(a seeking reader would misread the file); {where}")))  # fmt: skip


def _fill_times(walk: _Walk, good_ends: list[tuple[int, int]]) -> None:
    """A damaged stretch whose own times are unreadable lost what lies between the
    good chunks around it: from the previous one's end to the next one's start."""
    filled = []
    for d in walk.damage:
        if d.start_ns is not None or not good_ends:
            filled.append(d)
            continue
        before = [t for off, t in good_ends if off < d.offset]
        after_start = _next_chunk_start(walk.data, good_ends, d.offset + d.length)
        filled.append(
            Damage(
                d.offset,
                d.length,
                d.reason,
                before[-1] if before else None,
                after_start,
            )
        )
    walk.damage = filled


def _next_chunk_start(data: bytes, good: list[tuple[int, int]], offset: int) -> int | None:
    for body, _ in good:
        if body >= offset:
            (start_ns,) = _U64.unpack_from(data, body)
            return int(start_ns)
    return None


def crcs_hold(data: bytes) -> bool:
    """Whether ``data`` is a finished file whose data-section CRC and summary CRC are
    both recorded and both hold: then no byte of it is damaged (two CRC passes, no
    parsing). False means: walk it with ``locate_damage`` to find out."""
    if not _has_footer(data):
        return False
    footer = len(data) - _FOOTER_BYTES
    start, _, summary_crc = struct.unpack_from("<QQI", data, footer + _RECORD_HEADER.size)
    data_end = (start or footer) - _RECORD_HEADER.size - 4
    if summary_crc == 0 or data_end < len(MAGIC) or start > footer:
        return False
    opcode, length = _RECORD_HEADER.unpack_from(data, data_end)
    if opcode != Opcode.DATA_END or length != 4:
        return False
    (data_crc,) = _U32.unpack_from(data, data_end + _RECORD_HEADER.size)
    summary = zlib.crc32(
        data[data_end + _RECORD_HEADER.size + 4 : footer + _RECORD_HEADER.size + 16]
    )
    return bool(
        data_crc != 0 and zlib.crc32(data[:data_end]) == data_crc and summary == summary_crc
    )


def locate_damage(data: bytes) -> tuple[list[Damage], set[str]]:
    """Every damaged record of the file ``data`` (see the module doc) and the names of
    the metadata records that are left out because of it."""
    walk = _walk_bytes(data)
    kept = {r.name for r in walk.records if isinstance(r, Metadata)}
    return walk.damage, {m.name for _, _, m in walk.metadata} - kept


def read_messages(
    path: Path,
    topics: Iterable[str] | None = None,
    *,
    log_time_order: bool = True,
    salvage: bool = False,
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """``(topic, log_time_ns, message)`` for every message, decoded from JSON.

    Read front to back, torn files up to their last complete chunk. A damaged chunk
    raises CorruptRecordingError before anything is yielded, unless ``salvage``:
    then the messages of the undamaged chunks come. Messages come in log-time order
    (ties in file order), or in file order with ``log_time_order=False``."""
    walk = _walk(path)
    if walk.damage and not salvage:
        raise CorruptRecordingError(Path(path), walk.damage)
    wanted = None if topics is None else set(topics)
    linear = _linear_messages(walk, wanted)
    if log_time_order:
        yield from sorted(linear, key=lambda m: m[1])  # stable: ties keep file order
    else:
        yield from linear


def _linear_messages(
    walk: _Walk, wanted: set[str] | None
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    channels: dict[int, str] = {}
    for record in walk.records:
        if isinstance(record, Channel):
            channels[record.id] = record.topic
        elif isinstance(record, Message):
            topic = channels.get(record.channel_id)
            if topic is not None and (wanted is None or topic in wanted):
                yield topic, record.log_time, json.loads(record.data)


@dataclass
class _Stream:
    schema: str
    count: int = 0
    first_ns: int | None = None
    last_ns: int | None = None

    def add(self, t_ns: int) -> None:
        self.count += 1
        if self.first_ns is None or t_ns < self.first_ns:
            self.first_ns = t_ns
        if self.last_ns is None or t_ns > self.last_ns:
            self.last_ns = t_ns

    def to_dict(self) -> dict[str, Any]:
        first, last = self.first_ns, self.last_ns
        span = (last - first) / 1e9 if first is not None and last is not None else 0.0
        rate = (self.count - 1) / span if self.count > 1 and span > 0 else None
        return {
            "schema": self.schema,
            "count": self.count,
            "rate_hz": None if rate is None else round(rate, 3),
            "first_ns": self.first_ns,
            "last_ns": self.last_ns,
        }


@dataclass
class _Contents:
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    streams: dict[str, _Stream] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[Attachment] = field(default_factory=list)
    library: str = ""


def file_info(path: Path) -> dict[str, Any]:
    """Streams (schema, count, rate, first/last time), duration, metadata, attachments,
    whether the file is torn and what is damaged, from one linear pass."""
    scan = _walk(path)
    contents = _Contents()
    start: int | None = None
    end: int | None = None
    for record in scan.records:
        if isinstance(record, Schema):
            contents.schemas[record.id] = record
        elif isinstance(record, Channel):
            contents.channels[record.id] = record
            schema = contents.schemas.get(record.schema_id)
            contents.streams.setdefault(record.topic, _Stream(schema.name if schema else ""))
        elif isinstance(record, Message):
            t = record.log_time
            channel = contents.channels.get(record.channel_id)
            if channel is None:
                continue  # its channel was in a damaged chunk
            contents.streams[channel.topic].add(t)
            start = t if start is None else min(start, t)
            end = t if end is None else max(end, t)
        elif isinstance(record, Metadata):
            contents.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Attachment):
            contents.attachments.append(record)
        elif isinstance(record, Header):
            contents.library = record.library
    messages = sum(s.count for s in contents.streams.values())
    return {
        "path": str(path),
        "torn": scan.torn,
        "corrupt": bool(scan.damage),
        "damage": [d.to_dict() for d in scan.damage],
        "bytes": len(scan.data),
        "bytes_readable": scan.valid,
        "library": contents.library,
        "messages": messages,
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end - start) / 1e9 if start is not None and end is not None else 0.0,
        "streams": {topic: s.to_dict() for topic, s in sorted(contents.streams.items())},
        "metadata": contents.metadata,
        "attachments": [
            {"name": a.name, "media_type": a.media_type, "bytes": len(a.data)}
            for a in contents.attachments
        ],
    }


def recover(src: Path, dst: Path) -> dict[str, Any]:
    """Rewrite ``src`` (torn, damaged or not) into a finished file at ``dst``: the same
    schemas, channels, messages (times, sequence numbers, bytes), metadata and
    attachments as its readable, undamaged records, plus a ``recovery`` metadata
    record that names every damaged stretch left out. Returns what was written and
    the damage (a damaged chunk's messages are never rewritten with fresh CRCs)."""
    scan = _walk(src)
    src_name = Path(src).name
    with open(dst, "xb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD, enable_data_crcs=True)
        header_done = False
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        counts = {"messages": 0, "metadata": 0, "attachments": 0}
        crcs: dict[str, str] = {}
        kept: list[str] = []
        for record in scan.records:
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
                header_done = True
                continue
            if not header_done:
                writer.start()
                header_done = True
            if isinstance(record, Schema) and record.id not in schema_ids:
                schema_ids[record.id] = writer.register_schema(
                    record.name, record.encoding, record.data
                )
            elif isinstance(record, Channel) and record.id not in channel_ids:
                channel_ids[record.id] = writer.register_channel(
                    record.topic,
                    record.message_encoding,
                    schema_ids.get(record.schema_id, 0),
                    dict(record.metadata),
                )
            elif isinstance(record, Message) and record.channel_id in channel_ids:
                writer.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
                counts["messages"] += 1
            elif isinstance(record, Metadata) and record.name == METADATA_CRCS:
                crcs = dict(record.metadata)  # rewritten below, for what is kept
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                kept.append(record.name)
                counts["metadata"] += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(
                    record.create_time, record.log_time, record.name, record.media_type, record.data
                )
                counts["attachments"] += 1
        if not header_done:
            writer.start()
        recovery = {
            "source": src_name,
            "source_torn": str(scan.torn).lower(),
            "source_bytes": str(len(scan.data)),
            "source_bytes_readable": str(scan.valid),
            "messages": str(counts["messages"]),
            "source_damage": json.dumps([d.to_dict() for d in scan.damage]),
        }
        writer.add_metadata("recovery", recovery)
        # the source's CRCs of the records kept (they were checked against them), so
        # only what was verified is vouched for again; plus the recovery record's own
        verified = {name: crcs[name] for name in kept if name in crcs}
        verified["recovery"] = crc32_of_metadata("recovery", recovery)
        writer.add_metadata(METADATA_CRCS, verified)
        writer.finish()  # type: ignore[no-untyped-call]
    return {"torn": scan.torn, "damage": scan.damage, **counts}
