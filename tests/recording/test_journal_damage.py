"""A damaged, missing or contradicting journal is a located error, never a traceback,
a restart at trial 1 or a fault journaled for a recording that exists (issue 27)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"


@pytest.fixture(scope="module")
def crashed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A dry-run session killed during its last trial (trial 7 attempt 1 in progress)."""
    out = tmp_path_factory.mktemp("journal-damage")
    assert main(["dry-run", str(SMOKE), "--participants", "1", "--out", str(out), "--json"]) == 0
    session = next(out.glob("*/*/session-*"))
    lines = (session / "journal.jsonl").read_text().splitlines()
    assert [json.loads(line)["event"] for line in lines[-2:]] == ["trial_end", "session_end"]
    (session / "journal.jsonl").write_text("\n".join(lines[:-2]) + "\n")
    return session


@pytest.fixture
def session(crashed: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "data" / "smoke" / "SIM01" / "session-01"
    shutil.copytree(crashed, copy)
    return copy


def _snapshot(folder: Path) -> dict[str, bytes | None]:
    return {p.name: p.read_bytes() if p.is_file() else None for p in folder.iterdir()}


def _lines(session: Path) -> list[str]:
    return (session / "journal.jsonl").read_text().splitlines()


def _set_line(session: Path, number: int, raw: bytes) -> None:
    lines = (session / "journal.jsonl").read_bytes().split(b"\n")
    lines[number - 1] = raw
    (session / "journal.jsonl").write_bytes(b"\n".join(lines))


def _edit_line(session: Path, number: int, **fields: object) -> None:
    entry = json.loads(_lines(session)[number - 1])
    for key, value in fields.items():
        if value is _DROP:
            del entry[key]
        else:
            entry[key] = value
    _set_line(session, number, json.dumps(entry).encode())


_DROP = object()
# line 3 is trial 1's trial_end, line 2 its trial_start
DAMAGE: dict[str, tuple[Callable[[Path], object], str]] = {
    "not JSON": (lambda s: _set_line(s, 3, b"{oops"), "journal.jsonl:3:1: not a JSON line"),
    "NUL bytes": (lambda s: _set_line(s, 3, b"\x00" * 40), "journal.jsonl:3:1: holds NUL bytes"),
    "not UTF-8": (
        lambda s: _set_line(s, 3, b'{"event":"note","time_ns":1,"text":"\xff"}'),
        "journal.jsonl:3:1: is not UTF-8 (byte 0xff",
    ),
    "a list": (lambda s: _set_line(s, 3, b"[1,2,3]"), "journal.jsonl:3:1: a journal entry needs"),
    "no index": (
        lambda s: _edit_line(s, 3, index=_DROP),
        "journal.jsonl:3:1: trial_end has no 'index'",
    ),
    "index abc": (
        lambda s: _edit_line(s, 3, index="abc"),
        "'index' must be a whole number ≥ 1, not 'abc'",
    ),
    "time_ns soon": (
        lambda s: _edit_line(s, 3, time_ns="soon"),
        "journal.jsonl:3:1: time_ns must be",
    ),
    "a folder": (
        lambda s: ((s / "journal.jsonl").unlink(), (s / "journal.jsonl").mkdir()),
        "journal.jsonl: is a folder, not the session's journal",
    ),
}
REASSURE = "nothing was changed"


@pytest.mark.parametrize("case", sorted(DAMAGE))
def test_a_damaged_journal_is_a_located_error_for_resume_inspect_and_summarize(
    session: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    damage, message = DAMAGE[case]
    damage(session)
    before = _snapshot(session)
    for argv in (["resume", str(session)], ["inspect", str(session)],
                 ["summarize", str(session.parents[2])]):  # fmt: skip
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert message in err and REASSURE in err, (argv, err)
        assert "Traceback" not in err
        assert _snapshot(session) == before, argv  # nothing changed


def test_a_missing_rig_copy_is_refused_by_resume(
    session: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (session / "rig.yaml").unlink()
    before = _snapshot(session)
    assert main(["resume", str(session)]) == 2
    err = capsys.readouterr().err
    assert "rig.yaml: the session's copy of the rig is missing" in err
    assert "Traceback" not in err and _snapshot(session) == before


def _missing(s: Path) -> None:
    (s / "journal.jsonl").unlink()


def _emptied(s: Path) -> None:
    (s / "journal.jsonl").write_bytes(b"")


def _middle_end_deleted(s: Path) -> None:
    lines = _lines(s)
    del lines[4]  # trial 2's trial_end
    (s / "journal.jsonl").write_text("\n".join(lines) + "\n")


def _open_attempt_renumbered(s: Path) -> None:
    last = len(_lines(s))
    _edit_line(s, last, attempt=2, file="trial-007-a2.mcap")


CONTRADICTIONS = {
    "missing": (_missing, "journal.jsonl: the session's journal is missing"),
    "emptied": (_emptied, "the journal has no session_start entry"),
    "middle trial_end deleted": (
        _middle_end_deleted,
        "trial 2 attempt 1 started but has no trial_end, yet trial 3 attempt 1 started",
    ),
    "open attempt renumbered": (
        _open_attempt_renumbered,
        "trial-007-a1.mcap is in the folder, but the journal never started trial 7 attempt 1",
    ),
}


@pytest.mark.parametrize("case", sorted(CONTRADICTIONS))
def test_resume_refuses_a_journal_that_is_missing_or_contradicts_the_files(
    session: Path, capsys: pytest.CaptureFixture[str], case: str
) -> None:
    change, message = CONTRADICTIONS[case]
    change(session)
    before = _snapshot(session)
    assert main(["resume", str(session)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    assert _snapshot(session) == before  # no trial 1 again, no fault journaled

    # inspect and summarize say so too (exit 1: the session's record is incomplete)
    assert main(["inspect", str(session)]) == 1
    captured = capsys.readouterr()
    assert message in captured.out + captured.err
    assert main(["summarize", str(session.parents[2]), "--json"]) == 1
    captured = capsys.readouterr()
    assert message in captured.err
    assert _snapshot(session) == before


def test_a_consistent_crashed_session_still_resumes(
    session: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["inspect", str(session)]) == 0
    assert main(["resume", str(session), "--json"]) == 0
    events = [json.loads(line) for line in _lines(session)]
    ends = [(e["index"], e["attempt"], e["outcome"]) for e in events if e["event"] == "trial_end"]
    assert (7, 1, "interrupted") in ends
    assert all(outcome != "fault" for _, _, outcome in ends)


def test_a_fault_is_never_journaled_for_a_recording_that_exists(
    session: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Even past resume's check (here switched off), the session refuses to start an
    attempt whose file exists, and journals nothing about it."""
    from trialrunner.session import resume

    monkeypatch.setattr(resume, "check_resumable", lambda _: None)
    existing = session / "trial-007-a2.mcap"
    existing.write_bytes((session / "trial-001-a1.mcap").read_bytes())
    assert main(["resume", str(session), "--json"]) == 1
    err = capsys.readouterr().err
    assert "trial-007-a2.mcap already exists" in err and "Traceback" not in err
    events = [json.loads(line) for line in _lines(session)]
    assert not [e for e in events if e.get("file") == "trial-007-a2.mcap"]
    assert existing.read_bytes() == (session / "trial-001-a1.mcap").read_bytes()


def _append(session: Path, *entries: dict[str, object]) -> None:
    with open(session / "journal.jsonl", "a") as f:
        for e in entries:
            f.write(json.dumps(e) + "\n")


def test_an_empty_retry_after_a_full_disk_is_reported_as_what_it_is(
    session: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Trial 7: attempt 1 interrupted, attempt 2's file got 0 bytes on a full disk
    (fault), attempt 3 completed after the resume: the summary says what attempt 2
    is and does not fail forever on it."""
    fault = {"outcome": "fault", "stop_reason": "recorder_error", "answered_by": "engine"}
    a2, a3 = "trial-007-a2.mcap", "trial-007-a3.mcap"
    (session / a2).write_bytes(b"")
    (session / a3).write_bytes((session / "trial-007-a1.mcap").read_bytes())
    _append(
        session,
        {"event": "resume", "time_ns": 2, "interrupted": [7, 1]},
        {"event": "trial_end", "time_ns": 2, "index": 7, "attempt": 1, "outcome": "interrupted",
         "stop_reason": "interrupted", "file": "trial-007-a1.mcap"},
        {"event": "trial_start", "time_ns": 3, "index": 7, "attempt": 2, "file": a2},
    )  # fmt: skip
    data = str(session.parents[2])
    assert main(["summarize", data, "--json"]) == 1  # a2 not ended yet: unexplained, 0 bytes
    assert f"{a2}: empty (0 bytes)" in capsys.readouterr().err
    _append(
        session,
        {"event": "trial_end", "time_ns": 4, "index": 7, "attempt": 2, "file": a2, **fault},
        {"event": "resume", "time_ns": 5, "interrupted": None},
        {"event": "trial_start", "time_ns": 6, "index": 7, "attempt": 3, "file": a3},
        {"event": "trial_end", "time_ns": 7, "index": 7, "attempt": 3, "file": a3,
         "outcome": "completed", "stop_reason": "completed", "answered_by": "engine"},
        {"event": "session_end", "time_ns": 8, "attempts": 9},
    )  # fmt: skip
    assert main(["summarize", data, "--json"]) == 0
    captured = capsys.readouterr()
    assert (f"{a2}: empty (0 bytes): nothing was recorded; the journal ends this attempt as "
            "fault (recorder_error)") in captured.err  # fmt: skip
    doc = json.loads(captured.out)
    assert doc["sessions"][0]["empty_files"] == [a2]
    assert main(["inspect", str(session)]) == 0
    assert "trial-007-a2.mcap" in capsys.readouterr().out
