"""An MCAP writer with a lean per-message path, writing the same bytes as ``mcap``'s own.

``mcap.writer.Writer`` spends about 3.5 µs of Python per message (a ``Message``
record object, a ``BytesIO`` seek-and-patch per record, one ``struct.pack`` per
field, one per message-index entry); at the dry run's ~620,000 messages per
simulated participant that would be a fifth of the run (and in a live session it
holds, on the writer thread, the GIL the sensor threads need). ``ChunkWriter``
keeps the subset of the Writer's API the recorder uses (``start``,
``add_metadata``, ``add_attachment``, ``register_schema``, ``register_channel``,
``add_message``, ``flush``, ``finish``) and builds each chunk's message records
with one ``struct.pack`` per message and each message index with one
``struct.pack`` per channel. Everything else (header, schemas, channels, chunks,
indexes, statistics, summary offsets, footer, CRCs) is
written with ``mcap``'s own record classes, in ``Writer``'s order; a test checks
that both writers give byte-identical files for the same calls, so every MCAP
reader (Foxglove, the ``mcap`` CLI, the C++ indexed reader) reads them the same.
That is at ``Writer``'s zstd level (3); ``compression_level`` picks another, which
changes the compressed bytes of each chunk and nothing else (tested).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping
from typing import IO, Any

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType

MCAP0_MAGIC = b"\x89MCAP0\r\n"
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, length, channel, sequence, log, publish
_MESSAGE_HEAD_SIZE = _MESSAGE_HEAD.size  # 31
_MESSAGE = int(Opcode.MESSAGE)
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel, records length
_FOOTER_CRC_HEAD = struct.Struct("<BQQQ")


def _compressor(compression: str | CompressionType, level: int | None) -> tuple[str, Any]:
    if isinstance(compression, CompressionType):
        compression = compression.name.lower()
    if compression == "zstd":
        import zstandard

        # one context for the file: no per-chunk setup (level 3 is zstandard.compress's)
        return "zstd", zstandard.ZstdCompressor(level=3 if level is None else level).compress
    if compression == "lz4":
        import lz4.frame  # type: ignore[import-untyped]

        return "lz4", lz4.frame.compress
    if compression in ("", "none"):
        return "", None
    raise ValueError(f"unknown chunk compression {compression!r} (zstd, lz4 or none)")


class ChunkWriter:
    """Chunked MCAP with every index and the summary (``mcap``'s ``Writer`` defaults)."""

    def __init__(
        self,
        stream: IO[bytes],
        *,
        chunk_size: int = 1024 * 1024,
        compression: str | CompressionType = "zstd",
        enable_crcs: bool = True,
        enable_data_crcs: bool = False,
        compression_level: int | None = None,
    ) -> None:
        """``compression_level``: zstd's level (default 3, as ``mcap``'s Writer); lz4
        and none have none to set."""
        self._stream = stream
        self._rb = RecordBuilder()
        self._chunk_size = chunk_size
        self._compression, self._compress = _compressor(compression, compression_level)
        self._crcs = enable_crcs
        self._data_crcs = enable_data_crcs
        self._data_crc = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._stats = Statistics(
            attachment_count=0, channel_count=0, channel_message_counts={}, chunk_count=0,
            message_count=0, message_end_time=0, message_start_time=0, metadata_count=0,
            schema_count=0,
        )  # fmt: skip
        self._counts: dict[int, int] = self._stats.channel_message_counts
        self._reset_chunk()

    # ---- the chunk in progress ------------------------------------------------------------

    def _reset_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._size = 0  # bytes of chunk records so far
        self._n = 0  # messages in the chunk
        self._start = 0
        self._end = 0
        self._index: dict[int, list[int]] = {}  # channel -> [log time, offset, …]

    def _add_record(self, record: Schema | Channel) -> None:
        rb = RecordBuilder()
        record.write(rb)
        data: bytes = rb.end()  # type: ignore[no-untyped-call]
        self._parts.append(data)
        self._size += len(data)
        if self._size > self._chunk_size:
            self._finalize_chunk()

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        # the file's statistics are brought up to date per chunk (_finalize_chunk)
        if self._n == 0:
            self._start = self._end = log_time
        elif log_time < self._start:
            self._start = log_time
        elif log_time > self._end:
            self._end = log_time
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        size = self._size
        index += (log_time, size)
        n = len(data)
        self._parts += (
            _MESSAGE_HEAD.pack(_MESSAGE, 22 + n, channel_id, sequence, log_time, publish_time),
            data,
        )
        self._size = size = size + _MESSAGE_HEAD_SIZE + n
        self._n += 1
        if size > self._chunk_size:
            self._finalize_chunk()

    def _finalize_chunk(self) -> None:
        if self._n == 0:
            return
        stats = self._stats
        if stats.message_count == 0 or self._start < stats.message_start_time:
            stats.message_start_time = self._start
        if self._end > stats.message_end_time:
            stats.message_end_time = self._end
        stats.message_count += self._n
        counts = self._counts
        for channel_id, flat in self._index.items():
            counts[channel_id] = counts.get(channel_id, 0) + len(flat) // 2
        stats.chunk_count += 1
        data = b"".join(self._parts)
        compressed = data if self._compress is None else self._compress(data)
        chunk = Chunk(
            compression=self._compression,
            data=compressed,
            message_start_time=self._start,
            message_end_time=self._end,
            uncompressed_crc=zlib.crc32(data) if self._crcs else 0,
            uncompressed_size=len(data),
        )
        self._flush()
        chunk_start = self._stream.tell()
        chunk.write(self._rb)
        chunk_length = self._rb.count
        self._flush()
        index_start = self._stream.tell()
        offsets: dict[int, int] = {}
        pieces = []
        at = 0
        for channel_id, flat in self._index.items():
            offsets[channel_id] = index_start + at
            records = 8 * len(flat)
            pieces.append(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + records, channel_id, records))
            pieces.append(struct.pack(f"<{len(flat)}Q", *flat))
            at += 15 + records
        self._write(b"".join(pieces))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=chunk.message_start_time,
                message_end_time=chunk.message_end_time,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=offsets,
                message_index_length=at,
                compression=chunk.compression,
                compressed_size=len(compressed),
                uncompressed_size=chunk.uncompressed_size,
            )
        )
        self._reset_chunk()

    # ---- the rest of the Writer API --------------------------------------------------------

    def _write(self, data: bytes) -> None:
        if self._data_crcs:
            self._data_crc = zlib.crc32(data, self._data_crc)
        self._stream.write(data)

    def _flush(self) -> None:
        self._write(self._rb.end())  # type: ignore[no-untyped-call]

    def start(self, profile: str = "", library: str = LIBRARY_IDENTIFIER) -> None:
        self._write(MCAP0_MAGIC)
        Header(profile, library).write(self._rb)
        self._flush()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._schemas[schema_id] = schema
        self._stats.schema_count += 1
        self._add_record(schema)
        return schema_id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(
            id=channel_id, topic=topic, message_encoding=message_encoding,
            schema_id=schema_id, metadata=dict(metadata or {}),
        )  # fmt: skip
        self._channels[channel_id] = channel
        self._stats.channel_count += 1
        self._add_record(channel)
        return channel_id

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._flush()
        offset = self._stream.tell()
        self._stats.metadata_count += 1
        Metadata(name=name, metadata=dict(data)).write(self._rb)
        self._metadata_indexes.append(
            MetadataIndex(offset=offset, length=self._rb.count, name=name)
        )
        self._flush()

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        self._flush()
        offset = self._stream.tell()
        self._stats.attachment_count += 1
        Attachment(
            create_time=create_time, log_time=log_time, name=name, media_type=media_type,
            data=data,
        ).write(self._rb)  # fmt: skip
        self._attachment_indexes.append(
            AttachmentIndex(
                offset=offset,
                length=self._rb.count,
                create_time=create_time,
                log_time=log_time,
                data_size=len(data),
                name=name,
                media_type=media_type,
            )
        )
        self._flush()

    def flush(self) -> None:
        """Close the chunk in progress (if it has messages) and flush the stream."""
        self._finalize_chunk()
        self._flush()
        self._stream.flush()

    def finish(self) -> None:
        """The last chunk, the data end, the summary and the footer (``Writer.finish``)."""
        self._finalize_chunk()
        DataEnd(self._data_crc).write(self._rb)
        self._flush()
        summary_start = self._stream.tell()
        rb = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: Any) -> None:
            start = rb.count
            for r in records:
                r.write(rb)
            offsets.append(SummaryOffset(opcode, summary_start + start, rb.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [self._stats])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, self._attachment_indexes)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offset_start = summary_start + rb.count
        for o in offsets:
            o.write(rb)
        summary: bytes = rb.end()  # type: ignore[no-untyped-call]
        crc = 0
        if self._crcs:
            crc = zlib.crc32(summary)
            head = _FOOTER_CRC_HEAD.pack(
                Opcode.FOOTER, 8 + 8 + 4, summary_start if summary else 0, offset_start
            )
            crc = zlib.crc32(head, crc)
        self._stream.write(summary)
        Footer(
            summary_start=summary_start if summary else 0,
            summary_offset_start=offset_start,
            summary_crc=crc,
        ).write(self._rb)
        self._flush()
        self._stream.write(MCAP0_MAGIC)
