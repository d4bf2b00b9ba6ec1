"""The one interface through which the engine records what it observes and commands.

``write(topic, t, message)`` takes a topic from ``topics.py``, the session-clock time
in seconds and a JSON-ready dict. It never blocks on disk: a recorder that cannot
keep up or cannot write raises ``RecorderError`` (on this call or a later one), and
the engine halts the robot and faults the trial. Silent drops are not allowed.

A ``RecordTap`` sees every message after it is written (the live console view, a
Foxglove or LSL sink): ``TappedRecorder`` wraps a recorder with the session's
``Taps``. A tap must never block (a live sink queues and drops); a tap that raises
is logged and dropped for the rest of the session, and never affects the recording
or the safety monitor.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from trialrunner.errors import OperationError

log = logging.getLogger(__name__)

RecordTap = Callable[[str, float, Mapping[str, Any]], None]


class RecorderError(OperationError):
    """The recorder cannot accept or persist messages."""


class Recorder(ABC):
    @abstractmethod
    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        """Record ``message`` on ``topic`` at session time ``t`` (s)."""

    def flush(self) -> None:
        """Push what is queued to disk (at trial end). Default: nothing to do."""

    def close(self) -> None:
        """Finish the recording; idempotent."""


class NullRecorder(Recorder):
    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        return None


class MemoryRecorder(Recorder):
    """Keeps every message in memory, in order: for tests and in-process analysis."""

    def __init__(self) -> None:
        self.messages: list[tuple[str, float, dict[str, Any]]] = []

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.messages.append((topic, t, dict(message)))

    def topic(self, name: str) -> list[tuple[float, dict[str, Any]]]:
        return [(t, m) for topic, t, m in self.messages if topic == name]


class Taps:
    """The session's record taps; one that raises is logged and dropped (thread-safe:
    the tuple is replaced, never changed in place, so reader threads never see a
    half-updated list)."""

    def __init__(self, taps: Iterable[RecordTap] = ()) -> None:
        self._taps: tuple[RecordTap, ...] = tuple(taps)

    def __bool__(self) -> bool:
        return bool(self._taps)

    def __len__(self) -> int:
        return len(self._taps)

    def add(self, tap: RecordTap) -> None:
        self._taps = (*self._taps, tap)

    def opening_records(self) -> list[tuple[str, dict[str, Any]]]:
        """What the taps want written at the start of every recording (a tap with an
        ``opening_records()`` method: the LSL outlets' clock mapping)."""
        out: list[tuple[str, dict[str, Any]]] = []
        for tap in self._taps:
            records = getattr(tap, "opening_records", None)
            if callable(records):
                out += records()
        return out

    def __call__(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        for tap in self._taps:
            try:
                tap(topic, t, message)
            except Exception:  # a tap is a viewer: it never gets to break the recording
                log.exception("record tap %r raised on %s; it is dropped", tap, topic)
                self._taps = tuple(x for x in self._taps if x is not tap)


class TappedRecorder(Recorder):
    """Writes to ``inner`` first, then shows the written message to every tap."""

    def __init__(self, inner: Recorder, taps: Taps, t: float | None = None) -> None:
        """``t`` (the time the recording opens): write the taps' opening records."""
        self.inner = inner
        self.taps = taps
        self._last_t = 0.0
        self._closed = False
        if t is not None:
            for topic, message in taps.opening_records():
                self.write(topic, t, message)

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.inner.write(topic, t, message)  # a RecorderError propagates: no tap sees it
        self._last_t = t
        self.taps(topic, t, message)

    def flush(self) -> None:
        self.inner.flush()

    def close(self) -> None:
        self.inner.close()
        if self._closed:
            return
        self._closed = True
        # the recorder's own closing record (``/recorder`` counters) is in the file too
        stats = getattr(self.inner, "stats", None)
        if stats is not None and callable(getattr(stats, "to_dict", None)):
            self.taps("/recorder", self._last_t, stats.to_dict())
