"""Reading torn files: a file cut anywhere reads as a prefix of what was written."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from trialrunner.recording import topics
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.reader import (
    MAGIC,
    EmptyRecordingError,
    ReaderError,
    file_info,
    read_messages,
    recover,
)


def _recording(path: Path, seconds: int = 6) -> list[tuple[str, int, dict[str, Any]]]:
    with McapRecorder(
        path, to_ns=lambda t: round(t * 1e9), metadata={"trial": {"index": "1"}}
    ) as rec:
        for i in range(seconds * 100):
            rec.write(topics.FT, i / 100, {"fx": i, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0})
            if i % 10 == 0:
                rec.write("/sim/truth", i / 100, {"distance_m": i / 1000})
    with open(path, "rb") as f:
        return [
            (c.topic, m.log_time, json.loads(m.data))
            for _, c, m in make_reader(f).iter_messages(log_time_order=False)
        ]


def test_a_file_cut_anywhere_reads_as_a_prefix(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    written = _recording(full)
    data = full.read_bytes()
    cut = tmp_path / "cut.mcap"
    lengths = sorted({*range(1, len(data), max(1, len(data) // 60)), 7, 8, 9, len(data) - 1})
    counts = []
    for length in lengths:
        cut.write_bytes(data[:length])
        messages = list(read_messages(cut, log_time_order=False))
        assert messages == written[: len(messages)], length
        info = file_info(cut)
        assert info["torn"] and info["messages"] == len(messages)
        counts.append(len(messages))
    assert counts == sorted(counts)  # more bytes never read fewer messages
    assert counts[0] == 0 and counts[-1] >= len(written) - 1  # only the /recorder stats lost
    cut.write_bytes(b"")  # 0 bytes: not a torn recording, an empty file
    with pytest.raises(EmptyRecordingError, match="empty"):
        file_info(cut)
    # What a cut loses is the open chunk, and no chunk spans more than a second.
    with open(full, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) >= 6
    for chunk in summary.chunk_indexes:
        assert chunk.message_end_time - chunk.message_start_time <= 1_000_000_000


def test_a_torn_file_keeps_its_metadata_and_recovers_to_the_same_messages(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    written = _recording(full)
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(full.read_bytes()[: full.stat().st_size // 2])
    info = file_info(torn)
    assert info["metadata"]["trial"] == {"index": "1"}
    assert info["metadata"]["recorder"]["software"] == "trialrunner"
    partial = list(read_messages(torn))
    assert 0 < len(partial) < len(written)
    assert [t for _, t, _ in partial] == sorted(t for _, t, _ in partial)

    clean = tmp_path / "clean.mcap"
    assert recover(torn, clean)["messages"] == len(partial)
    assert not file_info(clean)["torn"]
    assert list(read_messages(clean)) == partial  # the same order, torn or finished
    assert file_info(clean)["metadata"]["recovery"]["source"] == "torn.mcap"
    with pytest.raises(FileExistsError):
        recover(torn, clean)  # never overwrites


def test_topic_filter_and_log_time_order_of_finished_files(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    written = _recording(path, seconds=2)
    truth = list(read_messages(path, topics=["/sim/truth"]))
    assert truth == [m for m in written if m[0] == "/sim/truth"]
    times = [t for _, t, _ in read_messages(path)]
    assert times == sorted(times)


def test_files_that_are_not_mcap_are_refused(tmp_path: Path) -> None:
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"PK\x03\x04 a zip file")
    with pytest.raises(ReaderError, match="not an MCAP file"):
        file_info(bogus)
    with pytest.raises(ReaderError):
        list(read_messages(bogus))
    bogus.write_bytes(MAGIC[:4])  # killed while writing the magic: torn, empty
    assert file_info(bogus)["messages"] == 0
