"""Reading recordings, whole or torn, and rewriting a torn one into a clean file.

A file whose writer was killed has no summary or footer, so ``mcap.make_reader``
cannot seek in it. It is still readable front to back: the outer records (chunks,
metadata, attachments) are length-prefixed, so the valid prefix ends at the last
record that is complete; everything in it is read linearly with the stock
``StreamReader`` and the partial record after it (the open chunk) is what was lost.
"""

from __future__ import annotations

import io
import json
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_OPCODE_FOOTER = 0x02


class ReaderError(Exception):
    """A file that is not an MCAP recording at all."""


@dataclass
class _Scan:
    """The result of walking a file's outer records."""

    data: bytes
    valid: int  # bytes of complete records, from the start of the file
    has_footer: bool

    @property
    def torn(self) -> bool:
        return not self.has_footer


def _scan(path: Path) -> _Scan:
    data = Path(path).read_bytes()
    if len(data) < len(MAGIC):
        if MAGIC.startswith(data):
            return _Scan(data, 0, False)  # killed before the header was written
        raise ReaderError(f"{path}: not an MCAP file")
    if data[: len(MAGIC)] != MAGIC:
        raise ReaderError(f"{path}: not an MCAP file (bad magic)")
    offset = len(MAGIC)
    while offset + _RECORD_HEADER.size <= len(data):
        opcode, length = _RECORD_HEADER.unpack_from(data, offset)
        end = offset + _RECORD_HEADER.size + length
        if end > len(data):
            break
        offset = end
        if opcode == _OPCODE_FOOTER:
            return _Scan(data, offset, data[offset : offset + len(MAGIC)] == MAGIC)
    return _Scan(data, offset, False)


def _records(scan: _Scan) -> Iterator[Any]:
    """Every record of the data section in the valid prefix, chunks opened, in file
    order (the summary section, which only repeats and indexes, is skipped)."""
    if scan.valid == 0:
        return
    prefix = scan.data[: scan.valid]
    if scan.has_footer:
        prefix += MAGIC
    stream = StreamReader(io.BytesIO(prefix), skip_magic=False)
    records = stream.records
    while True:
        try:
            record = next(records)
        except StopIteration:
            return
        except McapError:
            # The end of a prefix without a footer: StreamReader asks for one more record.
            return
        if isinstance(record, DataEnd):
            return
        yield record


def read_messages(
    path: Path, topics: Iterable[str] | None = None, *, log_time_order: bool = True
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    """``(topic, log_time_ns, message)`` for every message, decoded from JSON.

    A finished file is read with the stock seeking reader; a torn one linearly, up
    to its last complete chunk. Either way messages come in log-time order (ties in
    file order), or in file order with ``log_time_order=False``."""
    wanted = None if topics is None else set(topics)
    scan = _scan(path)
    if scan.has_footer:
        with open(path, "rb") as f:
            reader = make_reader(f)
            for _, channel, message in reader.iter_messages(
                topics=wanted, log_time_order=log_time_order
            ):
                yield channel.topic, message.log_time, json.loads(message.data)
        return
    linear = _linear_messages(scan, wanted)
    if log_time_order:
        yield from sorted(linear, key=lambda m: m[1])  # stable: ties keep file order
    else:
        yield from linear


def _linear_messages(
    scan: _Scan, wanted: set[str] | None
) -> Iterator[tuple[str, int, dict[str, Any]]]:
    channels: dict[int, str] = {}
    for record in _records(scan):
        if isinstance(record, Channel):
            channels[record.id] = record.topic
        elif isinstance(record, Message):
            topic = channels[record.channel_id]
            if wanted is None or topic in wanted:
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
    """Streams (schema, count, rate, first/last time), duration, metadata, attachments
    and whether the file is torn, from one linear pass (works on torn files)."""
    scan = _scan(path)
    contents = _Contents()
    start: int | None = None
    end: int | None = None
    for record in _records(scan):
        if isinstance(record, Schema):
            contents.schemas[record.id] = record
        elif isinstance(record, Channel):
            contents.channels[record.id] = record
            schema = contents.schemas.get(record.schema_id)
            contents.streams.setdefault(record.topic, _Stream(schema.name if schema else ""))
        elif isinstance(record, Message):
            t = record.log_time
            contents.streams[contents.channels[record.channel_id].topic].add(t)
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
    """Rewrite ``src`` (torn or not) into a finished file at ``dst``: the same schemas,
    channels, messages (times, sequence numbers, bytes), metadata and attachments,
    plus a ``recovery`` metadata record. Returns ``file_info`` of the source scan."""
    scan = _scan(src)
    src_name = Path(src).name
    with open(dst, "xb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        header_done = False
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        counts = {"messages": 0, "metadata": 0, "attachments": 0}
        for record in _records(scan):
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
            elif isinstance(record, Message):
                writer.add_message(
                    channel_ids[record.channel_id],
                    record.log_time,
                    record.data,
                    record.publish_time,
                    record.sequence,
                )
                counts["messages"] += 1
            elif isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
                counts["metadata"] += 1
            elif isinstance(record, Attachment):
                writer.add_attachment(
                    record.create_time, record.log_time, record.name, record.media_type, record.data
                )
                counts["attachments"] += 1
        if not header_done:
            writer.start()
        writer.add_metadata(
            "recovery",
            {
                "source": src_name,
                "source_torn": str(scan.torn).lower(),
                "source_bytes": str(len(scan.data)),
                "source_bytes_readable": str(scan.valid),
                "messages": str(counts["messages"]),
            },
        )
        writer.finish()  # type: ignore[no-untyped-call]
    return {"torn": scan.torn, **counts}
