"""One attempt's MCAP file as per-topic message lists, torn files included.

Messages come from the recorder's own reader (``recording/reader.py``): a finished
file through the seeking reader, a torn one (killed writer: no summary, no footer)
linearly up to its last complete chunk. A file is ``torn`` when it does not end with
the MCAP magic that follows the footer (DESIGN.md §4).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trialrunner.recording.reader import MAGIC, ReaderError, file_info, read_messages

Msg = tuple[int, dict[str, Any]]  # (log_time_ns, decoded message)


@dataclass(slots=True)
class Recording:
    """What one attempt's file holds, as far as it could be read."""

    path: Path
    topics: dict[str, list[Msg]] = field(default_factory=dict)
    torn: bool = False
    error: str | None = None  # why reading stopped early, when it did

    def messages(self, topic: str) -> list[Msg]:
        return self.topics.get(topic, [])


def is_torn(path: Path) -> bool:
    with path.open("rb") as f:
        size = f.seek(0, 2)
        if size < 2 * len(MAGIC):
            return True
        f.seek(size - len(MAGIC))
        return f.read() != MAGIC


def load_recording(path: Path, topics: Iterable[str] | None = None) -> Recording:
    """Read ``path``; ``topics`` limits which topics are decoded (all when None)."""
    rec = Recording(path=path, torn=is_torn(path))
    try:
        for topic, t, msg in read_messages(path, topics):
            rec.topics.setdefault(topic, []).append((t, msg))
    except (ReaderError, ValueError, KeyError) as exc:
        # Not MCAP, a message cut by the tear, a channel lost with it: keep what was read.
        rec.error = f"{type(exc).__name__}: {exc}"
        rec.torn = True
    return rec


def load_metadata(path: Path) -> dict[str, dict[str, str]]:
    """The file's metadata records (one linear pass; torn files too)."""
    meta: dict[str, dict[str, str]] = file_info(path)["metadata"]
    return meta
