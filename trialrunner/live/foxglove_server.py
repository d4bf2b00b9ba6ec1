"""The live view: a Foxglove WebSocket server carrying the recording's topics.

Every topic of ``recording.topics`` is advertised with the recording's schema name
and JSON Schema (``foxglove.PoseInFrame`` for ``/ee_pose``, ``foxglove.Log`` for
``/events``, ``trialrunner.*`` for the rest), and each message is sent as the same
JSON bytes the MCAP file holds (unknown values left out, a Foxglove-typed message
with one not sent), stamped with the same log time. So a Foxglove layout
made for recordings works live, and the other way round.

The server (``foxglove-sdk``, the ``live`` extra) buffers ``backlog`` messages per
client and drops the oldest for a client that cannot keep up; in front of it a
``QueuedTap`` keeps even the encoding off the data path and thins the 1 kHz F/T
streams to 100 Hz (``LIVE_VIEW_RATE_CAPS``): a screen shows no more, and the
recording keeps every sample.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from typing import Any

from trialrunner.live.errors import LiveError, require
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.topics import (
    FT,
    TOPICS,
    WELL_KNOWN,
    TopicSpec,
    known_values,
    topic_spec,
)

log = logging.getLogger(__name__)

FLAG = "--foxglove"
DEFAULT_PORT = 8765  # Foxglove's default for a WebSocket data source
SERVER_NAME = "trialrunner"
DEFAULT_BACKLOG = 1024  # messages per client (≈1 s of a session)
# a screen shows no more than this of the 1 kHz F/T stream (the recording has them all)
LIVE_VIEW_RATE_CAPS = {FT: 100.0}


def recorded_bytes(topic: str, message: Mapping[str, Any]) -> bytes | None:
    """The bytes the recording holds for ``message``, by the rule of ``topics.py``: an
    unknown value (None, NaN) is left out, and a message on a Foxglove topic with one
    is not written at all (None here)."""
    data = encode_message(message)
    if b"null" not in data:
        return data
    cleaned, unknown = known_values(message)
    if not unknown:
        return data  # the text "null" inside a string
    if topic in WELL_KNOWN:
        return None
    return encode_message(cleaned)


class FoxgloveServer:
    """A ``LiveOutput``: serves ``ws://host:port`` with one channel per topic."""

    def __init__(
        self,
        host: str,
        port: int,
        to_ns: Callable[[float], int],
        *,
        backlog: int = DEFAULT_BACKLOG,
    ) -> None:
        foxglove = require("foxglove", "live", FLAG)
        self._foxglove = foxglove
        self._to_ns = to_ns
        self._context = foxglove.Context()  # our own: channels reach only this server
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME,
                host=host,
                port=port,
                context=self._context,
                message_backlog_size=backlog,
            )
        except RuntimeError as exc:  # FoxgloveError: bind failed (in use, bad host)
            raise LiveError(f"{FLAG} {host}:{port}: cannot serve: {exc}") from None
        self.host = host
        self._channels: dict[str, Any] = {}
        self._unknown: set[str] = set()
        for topic, spec in TOPICS.items():
            self._channels[topic] = self._channel(topic, spec)

    @property
    def port(self) -> int:
        """The port listened on (the one asked for, or the one chosen for port 0)."""
        port: int = self._server.port
        return port

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def _channel(self, topic: str, spec: TopicSpec) -> Any:
        schema = self._foxglove.Schema(
            name=spec.schema_name,
            encoding="jsonschema",
            data=encode_message(spec.json_schema),
        )
        return self._foxglove.Channel(
            topic, schema=schema, message_encoding="json", context=self._context
        )

    def handle(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            spec = topic_spec(topic)  # a /sim/<name> topic, advertised when first seen
            if spec is None:
                if topic not in self._unknown:
                    self._unknown.add(topic)
                    log.warning("live view: %s is not a recording topic; not served", topic)
                return
            channel = self._channels[topic] = self._channel(topic, spec)
        if not channel.has_sinks():  # a topic no viewer subscribed to is not even encoded
            return
        data = recorded_bytes(topic, message)
        if data is not None:
            channel.log(data, log_time=self._to_ns(t))

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
