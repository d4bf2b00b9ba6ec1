"""The on-disk session: one folder per session, nothing in its path but pseudonyms.

Layout (documented in the README)::

    <out>/<study>/<participant>/session-NN/
        session.json            manifest (replaced atomically: tmp + fsync + rename)
        protocol.yaml, rig.yaml the exact files the session ran with
        journal.jsonl           append-only, fsync'ed log of every state change
        trial-<index:03d>-a<attempt>.mcap   one recording per attempt, never overwritten
        session-run<N>.mcap     what the safety monitor sees between attempts, per run
                                (N = 1, then 2 after the first resume, ...)
        session.lock            the OS lock of the process running the session

Session folders are numbered ``session-01``, ``session-02``, … in creation order;
``os.mkdir`` claims the next free number atomically, so two operators cannot share
one. No dates or names appear in any path.

One process at a time: the process that has a session open holds an exclusive OS
lock on its ``session.lock`` (``fcntl.flock``), released when the store closes and
by the OS when the process dies (a crash never leaves a stale lock). A second
process (a second ``resume``, or a resume while the session still runs) gets
``SessionLockedError`` naming the holder's pid and host, and exits 1.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

from trialrunner.clock import Clock, SimClock
from trialrunner.errors import OperationError, SessionError
from trialrunner.recording import oslock
from trialrunner.recording.base import Recorder
from trialrunner.recording.durable import fsync_dir
from trialrunner.recording.journal import (
    Journal,
    JournalError,
    SessionState,
    read_journal,
    replay,
)
from trialrunner.recording.mcap_recorder import McapRecorder

MANIFEST = "session.json"
LOCK = "session.lock"
JOURNAL = "journal.jsonl"
PROTOCOL_COPY = "protocol.yaml"
RIG_COPY = "rig.yaml"
_SESSION_DIR = re.compile(r"^session-(\d{2,})$")
_ATTEMPT_FILE = re.compile(r"^trial-(\d{3,})-a(\d+)\.mcap$")
_SAFE_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_-]{0,63}$")
# In simulated time a producer may wait for the writer (nothing real is moving), and
# chunks close on session time only (same seed, same bytes); on a live rig a producer
# never waits (a full queue faults the trial) and chunks close on wall time too. In
# simulated time the producer also writes the file itself (no writer thread).
SIM_MAX_WAIT_S = 10.0


class SessionStoreError(OperationError):
    """A session folder that cannot be created, opened or updated."""


def _check_id(kind: str, value: str) -> str:
    if not _SAFE_ID.match(value):
        raise ValueError(f"{kind} {value!r} cannot name a folder (letters, digits, _ and -)")
    return value


def write_json_atomic(path: Path, data: Mapping[str, Any]) -> None:
    """Replace ``path`` so a reader sees the old or the new content, never a mix."""
    tmp = path.with_name(f".{path.name}.tmp")
    text = json.dumps(data, indent=2, sort_keys=True, allow_nan=False) + "\n"
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


def _write_durable(path: Path, text: str) -> None:
    with open(path, "x", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _claim_session_dir(parent: Path) -> Path:
    parent.mkdir(parents=True, exist_ok=True)
    taken = [int(m.group(1)) for p in parent.iterdir() if (m := _SESSION_DIR.match(p.name))]
    number = max(taken, default=0) + 1
    while True:
        candidate = parent / f"session-{number:02d}"
        try:
            candidate.mkdir()
        except FileExistsError:
            number += 1
            continue
        fsync_dir(parent)
        return candidate


def session_dirs(participant_dir: Path) -> list[Path]:
    """A participant's session folders (``session-NN``, as the store claims them), in
    the order they were claimed; none for a folder that does not exist."""
    try:
        entries = list(Path(participant_dir).iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return []
    found = [(int(m.group(1)), p) for p in entries
             if (m := _SESSION_DIR.match(p.name)) and p.is_dir()]  # fmt: skip
    return [p for _, p in sorted(found)]


def read_manifest(session_dir: Path) -> dict[str, Any] | None:
    """The session's manifest without opening the session (no lock taken); None when
    it is missing, unreadable or not a JSON object (a folder whose creation failed)."""
    try:
        manifest = json.loads((Path(session_dir) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return manifest if isinstance(manifest, dict) else None


def _missing_dirs(path: Path) -> list[Path]:
    """``path`` and those of its parents that do not exist yet, deepest first."""
    missing = []
    while not path.exists() and path != path.parent:
        missing.append(path)
        path = path.parent
    return missing


def _remove_empty(dirs: list[Path]) -> None:
    """Folders this store created for a session that never started: a failed start
    leaves no empty study or participant folder behind (only empty ones go)."""
    for d in dirs:
        with contextlib.suppress(OSError):
            d.rmdir()


def _remove_unstarted(session_dir: Path) -> None:
    """Undo a session folder whose creation failed (nothing was recorded in it yet)."""
    for name in (PROTOCOL_COPY, RIG_COPY, MANIFEST, f".{MANIFEST}.tmp", JOURNAL, LOCK):
        with contextlib.suppress(OSError):
            (session_dir / name).unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        session_dir.rmdir()


def attempt_files(session_dir: Path) -> list[Path]:
    """The attempt recordings of a session, by trial index then attempt."""
    found = []
    for path in Path(session_dir).iterdir():
        if m := _ATTEMPT_FILE.match(path.name):
            found.append((int(m.group(1)), int(m.group(2)), path))
    return [path for _, _, path in sorted(found)]


class SessionLockedError(SessionError):
    """Another process holds the session folder's lock."""


class SessionLock:
    """The exclusive OS lock on a session folder (see the module docstring)."""

    def __init__(self, session_dir: Path) -> None:
        path = Path(session_dir) / LOCK
        try:
            self._fd: int | None = oslock.take(path)
        except oslock.LockHeld as held:
            raise SessionLockedError(
                f"{session_dir} is in use by another trialrunner process ({held.holder}); "
                "only one process may run a session. Wait for it to end (or stop it), then "
                "try again."
            ) from None
        except OSError as exc:
            raise SessionStoreError(f"cannot take the session lock {path}: {exc}") from exc

    def release(self) -> None:
        fd, self._fd = self._fd, None
        oslock.release(fd)


class SessionStore:
    """A session folder: manifest, journal, protocol/rig copies and attempt files."""

    def __init__(
        self,
        session_dir: Path,
        manifest: dict[str, Any],
        journal: Journal,
        lock: SessionLock | None = None,
    ) -> None:
        self.dir = session_dir
        self._manifest = manifest
        self.journal = journal
        self._lock = lock

    @classmethod
    def create(
        cls,
        out: Path,
        *,
        study_id: str,
        participant_id: str,
        manifest: Mapping[str, Any],
        protocol_text: str,
        rig_text: str,
    ) -> SessionStore:
        parent = (
            Path(out)
            / _check_id("study id", study_id)
            / _check_id("participant id", participant_id)
        )
        new_dirs = _missing_dirs(parent)  # removed again if the session cannot start
        try:
            session_dir = _claim_session_dir(parent)
        except OSError as exc:
            _remove_empty(new_dirs)
            raise SessionStoreError(f"cannot create a session under {parent}: {exc}") from exc
        full = {
            **manifest,
            "study_id": study_id,
            "participant_id": participant_id,
            "session": session_dir.name,
        }
        try:
            lock = SessionLock(session_dir)
        except SessionStoreError as exc:
            _remove_unstarted(session_dir)
            _remove_empty(new_dirs)
            raise SessionStoreError(f"cannot create a session in {session_dir}: {exc}") from exc
        try:
            _write_durable(session_dir / PROTOCOL_COPY, protocol_text)
            _write_durable(session_dir / RIG_COPY, rig_text)
            write_json_atomic(session_dir / MANIFEST, full)
            journal = Journal(session_dir / JOURNAL)
        except (OSError, JournalError) as exc:
            lock.release()
            _remove_unstarted(session_dir)
            _remove_empty(new_dirs)
            raise SessionStoreError(f"cannot create a session in {session_dir}: {exc}") from exc
        return cls(session_dir, full, journal, lock)

    @classmethod
    def open(cls, session_dir: Path) -> SessionStore:
        session_dir = Path(session_dir)
        manifest_path = session_dir / MANIFEST
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise SessionStoreError(
                f"{session_dir} is not a session folder (no {MANIFEST})"
            ) from exc
        except ValueError as exc:
            raise SessionStoreError(f"{manifest_path}: not valid JSON: {exc}") from exc
        if not isinstance(manifest, dict):
            raise SessionStoreError(f"{manifest_path}: the manifest must be a JSON object")
        lock = SessionLock(session_dir)  # before anything is appended
        try:
            return cls(session_dir, manifest, Journal(session_dir / JOURNAL), lock)
        except BaseException:
            lock.release()
            raise

    @property
    def manifest(self) -> dict[str, Any]:
        return dict(self._manifest)

    @property
    def protocol_text(self) -> str:
        return (self.dir / PROTOCOL_COPY).read_text(encoding="utf-8")

    @property
    def rig_text(self) -> str:
        return (self.dir / RIG_COPY).read_text(encoding="utf-8")

    def update_manifest(self, **fields: Any) -> None:
        updated = {**self._manifest, **fields}
        write_json_atomic(self.dir / MANIFEST, updated)
        self._manifest = updated

    def attempt_path(self, index: int, attempt: int) -> Path:
        if index < 1 or attempt < 1:
            raise ValueError("trial index and attempt are 1-based")
        return self.dir / f"trial-{index:03d}-a{attempt}.mcap"

    def attempt_files(self) -> list[Path]:
        return attempt_files(self.dir)

    def session_recording_path(self) -> Path:
        """The next ``session-run<N>.mcap``: one per run of the session, never reused."""
        n = 1
        while (self.dir / f"session-run{n}.mcap").exists():
            n += 1
        return self.dir / f"session-run{n}.mcap"

    def open_session_recorder(
        self, clock: Clock, metadata: Mapping[str, Mapping[str, str]]
    ) -> Recorder:
        """The session-level recording: everything the data path sees between attempts
        (sensor streams, safety stops and faults, device recovery)."""
        simulated = isinstance(clock, SimClock)
        return McapRecorder(
            self.session_recording_path(),
            to_ns=clock.to_ns,
            metadata=metadata,
            start_t=clock.now(),
            max_wait_s=SIM_MAX_WAIT_S if simulated else 0.0,
            wall_clock_chunks=not simulated,
            writer_thread=not simulated,
        )

    def open_recorder(
        self,
        index: int,
        attempt: int,
        clock: Clock,
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[tuple[str, str, bytes]] | None = None,
        **options: Any,
    ) -> Recorder:
        """A recorder for this attempt: an ``McapRecorder`` (a subclass may wrap it).
        Attachments default to the session's protocol and rig copies; ``options`` go
        to ``McapRecorder`` (e.g. ``compression``)."""
        if attachments is None:
            attachments = (
                (PROTOCOL_COPY, "application/yaml", (self.dir / PROTOCOL_COPY).read_bytes()),
                (RIG_COPY, "application/yaml", (self.dir / RIG_COPY).read_bytes()),
            )
        simulated = isinstance(clock, SimClock)
        options.setdefault("max_wait_s", SIM_MAX_WAIT_S if simulated else 0.0)
        options.setdefault("wall_clock_chunks", not simulated)
        options.setdefault("writer_thread", not simulated)
        return McapRecorder(
            self.attempt_path(index, attempt),
            to_ns=clock.to_ns,
            metadata=metadata,
            attachments=attachments,
            start_t=clock.now(),
            **options,
        )

    def entries(self) -> list[dict[str, Any]]:
        return read_journal(self.journal.path)

    def state(self) -> SessionState:
        return replay(self.entries())

    def close(self) -> None:
        self.journal.close()
        if self._lock is not None:
            self._lock.release()

    def __enter__(self) -> SessionStore:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
