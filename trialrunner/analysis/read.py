"""Reading one attempt's MCAP file into per-topic message lists, torn files included.

The analysis reads recordings only. A file is read linearly with the stock ``mcap``
stream reader, so a file whose writer was killed (no summary, no footer, a cut-off
chunk) yields every message before the cut and is marked ``torn``; DESIGN.md §4.
Messages are JSON (the recorder's encoding); channels with another encoding are
skipped rather than guessed at.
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
    wanted = None if topics is None else set(topics)
    rec = Recording(path=path)
    channels: dict[int, Channel] = {}
    footer_seen = False
    with path.open("rb") as f:
        try:
            for record in StreamReader(f, record_size_limit=1 << 30).records:
                if isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    _add(rec, channels.get(record.channel_id), record, wanted)
                elif isinstance(record, Metadata):
                    rec.metadata[record.name] = dict(record.metadata)
                elif isinstance(record, Footer):
                    footer_seen = True
        except (McapError, struct.error, ValueError, EOFError) as exc:
            # A torn tail: keep what was read before it.
            rec.error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    rec.torn = not footer_seen
    return rec


def _add(rec: Recording, ch: Channel | None, msg: Message, wanted: set[str] | None) -> None:
    if ch is None or ch.message_encoding != "json":
        return
    if wanted is not None and ch.topic not in wanted:
        return
    try:
        data = json.loads(msg.data)
    except ValueError:
        return  # a message cut by the tear; anything before it stands
    if isinstance(data, dict):
        rec.topics.setdefault(ch.topic, []).append((msg.log_time, data))
