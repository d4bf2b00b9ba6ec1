"""The store's session scan (``session_dirs``, ``read_manifest``): what the console's
unfinished-session check and anything else that lists a participant's sessions use."""

from __future__ import annotations

from pathlib import Path

from trialrunner.recording.store import LOCK, read_manifest, session_dirs


def test_session_folders_come_in_the_order_they_were_claimed(tmp_path: Path) -> None:
    for name in ("session-10", "session-02", "session-100", "session-01"):
        (tmp_path / name).mkdir()
    (tmp_path / "session-03").write_text("a file, not a session")
    (tmp_path / "session-x").mkdir()  # not a name the store gives
    (tmp_path / "notes").mkdir()
    names = [p.name for p in session_dirs(tmp_path)]
    assert names == ["session-01", "session-02", "session-10", "session-100"]
    assert session_dirs(tmp_path / "nobody") == []


def test_a_manifest_is_read_without_opening_the_session(tmp_path: Path) -> None:
    (tmp_path / "session.json").write_text('{"dry_run": false, "session_number": 2}')
    assert read_manifest(tmp_path) == {"dry_run": False, "session_number": 2}
    (tmp_path / "session.json").write_text("[1, 2]")  # not an object
    assert read_manifest(tmp_path) is None
    (tmp_path / "session.json").write_text('{"torn": ')
    assert read_manifest(tmp_path) is None
    assert read_manifest(tmp_path / "missing") is None
    assert not (tmp_path / LOCK).exists()  # no lock was taken
