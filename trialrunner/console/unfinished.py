"""One participant, one session at a time: a participant's unfinished sessions, and the
lock that lets only one live console run a participant.

``trialrunner run`` for a participant whose session (the same session number) was
started and never completed offers to resume it; a new session instead needs
``--new-session REASON`` (journaled in the new session as a ``deviation`` of kind
``new_session``, naming the unfinished folders). A second console (``run`` or
``resume``) for a participant whose console is running is refused.

The lock is an OS lock (``fcntl.flock``) on a file in the system's temporary
folder, named from the participant's folder: nothing is written into the data
folder by a console that does not start, and a crashed console leaves no stale
lock (the OS drops it with the process).
"""

from __future__ import annotations

import hashlib
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from rich.console import Console, Group
from rich.panel import Panel
from rich.text import Text

from trialrunner.console.framing import EXIT_REFUSED
from trialrunner.console.keys import KeyReader, Kind
from trialrunner.errors import SessionError
from trialrunner.recording import oslock
from trialrunner.recording.journal import JournalError, read_journal, replay
from trialrunner.recording.store import JOURNAL, read_manifest, session_dirs


@dataclass(frozen=True, slots=True)
class Unfinished:
    folder: Path
    attempts: int  # attempts journaled so far
    readable: bool = True  # False: the journal could not be read (still not complete)


def unfinished_sessions(participant_dir: Path, session_number: int = 1) -> list[Unfinished]:
    """Live sessions of this participant (and session number) that started and never
    completed, oldest first (dry runs are always complete and are not listed)."""
    found: list[Unfinished] = []
    for folder in session_dirs(participant_dir):
        manifest = read_manifest(folder)
        if manifest is None:
            continue  # not a session folder (or one whose creation failed)
        if manifest.get("dry_run"):
            continue
        if int(manifest.get("session_number", 1)) != session_number:
            continue
        try:
            state = replay(read_journal(folder / JOURNAL))
        except (OSError, JournalError):
            found.append(Unfinished(folder, 0, readable=False))
            continue
        if state.started and not state.ended:
            found.append(Unfinished(folder, sum(len(v) for v in state.attempts.values())))
    return found


class ConsoleBusyError(SessionError):
    """Another console is running this participant."""


class ParticipantLock:
    """The exclusive lock of one participant's live console (see the module docstring)."""

    def __init__(self, participant_dir: Path, participant: str) -> None:
        key = hashlib.sha256(str(Path(participant_dir).resolve()).encode()).hexdigest()[:16]
        self.path = Path(tempfile.gettempdir()) / f"trialrunner-console-{key}.lock"
        self.participant = participant
        self._fd: int | None = None

    def acquire(self) -> None:
        try:
            self._fd = oslock.take(self.path)
        except oslock.LockHeld as held:
            raise ConsoleBusyError(
                f"Participant {self.participant} already has a console running "
                f"({held.holder}). One participant, one console: finish or end that one first."
            ) from None
        except OSError as exc:  # refuse rather than run unguarded
            raise ConsoleBusyError(f"cannot take the participant's console lock: {exc}") from exc

    def release(self) -> None:
        fd, self._fd = self._fd, None
        oslock.release(fd)

    def __enter__(self) -> ParticipantLock:
        self.acquire()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.release()


def offer_resume(
    console: Console,
    keys: KeyReader,
    found: list[Unfinished],
    command: str,
    resume: Callable[[Path], int],
) -> int:
    """The participant has an unfinished session: resume it (``r``), or quit (``q``);
    a new session only with ``--new-session REASON`` (said here, never a key)."""
    last = found[-1]
    lines = [
        Text("This participant has an unfinished session:", style="bold"),
        *(Text(f"  {u.folder}  ({_said(u)})") for u in found),
        Text(""),
        Text(f"Resume it:  [r] now, or later with  trialrunner resume {last.folder}"),
        Text("Start a new session instead (from trial 1): run again with"),
        Text(f'  {command} --new-session "REASON"   (journaled in the new session)'),
    ]
    console.print(Panel(Group(*lines), title="UNFINISHED SESSION", border_style="bold"))
    console.print(Text("[r] resume it now   [q] quit (nothing is written)", style="bold"))
    with keys:
        while True:
            key = keys.keys.get()
            if key.kind is Kind.EOF or key.is_char("q") or key.is_char("n"):
                console.print("Nothing was started or written.")
                return 0
            if key.is_char("r"):
                break
    return resume(last.folder)


def _said(u: Unfinished) -> str:
    if not u.readable:
        return "its journal could not be read: see trialrunner resume"
    return f"{u.attempts} attempt(s) journaled, not complete"


def one_console(
    console: Console,
    participant_dir: Path,
    participant: str,
    run: Callable[[], int],
    *,
    panel: bool = True,
) -> int:
    """``run`` under the participant's console lock; another console running them is
    refused on screen (``panel``: in a SESSION REFUSED panel) with exit code 1."""
    try:
        with ParticipantLock(participant_dir, participant):
            return run()
    except ConsoleBusyError as exc:
        said = Text(str(exc), style="bold")
        console.print(Panel(said, title="SESSION REFUSED") if panel else said)
        return EXIT_REFUSED


def start_or_offer_resume(
    console: Console,
    found: list[Unfinished],
    new_session: bool,
    command: str,
    start: Callable[[], int],
    resume: Callable[[Path], int],
) -> int:
    """An unfinished session is offered to be resumed (``offer_resume``) unless the
    operator asked for a new one (``--new-session``); otherwise ``start``."""
    if found and not new_session:
        return offer_resume(console, KeyReader(on_halt=lambda: None), found, command, resume)
    return start()
