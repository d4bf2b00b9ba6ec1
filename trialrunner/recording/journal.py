"""The session journal: an append-only JSON-lines log of every state change.

``journal.jsonl`` is what ``resume`` trusts after a crash or a power cut, so each
append is written, flushed and ``os.fsync``'ed before it returns. A crash during an
append leaves at most one torn last line; it was never acknowledged, so readers skip
it and the next writer cuts it off before appending.

Each line is a JSON object with ``event`` and ``time_ns`` (wall time, ns since the
epoch, unless the caller passes session-clock time). Events: ``session_start``,
``trial_start`` and ``trial_end`` (``index``, ``attempt``, ``outcome``,
``stop_reason``, ``file``), ``note``, ``deviation``, ``resume``, ``session_end``,
and for format /2 ``step``, ``measure``, ``measure_missing``, ``trial_skipped``.
``replay`` folds a journal into the ``SessionState`` a resume needs.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final

from trialrunner.errors import OperationError
from trialrunner.recording.durable import fsync_dir
from trialrunner.recording.jsonenc import encode_message

EVENTS: Final = frozenset(
    {
        "session_start",
        "trial_start",
        "trial_end",
        "trial_skipped",  # a stopping rule ended the block: the trial is not run
        "step",  # a step that is not a trial (instructions, break, questionnaire) ended
        "measure",  # one answer of a participant measure
        "measure_missing",  # an item declined or left unanswered, with the reason
        "note",
        "deviation",
        "resume",
        "session_end",
    }
)


class JournalError(OperationError):
    """A journal that cannot be written, or a line that is not a journal entry."""

    def __init__(self, message: str, *, line: int = 0, detail: str = "") -> None:
        super().__init__(message)
        self.line = line  # 1-based line of a bad entry; 0 when not about one line
        self.detail = detail or message


class Journal:
    """Append entries to ``path`` (created if missing), each durable on return."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        # The torn tail is cut at the first append, not here: opening writes nothing
        # (a resume the operator declines leaves the journal byte for byte as it was).
        self._tail_checked = False
        try:
            created = not self.path.exists()
            self._file: IO[bytes] | None = open(self.path, "ab")  # noqa: SIM115 - kept open
            if created:
                fsync_dir(self.path.parent)
        except OSError as exc:
            raise JournalError(f"cannot open journal {self.path}: {exc}") from exc

    def append(self, event: str, *, time_ns: int | None = None, **fields: Any) -> dict[str, Any]:
        """Write one entry durably and return it."""
        if event not in EVENTS:
            raise ValueError(f"unknown journal event {event!r}")
        if self._file is None:
            raise JournalError(f"journal {self.path} is closed")
        entry = {"event": event, "time_ns": time.time_ns() if time_ns is None else time_ns}
        entry.update(fields)
        line = encode_message(entry)
        try:
            if not self._tail_checked:
                _cut_torn_tail(self.path)  # the file is in append mode: we write after it
                self._tail_checked = True
            self._file.write(line + b"\n")
            self._file.flush()
            os.fsync(self._file.fileno())
        except OSError as exc:
            raise JournalError(f"cannot write journal {self.path}: {exc}") from exc
        return entry

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> Journal:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def _cut_torn_tail(path: Path) -> None:
    """Truncate an unterminated last line (an append a crash interrupted)."""
    try:
        with open(path, "rb+") as f:
            data = f.read()
            if data and not data.endswith(b"\n"):
                f.truncate(data.rfind(b"\n") + 1)
                f.flush()
                os.fsync(f.fileno())
    except FileNotFoundError:
        return


def read_journal(path: Path) -> list[dict[str, Any]]:
    """Every complete entry, in order. A torn last line is skipped; any other bad
    line raises ``JournalError`` naming the file and line."""
    data = Path(path).read_bytes()
    lines = data.split(b"\n")
    torn_tail = lines.pop()  # b"" when the file ends with a newline
    entries: list[dict[str, Any]] = []
    for number, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        try:
            entry = json.loads(raw)
        except ValueError as exc:
            detail = f"not a JSON line: {exc}"
            raise JournalError(f"{path}:{number}: {detail}", line=number, detail=detail) from exc
        if not isinstance(entry, dict) or "event" not in entry or "time_ns" not in entry:
            detail = "a journal entry needs 'event' and 'time_ns'"
            raise JournalError(f"{path}:{number}: {detail}", line=number, detail=detail)
        entries.append(entry)
    del torn_tail  # never acknowledged to its writer: not part of the journal
    return entries


@dataclass(frozen=True, slots=True)
class Attempt:
    """One finished attempt of a planned trial."""

    attempt: int
    outcome: str | None
    stop_reason: str | None
    file: str | None


@dataclass(frozen=True, slots=True)
class InProgress:
    """A ``trial_start`` with no ``trial_end``: what a crash interrupted."""

    index: int
    attempt: int
    file: str | None


@dataclass
class SessionState:
    attempts: dict[int, list[Attempt]] = field(default_factory=dict)
    in_progress: InProgress | None = None
    started: bool = False
    ended: bool = False
    resumes: int = 0
    notes: list[dict[str, Any]] = field(default_factory=list)
    deviations: list[dict[str, Any]] = field(default_factory=list)
    session_start: dict[str, Any] | None = None
    steps_done: set[str] = field(default_factory=set)  # ids of finished non-trial steps
    # measure items answered, or journaled missing: (step, index, attempt, measure, item)
    measured: set[tuple[str, int, int, str, str]] = field(default_factory=set)

    def next_attempt(self, index: int) -> int:
        """The attempt number the next run of trial ``index`` gets (1-based)."""
        done = [a.attempt for a in self.attempts.get(index, [])]
        if self.in_progress is not None and self.in_progress.index == index:
            done.append(self.in_progress.attempt)
        return max(done, default=0) + 1

    def finished_indices(self) -> set[int]:
        return set(self.attempts)


def measure_key(entry: Mapping[str, Any]) -> tuple[str, int, int, str, str]:
    """Where one measure item was asked: (step, index, attempt, measure, item)."""
    return (str(entry.get("step", "")), int(entry.get("index", 0) or 0),
            int(entry.get("attempt", 0) or 0), str(entry.get("measure", "")),
            str(entry.get("item", "")))  # fmt: skip


def replay(entries: Iterable[Mapping[str, Any]]) -> SessionState:
    """Fold journal entries into the session's state."""
    state = SessionState()
    for entry in entries:
        event = entry["event"]
        if event == "session_start":
            state.started = True
            state.session_start = dict(entry)
        elif event == "trial_start":
            state.in_progress = InProgress(
                int(entry["index"]), int(entry["attempt"]), entry.get("file")
            )
        elif event == "trial_end":
            index = int(entry["index"])
            state.attempts.setdefault(index, []).append(
                Attempt(
                    int(entry["attempt"]),
                    entry.get("outcome"),
                    entry.get("stop_reason"),
                    entry.get("file"),
                )
            )
            current = state.in_progress
            if current is not None and (current.index, current.attempt) == (
                index,
                int(entry["attempt"]),
            ):
                state.in_progress = None
        elif event == "trial_skipped":  # attempt 0: no attempt will be made
            skip = Attempt(0, "skipped", "skipped", None)
            state.attempts.setdefault(int(entry["index"]), []).append(skip)
        elif event == "step":
            state.steps_done.add(str(entry["step"]))
        elif event in ("measure", "measure_missing"):
            state.measured.add(measure_key(entry))
        elif event == "resume":
            state.resumes += 1
            state.ended = False
        elif event == "note":
            state.notes.append(dict(entry))
        elif event == "deviation":
            state.deviations.append(dict(entry))
        elif event == "session_end":
            state.ended = True
    return state
