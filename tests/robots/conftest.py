"""Fixtures for the robot tests: one rosbridge emulator per test module on 127.0.0.1,
and the real roslibpy client against it.

roslibpy's Twisted reactor runs in one daemon thread for the whole test process and
cannot be restarted, so no test ever calls ``Ros.terminate()``; each adapter only
closes its own connection. Every adapter a test opens must be closed by its end.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from trialrunner.devices.base import Device
from trialrunner.drivers.rosbridge import RosbridgeRobot
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup

pytest.importorskip("roslibpy", reason="the 'ros' extra is not installed")

REPO = Path(__file__).resolve().parents[2]
SETUP = RosbridgeSetup(halt_service="/arm/halt")
BUSY_HOST_STATE_TIMEOUT_S = 1.0


def params_for(emulator: RosbridgeEmulator, **extra: Any) -> dict[str, Any]:
    s = emulator.setup
    params: dict[str, Any] = {
        "url": emulator.url,
        "command_topic": s.command_topic,
        "command_type": s.command_type,
        "state_topic": s.state_topic,
        "frame_id": s.frame_id,
    }
    if s.halt_service is not None:
        params["halt_service"] = s.halt_service
    params.update(extra)
    return params


@pytest.fixture(scope="module")
def emulator() -> Iterator[RosbridgeEmulator]:
    with RosbridgeEmulator(SETUP) as em:
        yield em


@pytest.fixture(autouse=True)
def no_open_devices(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    opened: list[Device] = []
    real_open = Device.open

    def tracking_open(self: Device) -> None:
        real_open(self)
        opened.append(self)

    monkeypatch.setattr(Device, "open", tracking_open)
    yield
    leaked = [d for d in opened if d.is_open]
    for d in leaked:
        d.close()
    assert not leaked, f"devices left open: {[d.name for d in leaked]}"


@pytest.fixture
def robot_for() -> Iterator[Callable[..., RosbridgeRobot]]:
    """Open a rosbridge adapter on an emulator; closed at the end of the test."""
    robots: list[RosbridgeRobot] = []

    def make(emulator: RosbridgeEmulator, **extra: Any) -> RosbridgeRobot:
        # a loaded CI host can leave the state thread unscheduled for 0.3 s; only the
        # tests about staleness ask for the tight bound, and they pass their own
        extra.setdefault("state_timeout_s", BUSY_HOST_STATE_TIMEOUT_S)
        robot = RosbridgeRobot("robot", params_for(emulator, **extra))
        robots.append(robot)
        robot.open()
        return robot

    yield make
    for r in robots:
        r.close()


def rig_for(emulator: RosbridgeEmulator, path: Path, **robot: Any) -> Path:
    """A robot-in-the-loop rig (rigs/robot-in-the-loop.yaml) pointed at ``emulator``."""
    text = (REPO / "rigs" / "robot-in-the-loop.yaml").read_text()
    text = text.replace("ws://127.0.0.1:9090", emulator.url)
    for key, value in robot.items():
        text = text.replace(
            "    frame_id: base_link\n", f"    frame_id: base_link\n    {key}: {value}\n"
        )
    path.write_text(text)
    return path
