"""An exclusive OS lock on a file that names its holder (``flock``, non-blocking).

The session folder's lock (``store.SessionLock``) and the console's per-participant
lock (``console/unfinished.ParticipantLock``) are both this: open or create the
file, take ``LOCK_EX | LOCK_NB``, write ``{"pid", "host"}`` so a second process can
say who holds it. The lock ends with the process, however it ends.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
from pathlib import Path


class LockHeld(Exception):
    """Another process holds the lock; ``holder`` says which (pid and host)."""

    def __init__(self, holder: str) -> None:
        super().__init__(holder)
        self.holder = holder


def take(path: Path) -> int:
    """The open, locked file descriptor of ``path``, its holder written. Raises
    ``LockHeld`` when another process has it, ``OSError`` when it cannot be opened or
    written (the descriptor is closed then)."""
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = _holder(fd)
        os.close(fd)
        raise LockHeld(holder) from None
    try:  # who holds it, for the message a second process prints
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname()}).encode(), 0)
    except OSError:
        os.close(fd)
        raise
    return fd


def release(fd: int | None) -> None:
    if fd is not None:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def _holder(fd: int) -> str:
    try:
        who = json.loads(os.pread(fd, 4096, 0) or b"{}")
        return f"pid {int(who['pid'])} on host {str(who['host'])!r}"
    except (OSError, ValueError, KeyError, TypeError):
        return "pid and host not yet written"
