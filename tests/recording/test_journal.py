"""The journal: durable appends, torn last lines, and replay into session state."""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

import pytest

from trialrunner.recording import journal as journal_module
from trialrunner.recording.journal import (
    Attempt,
    InProgress,
    Journal,
    JournalError,
    read_journal,
    replay,
)


def test_every_append_is_fsynced_and_on_disk_when_it_returns(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    synced: list[int] = []
    real_fsync = os.fsync
    caller = threading.get_ident()

    def counting_fsync(fd: int) -> None:
        # this thread's only: os.fsync is the process's, and a thread another test left
        # behind in this worker (a recorder's writer) may fsync its own file meanwhile
        if threading.get_ident() == caller:
            synced.append(fd)
        real_fsync(fd)

    monkeypatch.setattr(journal_module.os, "fsync", counting_fsync)
    path = tmp_path / "journal.jsonl"
    with Journal(path) as journal:
        assert len(synced) == 1  # the folder, so the new file's name is durable too
        assert journal._file is not None
        own = journal._file.fileno()
        journal.append("session_start", time_ns=1, seed=42)
        assert synced[1:] == [own]
        assert read_journal(path) == [{"event": "session_start", "time_ns": 1, "seed": 42}]
        entry = journal.append("note", text="participant asked for a break")
        assert synced[1:] == [own, own]
        assert isinstance(entry["time_ns"], int) and entry["time_ns"] > 1
    lines = path.read_text().splitlines()
    assert [json.loads(line)["event"] for line in lines] == ["session_start", "note"]


def test_unknown_events_and_closed_journals_are_refused(tmp_path: Path) -> None:
    journal = Journal(tmp_path / "journal.jsonl")
    with pytest.raises(ValueError, match="unknown journal event"):
        journal.append("trial_begin", index=1)
    journal.close()
    journal.close()
    with pytest.raises(JournalError, match="closed"):
        journal.append("note", text="x")


def test_a_torn_last_line_is_skipped_then_cut_before_the_next_append(tmp_path: Path) -> None:
    path = tmp_path / "journal.jsonl"
    with Journal(path) as journal:
        journal.append("session_start", time_ns=1)
        journal.append("trial_start", time_ns=2, index=1, attempt=1, file="trial-001-a1.mcap")
    with open(path, "ab") as f:
        f.write(b'{"event":"trial_end","time_ns":3,"ind')  # power cut mid-append
    assert [e["event"] for e in read_journal(path)] == ["session_start", "trial_start"]

    with Journal(path) as journal:
        journal.append("resume", time_ns=4)
    assert [e["event"] for e in read_journal(path)] == ["session_start", "trial_start", "resume"]
    assert path.read_bytes().endswith(b"\n")


def test_a_corrupt_line_in_the_middle_names_its_line(tmp_path: Path) -> None:
    path = tmp_path / "journal.jsonl"
    path.write_text(
        '{"event":"session_start","time_ns":1}\nnot json\n{"event":"note","time_ns":2}\n'
    )
    with pytest.raises(JournalError, match=r"journal.jsonl:2: not a JSON line") as raised:
        read_journal(path)
    assert raised.value.line == 2
    path.write_text('{"event":"session_start"}\n')
    with pytest.raises(JournalError, match="needs 'event' and 'time_ns'"):
        read_journal(path)


def _end(index: int, attempt: int, outcome: str, reason: str) -> dict[str, object]:
    return {
        "event": "trial_end",
        "time_ns": 0,
        "index": index,
        "attempt": attempt,
        "outcome": outcome,
        "stop_reason": reason,
        "file": f"trial-{index:03d}-a{attempt}.mcap",
    }


def _start(index: int, attempt: int) -> dict[str, object]:
    return {
        "event": "trial_start",
        "time_ns": 0,
        "index": index,
        "attempt": attempt,
        "file": f"trial-{index:03d}-a{attempt}.mcap",
    }


def test_replay_folds_attempts_the_interrupted_one_and_the_end() -> None:
    entries = [
        {"event": "session_start", "time_ns": 0, "seed": 7},
        _start(1, 1),
        _end(1, 1, "success", "completed"),
        _start(2, 1),
        _end(2, 1, "fault", "force_limit"),
        _start(2, 2),  # crash here
    ]
    state = replay(entries)
    assert state.started and not state.ended
    assert state.attempts == {
        1: [Attempt(1, "success", "completed", "trial-001-a1.mcap")],
        2: [Attempt(1, "fault", "force_limit", "trial-002-a1.mcap")],
    }
    assert state.in_progress == InProgress(2, 2, "trial-002-a2.mcap")
    assert state.next_attempt(2) == 3
    assert state.next_attempt(3) == 1

    resumed = [
        *entries,
        {"event": "resume", "time_ns": 0},
        _end(2, 2, "interrupted", "interrupted"),
        _start(2, 3),
        _end(2, 3, "success", "completed"),
        {"event": "deviation", "time_ns": 0, "text": "trial 3 skipped: garment torn"},
        {"event": "session_end", "time_ns": 0},
    ]
    state = replay(resumed)
    assert state.in_progress is None and state.ended and state.resumes == 1
    assert [a.outcome for a in state.attempts[2]] == ["fault", "interrupted", "success"]
    assert state.finished_indices() == {1, 2}
    assert state.deviations[0]["text"].startswith("trial 3 skipped")


def test_non_finite_numbers_are_journaled_as_null(tmp_path: Path) -> None:
    path = tmp_path / "journal.jsonl"
    with Journal(path) as journal:
        journal.append("note", time_ns=1, text="x", peak_force_n=float("nan"))
    assert read_journal(path) == [
        {"event": "note", "time_ns": 1, "text": "x", "peak_force_n": None}
    ]


def test_entries_are_checked_but_what_the_console_writes_passes(tmp_path: Path) -> None:
    """A note between trials has index and attempt null; a trial entry needs numbers,
    and its file must be its own (issue 27)."""
    path = tmp_path / "journal.jsonl"
    good = [
        {"event": "session_start", "time_ns": 1},
        {"event": "note", "time_ns": 2, "text": "x", "index": None, "attempt": None},
        {"event": "measure", "time_ns": 3, "index": 2, "attempt": 0},
        {"event": "resume", "time_ns": 4, "interrupted": [3, 1]},
        {"event": "trial_skipped", "time_ns": 5, "index": 4},
        {"event": "deviation", "time_ns": 6, "kind": "amendment", "index": 1, "attempt": 1,
         "amended": "success"},
    ]  # fmt: skip
    path.write_text("".join(json.dumps(e) + "\n" for e in good))
    assert read_journal(path) == good
    for bad, why in [
        ({"event": "note", "time_ns": 1, "index": "2"}, "'index' must be a whole number or null"),
        ({"event": "trial_start", "time_ns": 1, "index": 1, "attempt": True}, "'attempt' must be"),
        ({"event": "trial_end", "time_ns": 1, "index": 1, "attempt": 2,
          "file": "trial-001-a1.mcap"}, "names the file 'trial-001-a1.mcap'"),
        ({"event": "resume", "time_ns": 1, "interrupted": [1]}, "'interrupted' must be null"),
        ({"event": "trial_begin", "time_ns": 1}, "unknown event 'trial_begin'"),
        ({"event": "note", "time_ns": -1}, "time_ns must be a whole number of ns ≥ 0"),
        ({"event": "deviation", "time_ns": 1, "kind": "amendment", "index": 1},
         "an amendment has no 'attempt', 'amended'"),
    ]:  # fmt: skip
        path.write_text(json.dumps(good[0]) + "\n" + json.dumps(bad) + "\n")
        with pytest.raises(JournalError, match=r"journal.jsonl:2: ") as raised:
            read_journal(path)
        assert why in raised.value.detail and "nothing was changed" in raised.value.detail
