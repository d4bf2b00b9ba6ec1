"""Damage is located per record (metadata, attachment, chunk, message index, summary),
all of it, and nothing damaged is ever passed on, summarized as clean or rewritten
under fresh CRCs (issue 27)."""

from __future__ import annotations

import json
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from trialrunner.analysis.read import load_recording
from trialrunner.cli import main
from trialrunner.clock import SimClock
from trialrunner.recording import topics
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.reader import (
    EmptyRecordingError,
    ReaderError,
    file_info,
    read_messages,
)
from trialrunner.recording.store import SessionStore

_RECORD = struct.Struct("<BQ")
N = 2000
SPEC = {"index": 1, "start_height_cm": 15, "method": "capacitive"}
META = {
    "participant": {"id": "SIM02", "number": "2"},
    "trial": {"spec": json.dumps(SPEC, sort_keys=True), "attempt": "1"},
}


def _write(path: Path) -> None:
    clock = SimClock()
    attachments = [("rig.yaml", "application/yaml", b"id: sim\nrobot: simulated\n")]
    with McapRecorder(path, to_ns=clock.to_ns, metadata=META, attachments=attachments,
                      chunk_size=8 * 1024, wall_clock_chunks=False) as rec:  # fmt: skip
        for i in range(N):
            clock.sleep_until(clock.now() + 0.001)
            rec.write(topics.FT, clock.now(), {"fx": 0.001 * i, "fy": -0.5, "fz": 1.0 + i % 7,
                                               "tx": 0.0, "ty": 0.1, "tz": float(i)})  # fmt: skip


@pytest.fixture(scope="module")
def good(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("per-record") / "good.mcap"
    _write(path)
    return path


def _records(data: bytes, start: int = 8) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of the top-level records from ``start`` to the footer."""
    out, offset = [], start
    while offset + 9 <= len(data) - 8:
        opcode, length = _RECORD.unpack_from(data, offset)
        out.append((offset, opcode, length))
        offset += 9 + length
    return out


def _flip(src: Path, dst: Path, *edits: tuple[int, int]) -> Path:
    data = bytearray(src.read_bytes())
    for at, mask in edits:
        data[at] ^= mask
    dst.write_bytes(bytes(data))
    return dst


def _replace(src: Path, dst: Path, old: bytes, new: bytes) -> Path:
    data = src.read_bytes()
    assert data.count(old) == 1
    dst.write_bytes(data.replace(old, new))
    return dst


def _session_with(tmp_path: Path, recording: Path) -> Path:
    store = SessionStore.create(
        tmp_path / "data", study_id="demo", participant_id="P01", manifest={"seed": 1},
        protocol_text="study: demo\n", rig_text="robot: sim\n",
    )  # fmt: skip
    store.journal.append("session_start", seed=1)
    store.journal.append("trial_start", index=1, attempt=1, file="trial-001-a1.mcap")
    store.attempt_path(1, 1).write_bytes(recording.read_bytes())
    store.journal.append("trial_end", index=1, attempt=1, outcome="success",
                         stop_reason="completed", file="trial-001-a1.mcap")  # fmt: skip
    store.close()
    return tmp_path / "data"


def _out_metadata(path: Path) -> dict[str, dict[str, str]]:
    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


@pytest.mark.parametrize(
    ("old", "new", "record"),
    [(b"SIM02", b"SIM07", "participant"),
     (b'"start_height_cm": 15', b'"start_height_cm": 95', "trial")],
)  # fmt: skip
def test_a_changed_metadata_value_is_located_left_out_and_fails_every_command(
    good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], old: bytes, new: bytes,
    record: str,
) -> None:  # fmt: skip
    bad = _replace(good, tmp_path / "bad.mcap", old, new)
    info = file_info(bad)
    (damage,) = info["damage"]
    assert damage["reason"].startswith(f"metadata record {record!r}: CRC mismatch")
    assert record not in info["metadata"] and "recorder" in info["metadata"]
    assert info["messages"] == N + 1  # the chunks are intact
    assert main(["inspect", str(bad)]) == 1

    out = tmp_path / "out.mcap"
    assert main(["recover", str(bad), "-o", str(out)]) == 1
    assert f"metadata record {record!r}" in capsys.readouterr().err
    written = _out_metadata(out)
    assert record not in written  # never rewritten under fresh CRCs
    assert record in json.loads(written["recovery"]["source_damage"])[0]["reason"]
    assert file_info(out)["corrupt"] is False  # what it holds is clean, and says what is not

    rec = load_recording(bad, [topics.FT])  # the analysis reader
    assert record not in rec.metadata and rec.error is not None and record in rec.error

    data = _session_with(tmp_path, bad)
    assert main(["summarize", str(data), "--json"]) == 1
    assert f"metadata record {record!r}" in capsys.readouterr().err


def test_a_chunk_and_a_metadata_record_damaged_are_both_reported(
    good: Path, tmp_path: Path
) -> None:
    data = good.read_bytes()
    chunk = [o for o, op, _ in _records(data) if op == 0x06][3]
    participant = data.index(b"SIM02") + 4
    bad = _flip(good, tmp_path / "bad.mcap", (chunk + 200, 0x10), (participant, 0x01))
    reasons = [d["reason"] for d in file_info(bad)["damage"]]
    assert len(reasons) == 2
    assert reasons[0].startswith("chunk: ") and reasons[1].startswith(
        "metadata record 'participant'"
    )
    rec = load_recording(bad, [topics.FT])
    assert len(rec.damage) == 2 and "participant" not in rec.metadata


def test_message_index_damage_is_located_and_fails_summarize(
    good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = good.read_bytes()
    index = [o for o, op, _ in _records(data) if op == 0x07][2]
    bad = _flip(good, tmp_path / "bad.mcap", (index + 9 + 6 + 3, 0x01))  # a log time's byte
    (damage,) = file_info(bad)["damage"]
    assert damage["offset"] == index and damage["reason"].startswith("message index: ")
    assert file_info(bad)["messages"] == N + 1  # the figures come from the chunks
    rec = load_recording(bad, [topics.FT])
    assert [d.offset for d in rec.damage] == [index]
    assert main(["summarize", str(_session_with(tmp_path, bad)), "--json"]) == 1
    assert "message index" in capsys.readouterr().err


def _summary_edits(data: bytes) -> dict[str, int]:
    footer = len(data) - 8 - 9 - 20
    (start,) = struct.unpack_from("<Q", data, footer + 9)
    found = {op: o for o, op, _ in reversed(_records(data, start)) if o < footer}
    return {
        "statistics message_count": found[0x0B] + 9,
        "chunk index offset": found[0x08] + 9 + 16,
        "footer summary_start": footer + 9,
    }


@pytest.mark.parametrize("where", ["statistics message_count", "chunk index offset",
                                   "footer summary_start"])  # fmt: skip
def test_a_damaged_summary_is_reported_and_the_file_read_by_scanning(
    good: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str
) -> None:
    at = _summary_edits(good.read_bytes())[where]
    bad = _flip(good, tmp_path / "bad.mcap", (at, 0x01))
    info = file_info(bad)
    (damage,) = info["damage"]
    assert damage["reason"].startswith("summary section: ")
    assert "read by scanning" in damage["reason"]
    assert info["messages"] == N + 1 and not info["torn"]
    assert main(["inspect", str(bad)]) == 1
    shown = capsys.readouterr().out
    assert "summary section" in shown and "lost" not in shown  # no message was lost
    rec = load_recording(bad, [topics.FT])
    assert len(rec.messages(topics.FT)) == N and rec.error is not None
    assert main(["summarize", str(_session_with(tmp_path, bad)), "--json"]) == 1
    assert "summary section" in capsys.readouterr().err
    out = tmp_path / "out.mcap"
    assert main(["recover", str(bad), "-o", str(out)]) == 1  # a fresh summary, from the scan
    with open(out, "rb") as f:
        reader = make_reader(f)
        assert sum(1 for _ in reader.iter_messages()) == N + 1
        stats = reader.get_summary()
        assert stats is not None and stats.statistics is not None
        assert stats.statistics.message_count == N + 1


def test_a_file_without_per_record_crcs_leaves_every_unchecked_record_out(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Another writer's file: metadata has no CRC of its own, only the data section's."""
    path = tmp_path / "plain.mcap"
    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD, enable_data_crcs=True)
        writer.start(profile="", library="other")
        writer.add_metadata("participant", {"id": "SIM02"})
        writer.add_metadata("session", {"seed": "4"})
        channel = writer.register_channel("/x", "json", 0)
        writer.add_message(channel, 1, b"{}", 1)
        writer.finish()  # type: ignore[no-untyped-call]
    assert file_info(path)["corrupt"] is False
    bad = _replace(path, tmp_path / "bad.mcap", b"SIM02", b"SIM07")
    info = file_info(bad)
    assert info["metadata"] == {} and info["messages"] == 1
    assert [d["reason"].split(":")[0] for d in info["damage"]] == [
        "header", "metadata record 'participant'", "metadata record 'session'"
    ]  # fmt: skip
    out = tmp_path / "out.mcap"
    assert main(["recover", str(bad), "-o", str(out)]) == 1
    assert set(_out_metadata(out)) == {"recovery", "metadata_crc32"}
    assert "SIM07" not in out.read_bytes().decode("latin-1")


def test_an_empty_file_is_not_a_torn_recording(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    with pytest.raises(EmptyRecordingError):
        file_info(empty)
    with pytest.raises(EmptyRecordingError):
        list(read_messages(empty))
    assert main(["inspect", str(empty)]) == 2
    assert "empty (0 bytes)" in capsys.readouterr().err
    assert main(["recover", str(empty), "-o", str(tmp_path / "out.mcap")]) == 2
    assert "empty (0 bytes)" in capsys.readouterr().err
    assert not (tmp_path / "out.mcap").exists()


def test_a_huge_file_that_is_not_mcap_is_refused_from_its_magic(tmp_path: Path) -> None:
    """4 GiB (sparse) that is not an MCAP, read with 2 GiB of address space: refused at
    once, never read whole."""
    huge = tmp_path / "huge.mcap"
    with open(huge, "wb") as f:
        f.write(b"not an mcap file")
        f.truncate(4 << 30)
    code = (
        "import resource, sys\n"
        "resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
        "from trialrunner.cli import main\n"
        "from trialrunner.analysis.read import load_recording\n"
        "rec = load_recording(__import__('pathlib').Path(sys.argv[1]))\n"
        "assert rec.error == 'not an MCAP file (bad magic)', rec.error\n"
        "sys.exit(main(['inspect', sys.argv[1]]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code, str(huge)], capture_output=True,
                          text=True, timeout=60)  # fmt: skip
    assert done.returncode == 2, done.stderr
    assert "not an MCAP file" in done.stderr and "Traceback" not in done.stderr
    with pytest.raises(ReaderError, match="bad magic"):
        file_info(huge)


def test_recorder_stats_is_checked_against_the_recorder_message_and_the_header_alone_suspect(
    good: Path, tmp_path: Path
) -> None:
    """recorder_stats (written at close) repeats the /recorder message; a changed count
    there is located. Then only the header has no check of its own: a flip in it is
    located too, by elimination."""
    data = good.read_bytes()
    stats = data.index(b"recorder_stats")
    written = data.index(b"written", stats)
    value = data.index(str(N).encode(), written)
    bad = _flip(good, tmp_path / "stats.mcap", (value, 0x01))  # "2000" → "3000"
    (damage,) = file_info(bad)["damage"]
    assert damage["reason"].startswith("metadata record 'recorder_stats': does not match")
    assert "recorder_stats" not in file_info(bad)["metadata"]

    library = data.index(b"trialrunner/")
    bad = _flip(good, tmp_path / "header.mcap", (library + 2, 0x01))
    (damage,) = file_info(bad)["damage"]
    assert damage["offset"] == 8 and damage["reason"].startswith("header: the data section CRC")


def test_a_flip_anywhere_in_the_footer_or_summary_is_damage_not_a_tear(
    good: Path, tmp_path: Path
) -> None:
    """A finished file whose footer or closing magic was hit is complete: it is
    damaged, not torn, and every reader says so."""
    data = good.read_bytes()
    bad = tmp_path / "bad.mcap"
    for back in range(1, 160):
        flipped = bytearray(data)
        flipped[len(data) - back] ^= 0x04
        bad.write_bytes(bytes(flipped))
        info = file_info(bad)
        assert info["corrupt"] and not info["torn"], back
        assert load_recording(bad, [topics.FT]).error is not None, back
    flipped = bytearray(data)
    flipped[-3] ^= 0x01
    bad.write_bytes(bytes(flipped))
    (damage,) = file_info(bad)["damage"]
    assert damage["reason"].startswith("footer: the closing magic is damaged")
