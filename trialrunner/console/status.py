"""What the operator has asked for and what is running: shared by three threads.

The worker (session), the UI thread and the key thread all read it; writes are
single assignments (atomic under the GIL) except the note marks and the halt count,
which take a lock.
"""

from __future__ import annotations

import threading
import time

from trialrunner.inputs.protocol.plan import PlannedTrial

MESSAGE_S = 8.0  # how long a one-line message stays on screen


class SessionStatus:
    """Shared by the worker, the UI thread and the key thread: plain fields, and a lock
    for the list of note marks."""

    def __init__(self, total: int) -> None:
        self.total = total
        self.done = 0
        self.trial: PlannedTrial | None = None
        self.attempt = 0
        self.running = False
        self.started_t = 0.0
        self.pause_requested = False
        self.quit_requested = False
        self.interrupted = False
        self.interrupt_reason = ""
        self.halts = 0  # halt key presses (the key thread counts them)
        self.halts_at_go = 0  # ... as of the operator's last "go"
        self.along: tuple[float, float] | None = None  # (start x, length) of the pull, m
        self._message = ("", 0.0)
        self._marks: list[float] = []
        self._lock = threading.Lock()

    @property
    def message(self) -> str:
        """The latest one-line message for the operator, for ``MESSAGE_S`` seconds."""
        text, at = self._message
        return text if time.monotonic() - at < MESSAGE_S else ""

    @message.setter
    def message(self, text: str) -> None:
        self._message = (text, time.monotonic())

    def count_halt(self) -> None:
        with self._lock:
            self.halts += 1

    def mark_note(self, t: float) -> int:
        with self._lock:
            self._marks.append(t)
            return len(self._marks)

    def take_marks(self) -> list[float]:
        with self._lock:
            marks, self._marks = self._marks, []
            return marks

    @property
    def marks(self) -> int:
        return len(self._marks)
