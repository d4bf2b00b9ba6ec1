"""A session whose disk fills: the trial faults, the robot halts, the session stops
resumably with a clear message (exit 1), and what was written stays readable."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.recording.journal import read_journal, replay
from trialrunner.recording.reader import EmptyRecordingError, file_info

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"
SIM_RIG = REPO / "rigs/sim.yaml"


def test_a_full_disk_stops_the_session_cleanly(
    tiny_fs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["dry-run", str(REPO / "protocols/smoke.yaml"), "--participants", "1",
                 "--out", str(tiny_fs), "--json"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert "cannot be recorded" in err and "trialrunner resume" in err
    assert "Traceback" not in err
    session = next(tiny_fs.glob("smoke/SIM01/session-*"))
    state = replay(read_journal(session / "journal.jsonl"))
    ends = [a for attempts in state.attempts.values() for a in attempts]
    assert ends and ends[-1].outcome == "fault" and ends[-1].stop_reason == "recorder_error"
    assert not state.ended
    files = sorted(f for f in session.glob("trial-*.mcap") if f.stat().st_size)
    assert files  # the trial that filled the disk kept its (partial) recording …
    assert sum(file_info(f)["messages"] for f in files) > 100  # … and it reads
    for empty in (f for f in session.glob("trial-*.mcap") if not f.stat().st_size):
        with pytest.raises(EmptyRecordingError):  # a retry that could not write a byte
            file_info(empty)
    assert (session / "session.json").is_file() and (session / "protocol.yaml").is_file()


def test_a_disk_full_before_the_session_starts_is_one_line(
    tiny_fs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A full disk still lets a file be created, but not a byte written: the output
    check writes one, so the path is refused as unusable (exit 2, as documented for
    --out), before anything starts; nothing is created (issue 27)."""
    fd = os.open(tiny_fs / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b"x" * 4096):
            pass
    except OSError:  # ENOSPC: the disk is full
        pass
    finally:
        os.close(fd)
    code = main(["dry-run", str(REPO / "protocols/smoke.yaml"), "--participants", "1",
                 "--out", str(tiny_fs / "runs"), "--json", "--workers", "1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "Traceback" not in err
    assert f"{tiny_fs / 'runs'}: --out: it cannot be written in {tiny_fs}: the disk is full" in err
    assert sorted(p.name for p in tiny_fs.iterdir()) == ["filler"]  # nothing created


def test_a_full_disk_is_an_unusable_output_path_for_run(
    tiny_fs: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fd = os.open(tiny_fs / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        while os.write(fd, b"x" * 4096):
            pass
    except OSError:  # ENOSPC: the disk is full
        pass
    finally:
        os.close(fd)
    argv = ["run", str(SMOKE), "--rig", str(SIM_RIG), "--participant", "P01",
            "--out", str(tiny_fs / "runs")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "the disk is full" in err and "Traceback" not in err
    assert sorted(p.name for p in tiny_fs.iterdir()) == ["filler"]
