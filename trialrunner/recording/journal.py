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
import re
import sys
import time
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final

from trialrunner.errors import InputError, OperationError, Problem
from trialrunner.recording.durable import fsync_dir
from trialrunner.recording.jsonenc import encode_message

JOURNAL_FILE: Final = "journal.jsonl"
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

    def __init__(
        self, message: str, *, line: int = 0, detail: str = "", path: Path | None = None
    ) -> None:
        super().__init__(message)
        self.line = line  # 1-based line of a bad entry; 0 when not about one line
        self.detail = detail or message
        self.path = path

    def as_input_error(self) -> InputError:
        """The located error a command reports (exit code 2)."""
        where = str(self.path) if self.path is not None else ""
        return InputError([Problem(where, self.line, 1 if self.line else 0, "", self.detail)])


# What to do about a damaged journal: it is what resume trusts, so nothing guesses.
REPAIR = (
    "the journal is damaged: restore journal.jsonl from a backup, or mend this line by "
    "hand (one JSON object per line, docs/recording.md); nothing was changed"
)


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
    """Every complete entry, in order, each checked (``check_entry``). A torn last line
    is skipped; any other bad line, and a journal that is not a readable file, raise
    ``JournalError`` naming the file and line, what is wrong and what to do."""
    return read_journal_and_tail(path)[0]


def read_journal_and_tail(path: Path) -> tuple[list[dict[str, Any]], bytes]:
    """``read_journal`` and the torn last line it skipped (b"" when there is none)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise _error(path, 0, "the session's journal is missing; restore journal.jsonl "
                     "from a backup (nothing was changed)") from None  # fmt: skip
    except IsADirectoryError:
        raise _error(path, 0, "is a folder, not the session's journal; restore "
                     "journal.jsonl from a backup (nothing was changed)") from None  # fmt: skip
    except OSError as exc:
        raise _error(path, 0, f"cannot read the journal: {exc.strerror or exc}") from None
    lines = data.split(b"\n")
    torn_tail = lines.pop()  # b"" when the file ends with a newline
    entries: list[dict[str, Any]] = []
    for number, raw in enumerate(lines, start=1):
        if not raw.strip():
            continue
        entries.append(_parse_line(path, number, raw))
    return entries, torn_tail  # the tail was never acknowledged: not part of the journal


def _error(path: Path, line: int, detail: str) -> JournalError:
    where = f"{path}:{line}" if line else str(path)
    return JournalError(f"{where}: {detail}", line=line, detail=detail, path=path)


def _parse_line(path: Path, number: int, raw: bytes) -> dict[str, Any]:
    if b"\x00" in raw:
        why = "holds NUL bytes (zero-filled by a disk fault or a power cut)"
        raise _error(path, number, f"{why}; {REPAIR}")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        why = f"is not UTF-8 (byte 0x{raw[exc.start]:02x} at column {exc.start + 1})"
        raise _error(path, number, f"{why}; {REPAIR}") from None
    try:
        entry = json.loads(text)
    except ValueError as exc:
        why = str(exc)
        if "int_max_str_digits" in why:  # Python's own advice is not the user's to take
            why = f"a number of more than {sys.get_int_max_str_digits()} digits"
        raise _error(path, number, f"not a JSON line: {why}; {REPAIR}") from None
    if not isinstance(entry, dict) or "event" not in entry or "time_ns" not in entry:
        raise _error(path, number, f"a journal entry needs 'event' and 'time_ns'; {REPAIR}")
    problem = check_entry(entry)
    if problem is not None:
        raise _error(path, number, f"{problem}; {REPAIR}")
    return entry


def _is_int(value: Any, least: int) -> bool:
    return type(value) is int and value >= least


# The fields each event must have, as replay and the summary use them: (name, least).
_NEEDS: Final[dict[str, tuple[tuple[str, int], ...]]] = {
    "trial_start": (("index", 1), ("attempt", 1)),
    "trial_end": (("index", 1), ("attempt", 1)),
    "trial_skipped": (("index", 1),),
}


def check_entry(entry: Mapping[str, Any]) -> str | None:
    """What is wrong with one journal entry (event, types, file name), or None."""
    event = entry["event"]
    if event not in EVENTS:
        return f"unknown event {event!r} (known: {', '.join(sorted(EVENTS))})"
    if not _is_int(entry["time_ns"], 0):
        return f"time_ns must be a whole number of ns ≥ 0, not {entry['time_ns']!r}"
    for name, least in _NEEDS.get(event, ()):
        if name not in entry:
            return f"{event} has no {name!r}"
        if not _is_int(entry[name], least):
            return f"{event}: {name!r} must be a whole number ≥ {least}, not {entry[name]!r}"
    for name in ("index", "attempt"):  # where other events carry them (a note may not)
        if entry.get(name) is not None and not _is_int(entry[name], 0):
            return f"{event}: {name!r} must be a whole number or null, not {entry[name]!r}"
    if event == "deviation" and entry.get("kind") == "amendment":
        missing = [k for k in ("index", "attempt", "amended") if entry.get(k) is None]
        if missing:
            return f"an amendment has no {', '.join(map(repr, missing))}"
    if event == "step" and not isinstance(entry.get("step"), str):
        return "step needs the 'step' it ended (text)"
    if event == "resume" and not _is_pair(entry.get("interrupted")):
        return (
            f"resume: 'interrupted' must be null or [index, attempt], not {entry['interrupted']!r}"
        )
    return _check_file(entry) if event in ("trial_start", "trial_end") else None


def _is_pair(value: Any) -> bool:
    return value is None or (
        isinstance(value, list) and len(value) == 2 and all(_is_int(v, 0) for v in value)
    )


def _check_file(entry: Mapping[str, Any]) -> str | None:
    file = entry.get("file")
    if file is None:
        return None
    expected = attempt_file_name(entry["index"], entry["attempt"])
    if file != expected:
        return (f"{entry['event']} of trial {entry['index']} attempt {entry['attempt']} names "
                f"the file {file!r}, not {expected!r}: the line was changed")  # fmt: skip
    return None


def attempt_file_name(index: int, attempt: int) -> str:
    """The recording of one attempt: ``trial-<index:03d>-a<attempt>.mcap``."""
    return f"trial-{index:03d}-a{attempt}.mcap"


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


_ATTEMPT_FILE: Final = re.compile(r"^trial-(\d{3,})-a(\d+)\.mcap$")


def contradictions(session_dir: Path, entries: list[dict[str, Any]]) -> list[str]:
    """Where the journal and the session folder's files disagree, each with what is
    missing: a recording the journal never started, an attempt that started but never
    ended although later ones ran, an end without a start, a journal with no
    ``session_start``. Empty when they agree."""
    found: list[str] = []
    if not any(e["event"] == "session_start" for e in entries):
        found.append("the journal has no session_start entry (it is empty or lost its first "
                     "lines; a session that never started has nothing to resume)")  # fmt: skip
    started: dict[tuple[int, int], int] = {}  # (index, attempt) -> entry number
    open_: tuple[int, int] | None = None
    for number, e in enumerate(entries, start=1):
        if e["event"] == "trial_start":
            key = (e["index"], e["attempt"])
            if open_ is not None:
                found.append(f"trial {open_[0]} attempt {open_[1]} started but has no "
                             f"trial_end, yet trial {key[0]} attempt {key[1]} started after "
                             "it: its trial_end line is missing")  # fmt: skip
            started[key] = number
            open_ = key
        elif e["event"] == "trial_end":
            key = (e["index"], e["attempt"])
            if key not in started:
                found.append(f"trial {key[0]} attempt {key[1]} has a trial_end but no "
                             "trial_start")  # fmt: skip
            if open_ == key:
                open_ = None
    for path in sorted(Path(session_dir).iterdir()):
        m = _ATTEMPT_FILE.match(path.name)
        if m and (int(m.group(1)), int(m.group(2))) not in started:
            found.append(f"{path.name} is in the folder, but the journal never started trial "
                         f"{int(m.group(1))} attempt {int(m.group(2))}: the journal lost "
                         "lines or is not this session's")  # fmt: skip
    return found


def check_resumable(session_dir: Path) -> None:
    """Refuse (``InputError``, exit 2, nothing changed) a session whose journal is
    missing, damaged or contradicts its files, or whose protocol or rig copy is gone:
    resuming on a wrong journal would re-run trials and journal faults for recordings
    that exist. Reads only; call it before the session folder is opened for writing."""
    session_dir = Path(session_dir)
    journal = session_dir / JOURNAL_FILE
    try:
        entries = read_journal(journal)
    except JournalError as exc:
        raise exc.as_input_error() from exc
    problems = [
        Problem(str(session_dir / name), 0, 0, "", f"the session's copy of the {what} is "
                "missing; resume checks against it: restore it from a backup")
        for name, what in (("protocol.yaml", "protocol"), ("rig.yaml", "rig"))
        if not (session_dir / name).is_file()
    ]  # fmt: skip
    problems += [
        Problem(str(journal), 0, 0, "", f"{why}; resume refuses: restore the journal from a "
                "backup (nothing was changed)")
        for why in contradictions(session_dir, entries)
    ]  # fmt: skip
    if problems:
        raise InputError(problems)
