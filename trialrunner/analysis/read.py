"""One attempt's MCAP file as per-topic message lists, torn files included.

Every file, finished or torn, is read front to back with the stock ``mcap``
``StreamReader`` (DESIGN.md §4): a torn file (killed writer: no summary, no footer)
yields every message up to its last complete chunk. File order is enough because
each topic is sorted by log time afterwards; skipping the seeking reader's
log-time merge halves the time a study summary takes (``bench/summary_speed.py``).
Only wanted topics are decoded. A file is ``torn`` when its footer was not reached.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Footer, Message, Metadata
from mcap.stream_reader import StreamReader

Msg = tuple[int, dict[str, Any]]  # (log_time_ns, decoded message)


@dataclass(slots=True)
class Recording:
    """What one attempt's file holds, as far as it could be read."""

    path: Path
    topics: dict[str, list[Msg]] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    torn: bool = False
    error: str | None = None  # why reading stopped early, when it did

    def messages(self, topic: str) -> list[Msg]:
        return self.topics.get(topic, [])


def load_recording(path: Path, topics: Iterable[str] | None = None) -> Recording:
    """Read ``path``; ``topics`` limits which topics are decoded (all when None)."""
    wanted = None if topics is None else frozenset(topics)
    rec = Recording(path=path, torn=True)
    names: dict[int, str | None] = {}  # channel id → topic, None when not wanted
    with path.open("rb") as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 30).records:
                if isinstance(record, Message):
                    topic = names.get(record.channel_id)
                    if topic is not None:
                        rec.topics.setdefault(topic, []).append(
                            (record.log_time, json.loads(record.data))
                        )
                elif isinstance(record, Channel):
                    keep = record.message_encoding == "json" and (
                        wanted is None or record.topic in wanted
                    )
                    names[record.id] = record.topic if keep else None
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    rec.torn = False
        except (McapError, struct.error, ValueError, EOFError) as exc:
            # The torn tail (or a message cut by it): keep what was read before.
            rec.error = f"{type(exc).__name__}: {exc}"
            rec.torn = True
    return rec
