"""A viewer that connects late, a viewer that vanishes, a viewer that is refused."""

from __future__ import annotations

import logging
import socket
import struct
import time
from collections.abc import Iterator

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.live.fgclient import FoxgloveClient
from trialrunner.live.foxglove_server import FoxgloveServer, recorded_bytes
from trialrunner.live.scene import entity, frame_transform, scene_update

T0 = 1_700_000_000_000_000_000


def to_ns(t: float) -> int:
    return T0 + round(t * 1e9)


@pytest.fixture
def server() -> Iterator[FoxgloveServer]:
    srv = FoxgloveServer("127.0.0.1", 0, to_ns)
    yield srv
    srv.close()


START = {"marker": "start", "index": 1, "attempt": 1, "spec": {"safety": {"force_limit_n": 7.0}}}
SAFETY = {"state": "armed", "index": 1, "attempt": 1, "stop_reason": "", "stop_detail": "",
          "force_limit_n": 7.0, "stale_ft_s": 0.1, "stale_capacitance_s": 0.25,
          "max_z_step_m": 0.02}  # fmt: skip


def test_a_late_viewer_gets_the_trial_the_safety_state_and_the_scene(
    server: FoxgloveServer,
) -> None:
    old_tool = frame_transform(to_ns(0.1), "base", "tool", (0.1, 0.0, 0.5))
    new_tool = frame_transform(to_ns(0.2), "base", "tool", (0.2, 0.0, 0.5))
    arm = entity(to_ns(0.0), "participant", "forearm")
    sleeve_1 = entity(to_ns(0.1), "participant", "sleeve")
    sleeve_2 = entity(to_ns(0.2), "participant", "sleeve")
    sent = [
        ("/trial", 0.0, START),
        ("/safety", 0.0, SAFETY),
        ("/tf", 0.1, old_tool),
        ("/tf", 0.2, new_tool),
        ("/scene", 0.0, scene_update(arm, sleeve_1, clear_ns=to_ns(0.0))),
        ("/scene", 0.2, scene_update(sleeve_2)),
    ]
    for topic, t, message in sent:  # before any viewer is connected
        server.handle(topic, t, message)
    with FoxgloveClient.connect(server.port) as client:
        assert client.wait_for(lambda: "/scene" in client.topics(), timeout=10)
        client.subscribe("/trial", "/safety", "/tf", "/scene")
        assert client.wait_for(lambda: len(client.received("/scene")) >= 2, timeout=10)
        client.pump(0.3)
        (trial,) = client.received("/trial")
        assert trial.payload == recorded_bytes("/trial", START) and trial.log_time == to_ns(0)
        (safety,) = client.received("/safety")
        assert safety.json()["force_limit_n"] == 7.0
        (tool,) = client.received("/tf")  # the last transform of the frame, not every one
        assert tool.json() == new_tool and tool.log_time == to_ns(0.2)
        entities = [e for m in client.received("/scene") for e in m.json()["entities"]]
        assert sorted((e["id"], e["timestamp"]["nsec"]) for e in entities) == [
            ("forearm", 0), ("sleeve", 200_000_000)]  # fmt: skip


class _Collect(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


def test_an_abrupt_disconnect_is_logged_not_shown(server: FoxgloveServer) -> None:
    """What reaches the root logger's handlers (the terminal, by default only WARNING
    and above) of a viewer killed mid-session: INFO records only."""
    root = logging.getLogger()
    seen = _Collect()
    root.addHandler(seen)
    level = root.level
    root.setLevel(logging.INFO)
    try:
        _kill_a_viewer(server)
    finally:
        root.removeHandler(seen)
        root.setLevel(level)
    assert server.stats.connection_errors >= 1
    sdk = [r for r in seen.records if "foxglove-sdk" in r.getMessage()]
    assert any("reset" in r.getMessage().lower() for r in sdk)
    assert all(r.levelno == logging.INFO for r in sdk)
    assert not [r for r in seen.records if r.levelno >= logging.WARNING]


def _kill_a_viewer(server: FoxgloveServer) -> None:
    with FoxgloveClient.connect(server.port) as client:
        assert client.wait_for(lambda: "/ft" in client.topics(), timeout=10)
        client.subscribe("/ft")
        time.sleep(0.2)
        raw = client.ws.socket
        raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        raw.close()  # RST: the "Connection reset by peer" of a killed viewer
        for i in range(200):
            server.handle("/ft", i * 0.001, {"fx": 0.0, "fy": 0.0, "fz": 1.0, "tx": 0.0,
                                             "ty": 0.0, "tz": 0.0})  # fmt: skip
        deadline = time.monotonic() + 5
        while server.stats.connection_errors == 0 and time.monotonic() < deadline:
            time.sleep(0.05)


def test_a_websocket_v1_only_viewer_is_refused_and_counted(server: FoxgloveServer) -> None:
    with pytest.raises(InvalidStatus) as refused:
        connect(f"ws://127.0.0.1:{server.port}", subprotocols=["foxglove.websocket.v1"])
    assert refused.value.response.status_code == 400
    deadline = time.monotonic() + 5
    while server.stats.refused == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert server.stats.refused == 1


def test_a_viewer_that_cannot_keep_up_is_reported_and_counted() -> None:
    """The SDK drops the oldest messages of a viewer whose outbox is full and says so
    (at most once per 30 s per process: this is the only test here that fills one)."""
    srv = FoxgloveServer("127.0.0.1", 0, to_ns, backlog=4)
    try:
        with FoxgloveClient.connect(srv.port) as client:
            assert client.wait_for(lambda: "/ft" in client.topics(), timeout=10)
            client.subscribe("/ft")
            time.sleep(0.3)  # subscribed; from now on the client reads nothing
            wrench = {"fx": 0.0, "fy": 0.0, "fz": 1.0, "tx": 0.0, "ty": 0.0, "tz": 0.0,
                      "raw": {"note": "x" * 60_000}}  # fmt: skip
            deadline = time.monotonic() + 10
            i = 0
            while srv.stats.slow_client_reports == 0 and time.monotonic() < deadline:
                srv.handle("/ft", i * 0.001, wrench)
                i += 1
            assert srv.stats.slow_client_reports >= 1
    finally:
        srv.close()
