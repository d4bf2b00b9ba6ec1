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

A viewer that connects late still sees where the session is: the last ``/trial``
and ``/safety`` messages, the last transform of each frame (``/tf``) and the last
state of each 3D entity (``/scene``) are kept, and sent again when a viewer
subscribes to their topic (the SDK can only send to every subscriber of a channel,
so one already subscribed gets a copy of a message it has: same bytes, same time).

foxglove-sdk reports through Python ``logging`` (loggers ``foxglove.*``). Its
per-connection noise (a viewer closed abruptly: "Connection reset", "Broken pipe")
goes to this module's logger at INFO, not to the operator's terminal; a viewer that
cannot keep up ("outbox for client … full": the SDK drops its oldest messages; it
says so at most every 30 s) is counted (``slow_client_reports``) and logged as a
warning. The SDK only speaks subprotocol ``foxglove.sdk.v1``: a viewer offering
only ``foxglove.websocket.v1`` is refused (HTTP 400); see docs/live.md.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from trialrunner.live.errors import LiveError, require
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.topics import (
    FT,
    SAFETY,
    SCENE,
    TF,
    TOPICS,
    TRIAL,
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
SDK_LOGGER = "foxglove"
# what the SDK logs when a viewer's connection ends badly: not the operator's concern
_CONNECTION_NOISE = (
    "connection reset",
    "broken pipe",
    "error receiving from client",
    "error sending",
    "connection closed",
    "os error",
)
_SLOW_CLIENT = "outbox for client"


@dataclass
class ServerStats:
    """What the SDK reported of its viewers during the session."""

    slow_client_reports: int = 0  # "outbox … full": a viewer lost messages (≤ 1 per 30 s)
    connection_errors: int = 0  # a viewer's connection ended abruptly
    refused: int = 0  # a handshake failed (e.g. no foxglove.sdk.v1 offered)


class _SdkLogRouter(logging.Handler):
    """Takes foxglove-sdk's log records (they no longer reach the root logger) and
    re-logs them on this module's logger: connection noise at INFO, a slow viewer as
    a warning, anything else at its own level; and counts them."""

    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.stats = ServerStats()

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        lower = text.lower()
        level = record.levelno
        if _SLOW_CLIENT in lower:
            self.stats.slow_client_reports += 1
            log.warning(
                "live view: a viewer cannot keep up; the server drops its oldest "
                "messages (the recording has them all): %s",
                text,
            )
            return
        if "handshake failed" in lower:
            self.stats.refused += 1
            log.warning(
                "live view: a viewer was refused (%s); Foxglove connects with "
                "subprotocol foxglove.sdk.v1, see docs/live.md",
                text,
            )
            return
        if any(noise in lower for noise in _CONNECTION_NOISE):
            self.stats.connection_errors += 1
            level = logging.INFO
        log.log(level, "foxglove-sdk (%s): %s", record.name, text)


_ROUTER_LOCK = threading.Lock()
_router: _SdkLogRouter | None = None


def sdk_log_router() -> _SdkLogRouter:
    """Route the SDK's logging through ``_SdkLogRouter`` (once per process). INFO is
    enabled on its loggers so the slow-viewer report reaches us; it is not shown."""
    global _router
    with _ROUTER_LOCK:
        if _router is None:
            _router = _SdkLogRouter()
            sdk = logging.getLogger(SDK_LOGGER)
            sdk.setLevel(logging.INFO)
            sdk.propagate = False
            sdk.addHandler(_router)
        return _router


class Latch:
    """The messages a late viewer needs, by topic: the last of ``/trial`` and
    ``/safety``, the last per frame of ``/tf``, the last per entity of ``/scene``."""

    def __init__(self) -> None:
        self._lock = threading.Lock()  # the tap thread keeps, the SDK's thread replays
        self._kept: dict[str, dict[str, tuple[bytes, int]]] = {
            TRIAL: {},
            SAFETY: {},
            TF: {},
            SCENE: {},
        }

    def keep(self, topic: str, message: Mapping[str, Any], data: bytes, log_time: int) -> None:
        kept = self._kept.get(topic)
        if kept is None:
            return
        with self._lock:
            if topic == TF:
                kept[str(message.get("child_frame_id"))] = (data, log_time)
            elif topic == SCENE:
                if message.get("deletions"):
                    kept.clear()  # a new attempt's scene
                for item in message.get("entities", []):
                    one = {"deletions": [], "entities": [item]}
                    kept[str(item.get("id"))] = (encode_message(one), log_time)
            else:
                kept[""] = (data, log_time)

    def replay(self, topic: str) -> list[tuple[bytes, int]]:
        with self._lock:
            return sorted(self._kept.get(topic, {}).values(), key=lambda kept: kept[1])


class _Listener:
    """The SDK's server listener: a new subscription gets the latched messages."""

    def __init__(self, server: FoxgloveServer) -> None:
        self._server = server

    def on_subscribe(self, client: Any, channel: Any) -> None:
        self._server.replay(channel.topic)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        return None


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
        self._router = sdk_log_router()
        self._stats_at_start = ServerStats(**vars(self._router.stats))
        self.latch = Latch()
        self._channels: dict[str, Any] = {}
        self._context = foxglove.Context()  # our own: channels reach only this server
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME,
                host=host,
                port=port,
                context=self._context,
                message_backlog_size=backlog,
                server_listener=_Listener(self),
            )
        except RuntimeError as exc:  # FoxgloveError: bind failed (in use, bad host)
            raise LiveError(f"{FLAG} {host}:{port}: cannot serve: {exc}") from None
        self.host = host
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
        latched = topic in (TRIAL, SAFETY, TF, SCENE)
        if not latched and not channel.has_sinks():  # not even encoded for no viewer
            return
        data = recorded_bytes(topic, message)
        if data is None:
            return
        log_time = self._to_ns(t)
        if latched:
            self.latch.keep(topic, message, data, log_time)
        channel.log(data, log_time=log_time)

    def replay(self, topic: str) -> None:
        """Send ``topic``'s latched messages again (a viewer just subscribed to it)."""
        channel = self._channels.get(topic)
        if channel is None:
            return
        for data, log_time in self.latch.replay(topic):
            channel.log(data, log_time=log_time)

    @property
    def stats(self) -> ServerStats:
        """What the SDK reported since this server started."""
        now, start = vars(self._router.stats), vars(self._stats_at_start)
        return ServerStats(**{k: now[k] - start[k] for k in now})

    def close(self) -> None:
        for channel in self._channels.values():
            channel.close()
        self._server.stop()
        stats = self.stats
        if stats.slow_client_reports:
            log.warning(
                "live view: the server dropped messages for a slow viewer "
                "(%d report(s)); the recording has them all",
                stats.slow_client_reports,
            )
        log.info("live view closed: %s", json.dumps(vars(stats)))
