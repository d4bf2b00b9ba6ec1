"""A dry run's files against the documentation: fields, metadata keys, hashes, paths,
no null anywhere, and a resume from another folder that writes nothing unconfirmed."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.cli import main
from trialrunner.recording.topics import TOPICS
from trialrunner.session.resume import open_for_resume

REPO = Path(__file__).resolve().parents[2]
DOC = (REPO / "docs" / "recording.md").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("self-describing")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(REPO)  # relative paths, as an operator types them
        argv = ["dry-run", "protocols/smoke.yaml", "--participant", "SIM01", "--out", str(out),
                "--json"]  # fmt: skip
        assert main(argv) == 0
    (folder,) = out.glob("smoke/SIM01/session-01")
    return folder


def _table(heading: str) -> dict[str, str]:
    """First column (backticks stripped) → last column of the table under ``heading``."""
    section = DOC.split(heading, 1)[1]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells[-1]
        elif rows and not line.startswith("|"):
            break
    return rows


def _names(cell: str) -> set[str]:
    return set(re.findall(r"`([a-z0-9_]+)`", cell))


def test_documented_fields_are_exactly_the_schemas_properties() -> None:
    rows = _table("The fields below are exactly")
    for topic, spec in TOPICS.items():
        if topic.startswith("/sim/"):
            continue
        props = set(spec.json_schema["properties"])
        documented = _names(rows[topic]) - {"start", "end", "trialrunner"}
        if topic == "/events":
            documented -= {"kind"}  # the message's `kind: text` form, not a field
        if topic == "/diagnostics":
            documented -= {"device", "name", "value"}  # the fields of each row
        if topic == "/ee_pose":
            documented -= {"position", "orientation"}
        assert documented == props, topic


def test_documented_metadata_keys_are_the_files(session: Path) -> None:
    rows = _table("Each file carries these metadata records")
    with open(session / "trial-001-a1.mcap", "rb") as f:
        metadata = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert set(rows) == set(metadata)
    for name, keys in metadata.items():
        assert _names(rows[name]) >= set(keys), name


def test_protocol_hashes_check_against_the_attachment(session: Path) -> None:
    manifest = json.loads((session / "session.json").read_text())
    copy = hashlib.sha256((session / "protocol.yaml").read_bytes()).hexdigest()
    for path in sorted(session.glob("trial-*.mcap")):
        with open(path, "rb") as f:
            reader = make_reader(f)
            protocol = {m.name: m.metadata for m in reader.iter_metadata()}["protocol"]
            attachments = list(reader.iter_attachments())
        attached = next(a for a in attachments if a.name == "protocol.yaml")
        assert protocol["file_sha256"] == hashlib.sha256(attached.data).hexdigest() == copy
        assert protocol["sha256"] == manifest["protocol_sha256"]
        assert all(a.create_time == a.log_time > 0 for a in attachments)


def test_no_null_and_events_name_their_node_and_line(session: Path) -> None:
    for path in sorted(session.glob("trial-*.mcap")):
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages():
                assert b"null" not in message.data, (path.name, channel.topic)
                if channel.topic == "/events":
                    log = json.loads(message.data)
                    assert log["name"] == "trialrunner" and log["line"] > 0
                    assert log["file"].startswith("trialrunner/") and log["file"].endswith(".py")


def test_manifest_paths_resolve_from_anywhere(session: Path) -> None:
    manifest = json.loads((session / "session.json").read_text())
    for key in ("protocol_path", "rig_path"):
        assert Path(manifest[key]).is_absolute() and Path(manifest[key]).is_file(), key


def test_resume_from_another_folder_writes_nothing_before_commit(
    session: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    copy = tmp_path / "session-01"
    shutil.copytree(session, copy)
    journal = copy / "journal.jsonl"
    lines = journal.read_text().splitlines(keepends=True)
    last_start = max(i for i, line in enumerate(lines) if '"trial_start"' in line)
    # a crash during that trial, in the middle of writing a line
    journal.write_text("".join(lines[: last_start + 1]) + '{"event":"no')
    before = {p.name: p.read_bytes() for p in copy.iterdir()}
    monkeypatch.chdir(tmp_path)  # not where the dry run was started
    resumable = open_for_resume(copy)
    try:
        assert resumable.interrupted is not None
        assert {p.name: p.read_bytes() for p in copy.iterdir()} == before
        resumable.commit()
        resumable.commit()  # once only
        added = journal.read_text().splitlines()[last_start + 1 :]  # the torn tail is cut
        assert [json.loads(e)["event"] for e in added] == ["trial_end", "resume"]
        assert json.loads(added[0])["outcome"] == "interrupted"
    finally:
        resumable.store.close()


def test_engine_times_are_whole_ticks_and_pose_stamps_are_log_times(session: Path) -> None:
    # what a reader lines up by: whole 10 ms ticks (engine/attempt.py next_tick; its
    # drift over a long session is tests/engine/test_tick_times.py)
    seen = 0
    for path in sorted(session.glob("trial-*.mcap")):
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages(
                topics=["/ee_pose", "/command", "/controller"]
            ):
                assert message.log_time % 10_000_000 == 0, (path.name, channel.topic)
                if channel.topic == "/ee_pose":
                    stamp = json.loads(message.data)["timestamp"]
                    assert stamp["sec"] * 1_000_000_000 + stamp["nsec"] == message.log_time
                seen += 1
    assert seen > 1000
