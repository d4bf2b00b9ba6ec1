"""Damaged recordings: every chunk's CRC is checked on reading; a damaged chunk is
reported with its offset and time range, the rest is salvaged, nothing damaged is
passed on or rewritten, and the commands exit non-zero."""

from __future__ import annotations

import json
import random
import struct
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.analysis.read import load_recording
from trialrunner.cli import main
from trialrunner.clock import SimClock
from trialrunner.recording import topics
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.reader import (
    CorruptRecordingError,
    file_info,
    read_messages,
)
from trialrunner.recording.store import SessionStore

_RECORD = struct.Struct("<BQ")
_CHUNK = struct.Struct("<QQQI")
N = 3000


def _write(path: Path) -> None:
    clock = SimClock()
    with McapRecorder(
        path, to_ns=clock.to_ns, metadata={}, chunk_size=8 * 1024, wall_clock_chunks=False
    ) as rec:
        for i in range(N):
            clock.sleep_until(clock.now() + 0.001)
            wrench = {"fx": 0.001 * i, "fy": -0.5, "fz": 1.0 + i % 7, "tx": 0.0, "ty": 0.1,
                      "tz": float(i)}  # fmt: skip
            rec.write(topics.FT, clock.now(), wrench)


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("integrity") / "good.mcap"
    _write(path)
    return path


def _chunks(data: bytes) -> list[tuple[int, int, int, int, int]]:
    """(offset, length, start_ns, end_ns, first byte of the compressed records)."""
    out, offset = [], 8
    while offset + 9 <= len(data):
        opcode, length = _RECORD.unpack_from(data, offset)
        if opcode == 0x06:
            start, end, _, _ = _CHUNK.unpack_from(data, offset + 9)
            (n,) = struct.unpack_from("<I", data, offset + 9 + _CHUNK.size)
            records = offset + 9 + _CHUNK.size + 4 + n + 8
            out.append((offset, 9 + length, start, end, records))
        if opcode == 0x0F:  # DataEnd: the summary follows
            break
        offset += 9 + length
    return out


def _messages(path: Path) -> list[tuple[int, str]]:
    return [(t, json.dumps(m, sort_keys=True)) for _, t, m in read_messages(path, salvage=True)]


def _damaged(good: Path, dst: Path, at: int, mask: int = 0x01) -> Path:
    data = bytearray(good.read_bytes())
    data[at] ^= mask
    dst.write_bytes(bytes(data))
    return dst


def test_the_fixture_has_many_zstd_chunks(good: Path) -> None:
    assert len(_chunks(good.read_bytes())) >= 8
    assert file_info(good)["corrupt"] is False


def test_a_flipped_byte_in_a_chunk_is_reported_and_the_rest_salvaged(
    good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    offset, length, start, end, records = _chunks(good.read_bytes())[3]
    bad = _damaged(good, tmp_path / "bad.mcap", records + 40, 0xFF)
    original = _messages(good)
    lost = [m for m in original if start <= m[0] <= end]
    assert lost

    with pytest.raises(CorruptRecordingError, match=f"damaged at byte {offset}"):
        list(read_messages(bad))
    assert _messages(bad) == [m for m in original if m not in lost]

    assert main(["inspect", str(bad), "--json"]) == 1
    report = json.loads(capsys.readouterr().out)
    assert report["corrupt"] is True and report["messages"] == len(original) - len(lost)
    (damage,) = report["damage"]
    assert (damage["offset"], damage["length"]) == (offset, length)
    assert (damage["start_ns"], damage["end_ns"]) == (start, end)
    assert main(["inspect", str(bad)]) == 1
    assert f"DAMAGED    damaged at byte {offset}" in capsys.readouterr().out

    out = tmp_path / "out.mcap"
    assert main(["recover", str(bad), "-o", str(out)]) == 1
    assert f"damaged at byte {offset}" in capsys.readouterr().err
    with open(out, "rb") as f:  # the output is clean, and without the damaged chunk
        reader = make_reader(f)
        times = [m.log_time for _, _, m in reader.iter_messages()]
        recovery = {r.name: r.metadata for r in reader.iter_metadata()}["recovery"]
    assert times == [t for t, _ in original if not start <= t <= end]
    assert json.loads(recovery["source_damage"])[0]["offset"] == offset

    rec = load_recording(bad, [topics.FT])  # the analysis reader (summarize, export)
    assert len(rec.messages(topics.FT)) == N - len(lost)
    assert [d.offset for d in rec.damage] == [offset]
    assert rec.error is not None and f"damaged at byte {offset}" in rec.error


def test_forty_random_bit_flips_are_all_caught_and_never_change_a_value(
    good: Path, tmp_path: Path
) -> None:
    data = good.read_bytes()
    chunks = _chunks(data)
    original = set(_messages(good))
    rng = random.Random(14)
    for k in range(40):
        offset, length, *_, records = chunks[rng.randrange(len(chunks))]
        at = rng.randrange(records, offset + length)
        bad = _damaged(good, tmp_path / f"flip{k}.mcap", at, 1 << rng.randrange(8))
        info = file_info(bad)
        assert info["corrupt"], f"flip at byte {at} not detected"
        salvaged = _messages(bad)
        assert set(salvaged) <= original, f"flip at byte {at} changed a value"
        assert len(salvaged) < len(original)
        rec = load_recording(bad, [topics.FT])
        assert rec.damage and {(t, json.dumps(m, sort_keys=True))
                               for t, m in rec.messages(topics.FT)} <= original  # fmt: skip


def test_a_broken_chunk_length_is_skipped_to_the_next_chunk(good: Path, tmp_path: Path) -> None:
    chunks = _chunks(good.read_bytes())
    offset, _, start, _, _ = chunks[2]
    bad = _damaged(good, tmp_path / "len.mcap", offset + 1 + 6, 0x10)  # a high length byte
    info = file_info(bad)
    (damage,) = info["damage"]
    assert damage["offset"] == offset and "framing" in damage["reason"]
    assert damage["length"] == chunks[3][0] - offset
    assert info["torn"] is False
    assert info["messages"] > N // 2
    assert damage["start_ns"] is not None and damage["start_ns"] <= start
    rec = load_recording(bad, [topics.FT])  # the analysis reader resyncs the same way
    assert [(d.offset, d.length) for d in rec.damage] == [(offset, damage["length"])]
    assert len(rec.messages(topics.FT)) == info["messages"] - 1  # all but /recorder


def test_a_damaged_metadata_record_is_located_by_its_own_crc(tmp_path: Path) -> None:
    clock = SimClock()
    path = tmp_path / "m.mcap"
    with McapRecorder(path, to_ns=clock.to_ns, metadata={"trial": {"index": "1"}}) as rec:
        rec.write(topics.FT, 0.0, {"fx": 0.0, "fy": 0.0, "fz": 0.0, "tx": 0.0, "ty": 0.0,
                                   "tz": 0.0})  # fmt: skip
    data = path.read_bytes()
    at = data.index(b'"index"') if b'"index"' in data else data.index(b"index")
    bad = _damaged(path, tmp_path / "bad.mcap", at + 1, 0x02)
    info = file_info(bad)
    (damage,) = info["damage"]
    assert damage["reason"].startswith("metadata record 'trial': CRC mismatch")
    assert "trial" not in info["metadata"] and "recorder" in info["metadata"]


def test_a_session_with_a_damaged_file_fails_inspect_summarize_and_export(
    good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = SessionStore.create(
        tmp_path / "data", study_id="demo", participant_id="P01", manifest={"seed": 1},
        protocol_text="study: demo\n", rig_text="robot: sim\n",
    )  # fmt: skip
    store.journal.append("session_start", seed=1)
    store.journal.append("trial_start", index=1, attempt=1)
    offset, _, _, _, records = _chunks(good.read_bytes())[1]
    _damaged(good, store.attempt_path(1, 1), records + 10, 0x04)
    store.journal.append("trial_end", index=1, attempt=1, outcome="success",
                         stop_reason="completed", file=store.attempt_path(1, 1).name)  # fmt: skip
    store.close()
    assert main(["inspect", str(store.dir)]) == 1
    assert "DAMAGED" in capsys.readouterr().out
    assert main(["summarize", str(tmp_path / "data"), "--json"]) == 1
    assert f"damaged at byte {offset}" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "data"), "--out", str(tmp_path / "x")]) == 1
    assert f"damaged at byte {offset}" in capsys.readouterr().err


def test_stock_readers_on_a_torn_file(good: Path, tmp_path: Path) -> None:
    """What docs/recording.md says about the stock Python readers and a torn file: cut
    at 1/3 the stream reader raises ``struct.error`` (not an McapError), at 2/3
    ``EndOfFile``; either way it yielded what a stream read recovers."""
    from mcap.exceptions import EndOfFile, McapError
    from mcap.stream_reader import StreamReader

    data = good.read_bytes()
    torn = tmp_path / "torn.mcap"
    raised = []
    for third in (1, 2):
        torn.write_bytes(data[: len(data) * third // 3])
        with open(torn, "rb") as f, pytest.raises(McapError):
            list(make_reader(f).iter_messages())
        seen = 0
        with open(torn, "rb") as f, pytest.raises((McapError, struct.error)) as exc:
            for record in StreamReader(f).records:
                seen += type(record).__name__ == "Message"
        raised.append(exc.type)
        assert seen == len(list(read_messages(torn))) > 0  # what a stream read recovers
    assert raised == [struct.error, EndOfFile]
    assert not issubclass(struct.error, McapError)  # `except McapError` misses it


def test_a_damaged_attachment_fails_its_crc_and_is_not_recovered(tmp_path: Path) -> None:
    clock = SimClock()
    path = tmp_path / "a.mcap"
    text = b"format: trialrunner.protocol/1\nstudy: {id: demo}\n"
    with McapRecorder(path, to_ns=clock.to_ns, metadata={},
                      attachments=[("protocol.yaml", "application/yaml", text)]):  # fmt: skip
        pass
    data = path.read_bytes()
    bad = _damaged(path, tmp_path / "bad.mcap", data.index(b"study") + 2, 0x20)
    (damage,) = file_info(bad)["damage"]
    assert "attachment CRC mismatch" in damage["reason"]
    assert file_info(bad)["attachments"] == []
    assert main(["recover", str(bad), "-o", str(tmp_path / "out.mcap")]) == 1
    with open(tmp_path / "out.mcap", "rb") as f:
        assert list(make_reader(f).iter_attachments()) == []


def test_a_flipped_chunk_opcode_is_damage_in_both_readers(good: Path, tmp_path: Path) -> None:
    offset, length, *_ = _chunks(good.read_bytes())[4]
    bad = _damaged(good, tmp_path / "op.mcap", offset, 0x40)  # 0x06 → 0x46: unknown
    damage = file_info(bad)["damage"]
    assert [d["offset"] for d in damage] == [offset]
    assert damage[0]["length"] >= length  # up to the next chunk whose framing adds up
    rec = load_recording(bad, [topics.FT])
    assert [(d.offset, d.length) for d in rec.damage] == [(offset, damage[0]["length"])]
