"""``trialrunner inspect`` and ``trialrunner recover``, run in-process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.cli import main
from trialrunner.clock import SimClock
from trialrunner.recording import topics
from trialrunner.recording.store import SessionStore

WRENCH = {"fx": 0.0, "fy": 0.0, "fz": 1.0, "tx": 0.0, "ty": 0.0, "tz": 0.0}


def _session(tmp_path: Path) -> SessionStore:
    store = SessionStore.create(
        tmp_path,
        study_id="demo",
        participant_id="P01",
        manifest={"seed": 3},
        protocol_text="study: demo\n",
        rig_text="robot: sim\n",
    )
    clock = SimClock()
    store.journal.append("session_start", seed=3)
    for index in (1, 2):
        store.journal.append("trial_start", index=index, attempt=1)
        with store.open_recorder(index, 1, clock, {"trial": {"index": str(index)}}) as rec:
            for _ in range(101):
                clock.sleep_until(clock.now() + 0.01)
                rec.write(topics.FT, clock.now(), WRENCH)
        store.journal.append(
            "trial_end",
            index=index,
            attempt=1,
            outcome="success",
            stop_reason="completed",
            file=store.attempt_path(index, 1).name,
        )
    return store


def _torn_copy(src: Path, dst: Path) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: len(data) - 200])  # cut off the summary and footer
    return dst


def test_inspect_file_json_and_text(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with _session(tmp_path) as store:
        path = store.attempt_path(1, 1)
    assert main(["inspect", str(path), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["torn"] is False
    assert report["streams"][topics.FT]["count"] == 101
    assert report["streams"][topics.FT]["rate_hz"] == pytest.approx(100.0)
    assert report["duration_s"] == pytest.approx(1.0)
    assert report["metadata"]["trial"] == {"index": "1"}
    assert {a["name"] for a in report["attachments"]} == {"protocol.yaml", "rig.yaml"}

    assert main(["inspect", str(path)]) == 0
    text = capsys.readouterr().out
    assert "complete" in text and "/ft" in text and "100.0 Hz" in text


def test_inspect_reads_a_torn_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with _session(tmp_path) as store:
        torn = _torn_copy(store.attempt_path(1, 1), tmp_path / "torn.mcap")
    assert main(["inspect", str(torn), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["torn"] is True
    assert report["streams"][topics.FT]["count"] == 101
    assert main(["inspect", str(torn)]) == 0
    assert "TORN" in capsys.readouterr().out


def test_inspect_session_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with _session(tmp_path) as store:
        store.journal.append("trial_start", index=3, attempt=1)
        session_dir = store.dir
    assert main(["inspect", str(session_dir), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["manifest"]["participant_id"] == "P01"
    assert report["journal"]["in_progress"] == {"index": 3, "attempt": 1}
    assert report["journal"]["ended"] is False
    assert report["journal"]["trials"]["2"][0]["outcome"] == "success"
    assert [Path(f["path"]).name for f in report["files"]] == [
        "trial-001-a1.mcap",
        "trial-002-a1.mcap",
    ]
    assert main(["inspect", str(session_dir)]) == 0
    text = capsys.readouterr().out
    assert "interrupted: trial 3 attempt 1" in text
    line = next(x for x in text.splitlines() if "trial-002-a1.mcap" in x)
    assert "102 messages" in line and "success (completed)" in line  # + /recorder


def test_recover_writes_a_clean_file_and_never_overwrites(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with _session(tmp_path) as store:
        torn = _torn_copy(store.attempt_path(2, 1), tmp_path / "torn.mcap")
    assert main(["recover", str(torn)]) == 0
    out = tmp_path / "torn.recovered.mcap"
    assert "102 messages" in capsys.readouterr().out  # 101 + the /recorder counters
    with open(out, "rb") as f:
        reader = make_reader(f)
        assert len(list(reader.iter_messages(topics=[topics.FT]))) == 101
    before = out.read_bytes()
    assert main(["recover", str(torn)]) == 2
    assert "already exists" in capsys.readouterr().err
    assert out.read_bytes() == before
    assert main(["recover", str(torn), "-o", str(tmp_path / "other.mcap")]) == 0


@pytest.mark.parametrize("command", ["inspect", "recover"])
def test_bad_paths_exit_2_without_a_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    assert main([command, str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err
    assert "missing.mcap" in err and "Traceback" not in err
    bogus = tmp_path / "notes.mcap"
    bogus.write_text("not a recording")
    assert main([command, str(bogus)]) == 2
    assert "not an MCAP file" in capsys.readouterr().err
    assert not (tmp_path / "notes.recovered.mcap").exists()


def test_inspect_refuses_a_folder_that_is_not_a_session(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["inspect", str(tmp_path)]) == 2
    assert "not a session folder" in capsys.readouterr().err
