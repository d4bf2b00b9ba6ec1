"""The session store: layout, numbering, atomic manifest, recorders, state."""

from __future__ import annotations

import contextlib
import json
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.clock import SimClock, WallClock
from trialrunner.recording import store as store_module
from trialrunner.recording import topics
from trialrunner.recording.mcap_recorder import ZSTD_LEVEL
from trialrunner.recording.store import SessionStore, SessionStoreError, attempt_files

PROTOCOL = "study:\n  id: erickson2018-dressing\n"
RIG = "robot:\n  driver: sim\n"


def _create(out: Path, participant: str = "P07") -> SessionStore:
    return SessionStore.create(
        out,
        study_id="erickson2018-dressing",
        participant_id=participant,
        manifest={"seed": 42, "protocol_sha256": "ab" * 32},
        protocol_text=PROTOCOL,
        rig_text=RIG,
    )


def test_layout_numbering_and_no_dates_or_names_in_paths(tmp_path: Path) -> None:
    with _create(tmp_path) as first, _create(tmp_path) as second, _create(tmp_path, "P08") as other:
        assert first.dir == tmp_path / "erickson2018-dressing" / "P07" / "session-01"
        assert second.dir.name == "session-02"
        assert other.dir == tmp_path / "erickson2018-dressing" / "P08" / "session-01"
        assert sorted(p.name for p in first.dir.iterdir()) == [
            "journal.jsonl",
            "protocol.yaml",
            "rig.yaml",
            "session.json",
            "session.lock",  # the OS lock of the process running the session
        ]
        assert (first.dir / "protocol.yaml").read_text() == PROTOCOL
        assert (first.dir / "rig.yaml").read_text() == RIG
        assert first.attempt_path(3, 2) == first.dir / "trial-003-a2.mcap"
        manifest = json.loads((first.dir / "session.json").read_text())
        assert manifest == {
            "seed": 42,
            "protocol_sha256": "ab" * 32,
            "study_id": "erickson2018-dressing",
            "participant_id": "P07",
            "session": "session-01",
        }
    for path in tmp_path.rglob("*"):
        assert not re.search(r"\d{4}-\d{2}-\d{2}|\d{8}", path.name), path


@pytest.mark.parametrize("bad", ["../P07", "P 07", "", ".", "P07/x", "Jane Doe"])
def test_ids_that_cannot_name_a_folder_are_refused(tmp_path: Path, bad: str) -> None:
    with pytest.raises(ValueError, match="cannot name a folder"):
        _create(tmp_path, bad)
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_manifest_updates_are_atomic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    with _create(tmp_path) as store:
        store.update_manifest(status="running")
        assert json.loads((store.dir / "session.json").read_text())["status"] == "running"

        def crash(src: object, dst: object) -> None:
            raise OSError("power cut before rename")

        monkeypatch.setattr(store_module.os, "replace", crash)
        with pytest.raises(OSError, match="power cut"):
            store.update_manifest(status="ended")
        monkeypatch.undo()
        on_disk = json.loads((store.dir / "session.json").read_text())
        assert on_disk["status"] == "running"  # the old manifest, whole
        assert store.manifest["status"] == "running"
        store.update_manifest(status="ended")
        assert json.loads((store.dir / "session.json").read_text())["status"] == "ended"
        assert not (store.dir / ".session.json.tmp").exists()


def test_open_recorder_writes_the_session_files_and_session_clock_times(tmp_path: Path) -> None:
    clock = SimClock(wall_anchor_ns=1_700_000_000_000_000_000)
    with _create(tmp_path) as store:
        clock.sleep_until(12.5)
        metadata = {"trial": {"spec": json.dumps({"index": 1})}}
        with store.open_recorder(1, 1, clock, metadata) as rec:
            rec.write(
                topics.FT, clock.now(), {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0}
            )
        assert attempt_files(store.dir) == [store.dir / "trial-001-a1.mcap"]
        with open(store.attempt_path(1, 1), "rb") as f:
            reader = make_reader(f)
            attachments = {a.name: a.data for a in reader.iter_attachments()}
            metadata_read = {m.name: m.metadata for m in reader.iter_metadata()}
            (_, _, message), *_ = reader.iter_messages(topics=[topics.FT])
    assert attachments == {"protocol.yaml": PROTOCOL.encode(), "rig.yaml": RIG.encode()}
    assert metadata_read["trial"] == metadata["trial"]
    assert message.log_time == 1_700_000_000_000_000_000 + 12_500_000_000


def test_recorders_back_pressure_only_in_simulated_time(tmp_path: Path) -> None:
    with _create(tmp_path) as store:
        sim = store.open_recorder(1, 1, SimClock(), {})
        live = store.open_recorder(2, 1, WallClock(), {})
        sim.close()
        live.close()
    assert sim._max_wait > 0
    assert live._max_wait == 0


def test_the_zstd_level_is_the_recorders_and_is_recorded(tmp_path: Path) -> None:
    with _create(tmp_path) as store:
        store.open_recorder(1, 1, SimClock(), {}).close()
        store.open_recorder(2, 1, WallClock(), {}).close()
        store.open_recorder(3, 1, WallClock(), {}, compression_level=9).close()
        levels = []
        for index in (1, 2, 3):
            with open(store.attempt_path(index, 1), "rb") as f:
                meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
            levels.append(meta["recorder"]["compression_level"])
    assert levels == [str(ZSTD_LEVEL), str(ZSTD_LEVEL), "9"] == ["1", "1", "9"]


def test_reopen_and_state_come_from_the_journal(tmp_path: Path) -> None:
    with _create(tmp_path) as store:
        store.journal.append("session_start", seed=42)
        store.journal.append("trial_start", index=1, attempt=1, file="trial-001-a1.mcap")
        session_dir = store.dir
    with SessionStore.open(session_dir) as reopened:
        assert reopened.manifest["participant_id"] == "P07"
        assert reopened.protocol_text == PROTOCOL
        state = reopened.state()
        assert state.started and state.in_progress is not None
        assert state.in_progress.index == 1
        reopened.journal.append(
            "trial_end", index=1, attempt=1, outcome="interrupted", stop_reason="interrupted"
        )
        assert reopened.state().in_progress is None


def test_attempt_files_are_ordered_numerically_and_ignore_other_files(tmp_path: Path) -> None:
    for name in ["trial-010-a1.mcap", "trial-002-a10.mcap", "trial-002-a2.mcap", "x.mcap"]:
        (tmp_path / name).write_bytes(b"")
    (tmp_path / "trial-002-a2.recovered.mcap").write_bytes(b"")
    assert [p.name for p in attempt_files(tmp_path)] == [
        "trial-002-a2.mcap",
        "trial-002-a10.mcap",
        "trial-010-a1.mcap",
    ]


def test_a_session_that_cannot_be_created_leaves_nothing_behind(tiny_fs: Path) -> None:
    (tiny_fs / "demo" / "P00").mkdir(parents=True)  # the study has another participant
    with open(tiny_fs / "filler", "wb", buffering=0) as f, contextlib.suppress(OSError):
        while True:
            f.write(b"\0" * 4096)
    for participant in ("P01", "P02"):
        with pytest.raises(SessionStoreError, match="No space left"):
            SessionStore.create(
                tiny_fs / "runs",
                study_id="demo",
                participant_id=participant,
                manifest={},
                protocol_text="x" * 10_000,
                rig_text="",
            )
        # no session folder, nor the participant, study and output folders made for it
        assert not (tiny_fs / "runs").exists()
    with pytest.raises(SessionStoreError, match="No space left"):
        SessionStore.create(tiny_fs, study_id="demo", participant_id="P01", manifest={},
                            protocol_text="x" * 10_000, rig_text="")  # fmt: skip
    assert [p.name for p in (tiny_fs / "demo").iterdir()] == ["P00"]  # what was there stays
