"""Crash safety and write faults on real processes and real (tiny) filesystems."""

from __future__ import annotations

import errno
import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.recording import topics
from trialrunner.recording.base import RecorderError
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.reader import file_info, read_messages, recover
from trialrunner.recording.store import SessionStore, SessionStoreError

KILL_TARGET = Path(__file__).with_name("kill_target.py")
ANCHOR_NS = 1_700_000_000_000_000_000
FLUSH_S = 1.0
SLACK_S = 0.3  # scheduling on a loaded 2-core machine, beyond the flush interval


def _kill_mid_recording(path: Path, run_s: float) -> float:
    """Start a real recording process, SIGKILL it after ``run_s``; return the last
    session time it reported handing to the recorder."""
    proc = subprocess.Popen(
        [sys.executable, str(KILL_TARGET), str(path), str(FLUSH_S)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None
    try:
        assert proc.stdout.readline().strip() == "ready"
        start = time.monotonic()
        last = 0.0
        while time.monotonic() - start < run_s:
            line = proc.stdout.readline()
            assert line, "recording process died on its own"
            last = float(line)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    return last


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_sigkill_mid_recording_loses_at_most_the_last_flush_interval(
    tmp_path: Path, seed: int
) -> None:
    path = tmp_path / "trial-001-a1.mcap"
    reported = _kill_mid_recording(path, random.Random(seed).uniform(1.2, 2.8))

    with open(path, "rb") as f, pytest.raises(Exception):  # noqa: B017 - any reader error
        make_reader(f).get_summary()  # the stock seeking reader needs the footer

    info = file_info(path)
    assert info["torn"]
    assert info["metadata"]["trial"] == {"spec": "{}"}
    assert info["attachments"][0]["name"] == "protocol.yaml"
    messages = list(read_messages(path))
    last_s = (max(ns for _, ns, _ in messages) - ANCHOR_NS) / 1e9
    assert reported - last_s <= FLUSH_S + SLACK_S, (reported, last_s)
    # Nothing before the torn end is missing: /ft samples carry a running counter.
    fz = [m["fz"] for topic, _, m in messages if topic == topics.FT]
    assert fz == [pytest.approx(i * 1e-3) for i in range(len(fz))]

    clean = tmp_path / "recovered.mcap"
    result = recover(path, clean)
    assert result["torn"] and result["messages"] == len(messages)
    with open(clean, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        again = [
            (c.topic, m.log_time, json.loads(m.data))
            for _, c, m in reader.iter_messages(log_time_order=False)
        ]
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert [a.data for a in reader.iter_attachments()] == [b"study: crash\n"]
    assert again == messages
    assert metadata["trial"] == {"spec": "{}"}
    assert metadata["recovery"]["source_torn"] == "true"


def _ft(i: int) -> dict[str, float]:
    return {"fx": 0.0, "fy": 0.0, "fz": float(i), "tx": 0.0, "ty": 0.0, "tz": 0.0}


def _noise(i: int) -> dict[str, str]:
    # Incompressible content, so a 256 KiB filesystem fills after a few hundred messages.
    return {"noise": os.urandom(200).hex(), "i": str(i)}


@pytest.mark.parametrize("writer_thread", [True, False], ids=["writer-thread", "caller-writes"])
def test_disk_full_raises_recorder_error_and_leaves_earlier_files_intact(
    tiny_fs: Path, writer_thread: bool
) -> None:
    earlier = tiny_fs / "trial-001-a1.mcap"
    with McapRecorder(earlier, to_ns=lambda t: round(t * 1e9), metadata={}) as rec:
        for i in range(50):
            rec.write(topics.FT, i / 100, _ft(i))
    earlier_bytes = earlier.read_bytes()

    rec = McapRecorder(
        tiny_fs / "trial-002-a1.mcap",
        to_ns=lambda t: round(t * 1e9),
        metadata={},
        flush_interval_s=0.01,
        writer_thread=writer_thread,
    )
    with pytest.raises(RecorderError, match="No space left") as raised:
        for i in range(100_000):
            rec.write("/sim/noise", i / 1000, _noise(i))
            if i % 100 == 99:
                rec.flush()
    assert isinstance(raised.value, RecorderError)
    assert rec.failed
    with pytest.raises(RecorderError, match="No space left"):
        rec.close()
    rec.close()  # idempotent even after a failure
    assert rec.stats.dropped > 0

    assert earlier.read_bytes() == earlier_bytes
    with open(earlier, "rb") as f:
        reader = make_reader(f)
        fz = [json.loads(m.data)["fz"] for _, _, m in reader.iter_messages(topics=[topics.FT])]
    assert fz == [float(i) for i in range(50)]
    # What reached the disk before it filled is still readable.
    partial = file_info(tiny_fs / "trial-002-a1.mcap")
    assert partial["torn"]


def test_a_full_disk_at_open_fails_the_constructor(tiny_fs: Path) -> None:
    filler = tiny_fs / "filler"
    with open(filler, "wb", buffering=0) as f:
        try:
            while True:
                f.write(os.urandom(4096))
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
    with pytest.raises(RecorderError, match="cannot start recording"):
        McapRecorder(tiny_fs / "trial-001-a1.mcap", to_ns=round, metadata={"a": {"b": "c"}})


def test_an_unwritable_folder_raises_at_once(readonly_fs: Path) -> None:
    with pytest.raises(RecorderError, match="Read-only file system"):
        McapRecorder(readonly_fs / "trial-001-a1.mcap", to_ns=round, metadata={})
    with pytest.raises(SessionStoreError, match="Read-only file system"):
        SessionStore.create(
            readonly_fs,
            study_id="demo",
            participant_id="P01",
            manifest={},
            protocol_text="",
            rig_text="",
        )
