"""The one interface through which the engine records what it observes and commands.

``write(topic, t, message)`` takes a topic from ``topics.py``, the session-clock time
in seconds and a JSON-ready dict. It never blocks on disk: a recorder that cannot
keep up or cannot write raises ``RecorderError`` (on this call or a later one), and
the engine halts the robot and faults the trial. Silent drops are not allowed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any


class RecorderError(Exception):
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
