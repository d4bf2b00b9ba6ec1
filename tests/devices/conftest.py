"""Fixtures for the device tests: fail any test that leaves a device, bus or thread behind."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Any

import can
import pytest

from trialrunner.devices.base import Device


@pytest.fixture(autouse=True)
def no_leaks(monkeypatch: pytest.MonkeyPatch) -> Iterator[None]:
    opened: list[Device] = []
    buses: list[Any] = []
    real_open = Device.open
    real_bus_init = can.BusABC.__init__

    def tracking_open(self: Device) -> None:
        real_open(self)
        opened.append(self)

    def tracking_bus_init(self: Any, *args: Any, **kwargs: Any) -> None:
        real_bus_init(self, *args, **kwargs)
        buses.append(self)

    monkeypatch.setattr(Device, "open", tracking_open)
    monkeypatch.setattr(can.BusABC, "__init__", tracking_bus_init)
    before = set(threading.enumerate())
    yield
    leaked = [d for d in opened if d.is_open]
    for d in leaked:
        d.close()
    open_buses = [b for b in buses if not getattr(b, "_is_shutdown", True)]
    for b in open_buses:
        b.shutdown()
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        extra = [t for t in threading.enumerate() if t not in before and t.is_alive()]
        if not extra:
            break
        time.sleep(0.01)
    assert not leaked, f"devices left open: {[d.name for d in leaked]}"
    assert not open_buses, f"CAN buses left open: {open_buses}"
    assert not extra, f"threads left running: {[t.name for t in extra]}"
