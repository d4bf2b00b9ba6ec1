"""Writing small MCAP fixtures with the stock ``mcap`` Writer, per the topic contract.

The analysis must read what the recorder writes; until the recorder lands these
fixtures follow the contract of issue 4 (JSON messages, jsonschema schemas,
``foxglove.PoseInFrame`` on ``/ee_pose``, ``foxglove.Log`` on ``/events``).
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

SCHEMA_NAMES = {"/ee_pose": "foxglove.PoseInFrame", "/events": "foxglove.Log"}
Message = tuple[str, int, dict[str, Any]]


def pose_msg(t_ns: int, x: float, y: float, z: float) -> dict[str, Any]:
    return {
        "timestamp": {"sec": t_ns // 1_000_000_000, "nsec": t_ns % 1_000_000_000},
        "frame_id": "torso_lift_link",
        "pose": {
            "position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
        },
    }


def write_mcap(
    path: Path,
    messages: Iterable[Message],
    metadata: dict[str, dict[str, str]] | None = None,
    chunk_size: int = 16 * 1024,  # small chunks, as a recorder flushing each second makes
    compression: CompressionType = CompressionType.ZSTD,
    use_chunking: bool = True,
) -> None:
    """Write ``messages`` (topic, log_time_ns, payload) in the given order."""
    with path.open("wb") as f:
        w = Writer(f, chunk_size=chunk_size, compression=compression, use_chunking=use_chunking)
        w.start(profile="", library="trialrunner-tests")
        channels: dict[str, int] = {}
        for topic, t, payload in messages:
            if topic not in channels:
                name = SCHEMA_NAMES.get(topic, "trialrunner" + topic.replace("/", "."))
                sid = w.register_schema(name, "jsonschema", json.dumps({"type": "object"}).encode())
                channels[topic] = w.register_channel(topic, "json", sid)
            w.add_message(channels[topic], t, json.dumps(payload).encode(), t)
        for name, data in (metadata or {}).items():
            w.add_metadata(name, data)
        w.finish()


def tear(path: Path, keep_fraction: float) -> None:
    """Cut the file as a kill would: keep only its first part (no summary, no footer)."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep_fraction)])


def write_with_recorder(
    path: Path,
    messages: Iterable[Message],
    metadata: dict[str, dict[str, str]] | None = None,
    attachments: tuple[tuple[str, str, bytes], ...] = (),
) -> None:
    """Write ``messages`` through the project's own ``McapRecorder`` (the real format)."""
    from trialrunner.recording.mcap_recorder import McapRecorder

    msgs = list(messages)
    t0 = min(t for _, t, _ in msgs)
    with McapRecorder(
        path,
        to_ns=lambda t: t0 + round(t * 1e9),
        metadata=metadata or {},
        attachments=attachments,
        max_wait_s=10.0,
    ) as rec:
        for topic, t, payload in msgs:
            rec.write(topic, (t - t0) * 1e-9, payload)
