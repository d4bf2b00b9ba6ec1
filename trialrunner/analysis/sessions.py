"""Finding session folders and reading what each holds: manifest, journal, attempts.

A session folder (issue 4) holds ``session.json`` (manifest), ``journal.jsonl``
(append-only state changes) and one ``trial-<index:03d>-a<attempt>.mcap`` per
attempt, under ``<out>/<study>/<participant>/<session>/``. A folder with either the
manifest or the journal counts as a session, so a session torn before its manifest
was complete still summarizes. A journal without ``session_end`` marks the session
``partial``; a file without a footer is ``torn`` (read up to the tear).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import protocol_from_text
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.recording.journal import JournalError, contradictions, read_journal_and_tail

ATTEMPT_FILE = re.compile(r"^trial-(?P<index>\d{3,})-a(?P<attempt>\d+)\.mcap$")
MARKERS = ("session.json", "journal.jsonl")


@dataclass(slots=True)
class SessionFolder:
    path: Path
    manifest: dict[str, Any] = field(default_factory=dict)
    journal: list[dict[str, Any]] = field(default_factory=list)
    journal_torn: bool = False  # last line cut off (a kill during a write)
    journal_problems: list[str] = field(default_factory=list)  # missing, or not the files'
    attempts: list[tuple[int, int, Path]] = field(default_factory=list)  # index, attempt, file

    @property
    def complete(self) -> bool:
        return any(e.get("event") == "session_end" for e in self.journal)

    def participant(self) -> str:
        for key in ("participant", "participant_id"):
            value = self.manifest.get(key)
            if isinstance(value, str) and value:
                return value
            if isinstance(value, dict) and isinstance(value.get("id"), str):
                return str(value["id"])
        return self.path.parent.name  # layout <study>/<participant>/<session>

    @property
    def planned_n(self) -> int | None:
        plan = self.manifest.get("plan")
        return len(plan) if isinstance(plan, list) else None

    def planned(self, index: int) -> dict[str, Any]:
        """The manifest's plan entry of trial ``index`` (kind, method, height, …), or {}."""
        plan = self.manifest.get("plan")
        for entry in plan if isinstance(plan, list) else []:
            if isinstance(entry, dict) and entry.get("index") == index:
                return entry
        return {}

    def _protocol(self) -> Protocol | None:
        path = self.path / "protocol.yaml"
        try:  # the strict loader, as everywhere: YAML 1.2, validated
            return protocol_from_text(path.read_text(encoding="utf-8"), path).protocol
        except (OSError, InputError):
            return None

    def protocol(self) -> Protocol | None:
        """The session's protocol copy, validated (None when it is missing or unreadable)."""
        return self._protocol()

    def success_outcomes(self) -> frozenset[str]:
        """Outcomes the session's protocol counts as success (its copy in the folder)."""
        protocol = self._protocol()
        if protocol is None:
            return frozenset({"success"})
        return protocol.success_outcomes()  # every block's question (format /2.1)

    def protocol_info(self) -> dict[str, str | None]:
        """Which protocol the session ran: study id, version, title and hash (from the
        manifest, and the protocol copy in the folder for version and title)."""
        protocol = self._protocol()
        study = self.manifest.get("study")
        return {
            "study_id": str(study) if study else (protocol.study.id if protocol else None),
            "version": protocol.study.version if protocol else None,
            "title": protocol.study.title if protocol else None,
            "sha256": self.manifest.get("protocol_sha256"),
        }

    def journal_ends(self) -> dict[tuple[int, int], dict[str, Any]]:
        """The journal's ``trial_end`` entry of each (index, attempt)."""
        ends: dict[tuple[int, int], dict[str, Any]] = {}
        for e in self.journal:
            if e.get("event") == "trial_end" and "index" in e and "attempt" in e:
                ends[int(e["index"]), int(e["attempt"])] = e
        return ends


def find_sessions(paths: list[Path]) -> list[Path]:
    """Session folders at or below each path, sorted, without duplicates."""
    found: set[Path] = set()
    for root in paths:
        if not root.is_dir():
            raise InputError([Problem(str(root), 0, 0, "", "not a folder")])
        if any((root / m).is_file() for m in MARKERS):
            found.add(root.resolve())
            continue
        for marker in MARKERS:
            found.update(p.parent.resolve() for p in root.rglob(marker))
    return sorted(found)


def _read_journal(path: Path) -> tuple[list[dict[str, Any]], bool]:
    """The journal's entries, each checked, and whether its last line is torn; a
    damaged journal is a located ``InputError`` (what resume and inspect say too)."""
    try:
        entries, tail = read_journal_and_tail(path)
    except JournalError as exc:
        raise exc.as_input_error() from exc
    return entries, bool(tail.strip())


def _journal_problems(path: Path, entries: list[dict[str, Any]]) -> list[str]:
    journal = path / "journal.jsonl"
    if not journal.exists() and not journal.is_symlink():
        return ["the session's journal is missing: without it the attempts cannot be told "
                "apart or resumed; restore journal.jsonl from a backup"]  # fmt: skip
    return contradictions(path, entries)


def read_session(path: Path) -> SessionFolder:
    s = SessionFolder(path=path)
    manifest = path / "session.json"
    if manifest.is_file():
        try:
            data = json.loads(manifest.read_text(encoding="utf-8"))
            s.manifest = data if isinstance(data, dict) else {}
        except ValueError:
            s.manifest = {}  # torn manifest: the journal and files still tell the story
    journal = path / "journal.jsonl"
    if journal.exists() or journal.is_symlink():
        s.journal, s.journal_torn = _read_journal(journal)
    s.journal_problems = _journal_problems(path, s.journal)
    for f in path.iterdir():
        m = ATTEMPT_FILE.match(f.name)
        if m and f.is_file():
            s.attempts.append((int(m.group("index")), int(m.group("attempt")), f))
    s.attempts.sort()
    return s


def final_attempts(s: SessionFolder) -> list[tuple[int, int, Path]]:
    """The last attempt of each planned trial (the one that counts)."""
    last: dict[int, tuple[int, int, Path]] = {}
    for entry in s.attempts:
        last[entry[0]] = entry  # attempts are sorted, so the last one wins
    return [last[i] for i in sorted(last)]
