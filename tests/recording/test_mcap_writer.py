"""The lean MCAP writer writes exactly the bytes of ``mcap``'s own Writer."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from trialrunner.recording.mcap_writer import ChunkWriter

_TYPES = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


def _calls(writer: Writer | ChunkWriter, seed: int) -> None:
    """The recorder's sequence of calls, with random messages, flushes and late channels."""
    rng = random.Random(seed)
    writer.start(profile="", library="trialrunner/test")
    writer.add_metadata("trial", {"index": "3", "spec": "{}"})
    writer.add_metadata("recorder", {})
    writer.add_attachment(0, 17, "protocol.yaml", "application/yaml", b"format: x\n" * 40)
    channels = []
    t = 1_700_000_000_000_000_000
    seq: dict[int, int] = {}
    for i in range(4000):
        if i in (0, 3, 700, 2500):  # channels appear as topics are first written
            schema = writer.register_schema(f"s{i}", "jsonschema", b'{"type":"object"}')
            channels.append(writer.register_channel(f"/t{i}", "json", schema))
        ch = rng.choice(channels)
        t += rng.choice((0, 1, 10_000_000))
        x, y = rng.random(), rng.randrange(10 ** rng.randrange(1, 9))
        data = f'{{"x":{x!r},"y":{y}}}'.encode()
        writer.add_message(ch, t, data, t, seq.get(ch, 0))
        seq[ch] = seq.get(ch, 0) + 1
        if rng.random() < 0.003:
            writer.flush()  # the recorder closes a chunk every second of session time
    writer.flush()
    writer.flush()  # an empty chunk is not written
    writer.finish()


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
@pytest.mark.parametrize("data_crcs", [False, True])
@pytest.mark.parametrize("chunk_size", [256 * 1024, 4096])
def test_same_bytes_as_the_mcap_writer(compression: str, data_crcs: bool, chunk_size: int) -> None:
    ours, theirs = io.BytesIO(), io.BytesIO()
    _calls(
        ChunkWriter(
            ours, chunk_size=chunk_size, compression=compression, enable_data_crcs=data_crcs
        ),
        seed=chunk_size,
    )
    _calls(
        Writer(
            theirs,
            chunk_size=chunk_size,
            compression=_TYPES[compression],
            enable_data_crcs=data_crcs,
        ),
        seed=chunk_size,
    )
    assert ours.getvalue() == theirs.getvalue()
    ours.seek(0)
    reader = make_reader(ours)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count == 4000
    assert all(ci.message_index_offsets for ci in summary.chunk_indexes)  # indexes kept
    assert sum(1 for _ in reader.iter_messages()) == 4000


def test_an_unknown_compression_is_refused() -> None:
    with pytest.raises(ValueError, match="zstd, lz4 or none"):
        ChunkWriter(io.BytesIO(), compression="brotli")


def test_a_zstd_level_changes_the_chunk_bytes_not_the_records() -> None:
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    def chunks(level: int | None) -> list[Chunk]:
        out = io.BytesIO()
        _calls(ChunkWriter(out, chunk_size=64 * 1024, compression_level=level), seed=7)
        out.seek(0)
        return [r for r in StreamReader(out, emit_chunks=True).records if isinstance(r, Chunk)]

    default, fast, small = chunks(None), chunks(1), chunks(19)
    unpack = zstandard.ZstdDecompressor().decompress
    for a, b, c in zip(default, fast, small, strict=True):
        assert unpack(b.data) == unpack(a.data) == unpack(c.data)
    size = [sum(len(c.data) for c in run) for run in (default, fast, small)]
    assert size[2] < size[0] and size[1] != size[0]  # the level was used
