"""Operator keys: decoding terminal bytes, and the reader thread that acts on them.

The terminal is put in cbreak mode (no echo, no line buffering, signals kept, so
Ctrl-C still raises SIGINT). Space and Esc call the halt callback *in the reader
thread*, before anything else, so a stop never waits for the UI to redraw. The one
exception is text entry (a note or a reason, typed only while the robot is still):
there space is a character, and Esc cancels the entry and halts the robot again
without latching a new stop (``on_hold``), so a note typed after a completed trial
cannot turn that trial into an operator abort.

Where stdin is not a terminal (or ``termios`` is missing) a line reader is the
portable fallback: each line's characters are keys, then Enter.
"""

from __future__ import annotations

import contextlib
import os
import queue
import select
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import Enum
from typing import Any


class Kind(Enum):
    HALT = "halt"  # space (outside text entry) or Esc
    CHAR = "char"  # a printable character (the command keys n, p, r, q are CHARs too)
    ENTER = "enter"
    BACKSPACE = "backspace"
    CANCEL = "cancel"  # Esc during text entry or in a field Esc backs out of (it holds)
    NAV = "nav"  # an arrow (or other cursor) key there: holds the robot, edits nothing
    EOF = "eof"  # the terminal went away (SSH dropped): treated like Ctrl-C


@dataclass(frozen=True, slots=True)
class Key:
    kind: Kind
    char: str = ""
    at: float = field(default=0.0, compare=False)  # time.monotonic() when it was read

    def is_char(self, c: str) -> bool:
        return self.kind is Kind.CHAR and self.char.lower() == c


ESC, SPACE, CTRL_U = 0x1B, 0x20, 0x15
ENTER_BYTES = {0x0D, 0x0A}
BACKSPACE_BYTES = {0x08, 0x7F}


def decode(
    data: bytes, *, text_mode: bool, at: float | None = None, esc_cancels: bool = False
) -> list[Key]:
    """Bytes from the terminal → keys, stamped ``at`` (default: now). Any Esc byte
    halts: an arrow key's escape sequence (Esc [ A) therefore halts too, which errs
    on the safe side; the rest of the sequence is dropped. In text entry, or in a
    field Esc cancels (``esc_cancels``), Esc is CANCEL and an arrow key NAV: both
    hold the robot without latching a stop (it is still then), and an arrow key
    never cancels what was typed."""
    stamp = time.monotonic() if at is None else at
    return [replace(k, at=stamp) for k in _decode(data, text_mode, esc_cancels)]


def _decode(data: bytes, text_mode: bool, esc_cancels: bool = False) -> list[Key]:
    keys: list[Key] = []
    text = data.decode("utf-8", errors="replace")
    i = 0
    while i < len(text):
        ch = text[i]
        code = ord(ch)
        i += 1
        if code == ESC:
            soft = text_mode or esc_cancels
            sequence = i < len(text) and text[i] in "[O"
            keys.append(Key((Kind.NAV if sequence else Kind.CANCEL) if soft else Kind.HALT))
            if sequence:  # skip the rest of a CSI/SS3 sequence
                i += 1
                while i < len(text) and not ("@" <= text[i] <= "~"):
                    i += 1
                i += 1
        elif code == SPACE and not text_mode:
            keys.append(Key(Kind.HALT))
        elif code in ENTER_BYTES:
            keys.append(Key(Kind.ENTER))
        elif code in BACKSPACE_BYTES:
            keys.append(Key(Kind.BACKSPACE))
        elif ch.isprintable():
            keys.append(Key(Kind.CHAR, ch))
    return keys


def is_halt(key: Key) -> bool:
    """Keys that stop the robot: Esc always, space outside text entry."""
    return key.kind in (Kind.HALT, Kind.CANCEL, Kind.NAV)


class KeyReader:
    """Reads the terminal in a daemon thread; halts at once, queues every key.

    ``on_halt`` (a latching stop, ``Engine.abort``) and ``on_hold`` (a halt without a
    latch, ``SafetyMonitor.halt``) are called from the reader thread and must be
    thread-safe. ``text_mode`` is set by the UI while a text prompt is open.
    """

    def __init__(
        self,
        on_halt: Callable[[], None],
        on_hold: Callable[[], None] | None = None,
        fd: int | None = None,
    ) -> None:
        self.on_halt = on_halt
        self.on_hold = on_hold
        self.keys: queue.Queue[Key] = queue.Queue()
        self.text_mode = threading.Event()
        self.esc_cancels = threading.Event()  # the prompt on screen backs out on Esc
        self._fd = sys.stdin.fileno() if fd is None else fd
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: Any = None
        self.raw = _has_termios() and os.isatty(self._fd)

    def start(self) -> None:
        if self.raw:
            import termios
            import tty

            self._saved = termios.tcgetattr(self._fd)
            tty.setcbreak(self._fd)
        target = self._read_raw if self.raw else self._read_lines
        self._thread = threading.Thread(target=target, name="keys", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop reading and give the terminal back as it was (idempotent)."""
        self._stop.set()
        if self._thread is not None and self.raw:
            self._thread.join(timeout=1.0)
        self._thread = None
        if self._saved is not None:
            import termios

            saved, self._saved = self._saved, None
            with contextlib.suppress(termios.error):  # the terminal may be gone (SSH)
                termios.tcsetattr(self._fd, termios.TCSADRAIN, saved)

    def __enter__(self) -> KeyReader:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def feed(self, data: bytes) -> None:
        """Handle bytes as if typed (the reader threads and tests call this)."""
        soft = self.esc_cancels.is_set()
        for key in decode(data, text_mode=self.text_mode.is_set(), esc_cancels=soft):
            if key.kind is Kind.HALT:
                self.on_halt()  # first, before the UI hears of it
            elif key.kind in (Kind.CANCEL, Kind.NAV):
                (self.on_hold or self.on_halt)()
            self.keys.put(key)

    def _read_raw(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._fd], [], [], 0.05)
                if not ready:
                    continue
                data = os.read(self._fd, 64)
            except OSError:
                data = b""
            if not data:  # the terminal is gone: halt, then let the UI end the session
                self.on_halt()
                self.keys.put(Key(Kind.EOF))
                return
            self.feed(data)

    def _read_lines(self) -> None:
        stream = sys.stdin
        while not self._stop.is_set():
            line = stream.readline()
            if not line:
                self.on_halt()
                self.keys.put(Key(Kind.EOF))
                return
            self.feed(line.rstrip("\r\n").encode() + b"\r")


def _has_termios() -> bool:
    try:
        import termios  # noqa: F401
    except ImportError:
        return False
    return True
