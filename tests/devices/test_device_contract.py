"""One contract, two targets: each driver against its emulator, or against the lab's device.

By default every check runs on the emulator. In the lab, point a variable at the
real device and the same checks run on it (nothing is skipped either way):
``TRIALRUNNER_TOUCHBOARD=/dev/ttyACM0``, ``TRIALRUNNER_ATI_RDT=192.168.1.1`` with
``TRIALRUNNER_ATI_RDT_COUNTS=1000000,1000000``, ``TRIALRUNNER_ATI_CAN=socketcan:can0``,
``TRIALRUNNER_NETFT_CAN=socketcan:can0:0x1b0``.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from typing import Any

import pytest
from devwait import wait_for

from trialrunner.devices.base import StreamingSensor
from trialrunner.drivers.ati_can import AtiNetCanSensor
from trialrunner.drivers.ati_rdt import AtiRdtSensor
from trialrunner.drivers.netft_can import NetFtCanSensor
from trialrunner.drivers.touchboard import TouchBoardSensor
from trialrunner.emulators.ati_can import AtiCanEmulator
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.netft_can import NetFtCanEmulator
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.types import CapacitanceFrame, ForceSample

Factory = Callable[[], StreamingSensor[Any]]


@contextmanager
def touchboard() -> Iterator[Factory]:
    port = os.environ.get("TRIALRUNNER_TOUCHBOARD")
    with ExitStack() as stack:
        if port is None:
            port = stack.enter_context(TouchBoardEmulator(rate_hz=100)).port
        yield lambda: TouchBoardSensor("capacitive", {"port": port}, None)


@contextmanager
def ati_rdt() -> Iterator[Factory]:
    target = os.environ.get("TRIALRUNNER_ATI_RDT")
    counts = os.environ.get("TRIALRUNNER_ATI_RDT_COUNTS", "1000000,1000000").split(",")
    with ExitStack() as stack:
        if target is None:
            target = stack.enter_context(AtiRdtEmulator()).address
        host, _, port = target.partition(":")
        params: dict[str, Any] = {"host": host, "counts_per_force": float(counts[0]),
                                  "counts_per_torque": float(counts[1])}  # fmt: skip
        if port:
            params["port"] = int(port)
        yield lambda: AtiRdtSensor("force_torque", params, None)


@contextmanager
def ati_can() -> Iterator[Factory]:
    target = os.environ.get("TRIALRUNNER_ATI_CAN")
    with ExitStack() as stack:
        if target is None:
            stack.enter_context(AtiCanEmulator(channel="contract"))
            target = "virtual:contract"
        interface, _, channel = target.partition(":")
        params = {"interface": interface, "channel": channel}
        yield lambda: AtiNetCanSensor("force_torque", params, None)


@contextmanager
def netft_can() -> Iterator[Factory]:
    target = os.environ.get("TRIALRUNNER_NETFT_CAN")  # INTERFACE:CHANNEL:BASE_ID
    with ExitStack() as stack:
        if target is None:
            stack.enter_context(NetFtCanEmulator(channel="contract-netft", base_id=0x1B0))
            target = "virtual:contract-netft:0x1b0"
        interface, channel, base = target.split(":")
        params = {"interface": interface, "channel": channel, "base_id": int(base, 0),
                  "counts_per_force": 1e6, "counts_per_torque": 1e6}  # fmt: skip
        yield lambda: NetFtCanSensor("force_torque", params, None)


TARGETS = {"touchboard": touchboard, "ati-rdt": ati_rdt, "ati-can": ati_can,
           "netft-can": netft_can}  # fmt: skip


@pytest.mark.parametrize("name", sorted(TARGETS))
def test_contract(name: str) -> None:
    with TARGETS[name]() as make:
        sensor = make()
        samples: list[Any] = []
        errors: list[BaseException] = []
        sensor.subscribe(samples.append)
        sensor.subscribe_errors(errors.append)
        sensor.open()
        try:
            assert wait_for(lambda: len(samples) >= 20)
            time.sleep(0.3)
            rate = getattr(sensor, "measured_rate_hz", 0.0)
        finally:
            sensor.close()
        sensor.close()  # idempotent
        n = len(samples)
        time.sleep(0.05)
        assert len(samples) == n  # nothing after close
        sensor.open()  # and it reopens
        try:
            assert wait_for(lambda: len(samples) > n)
        finally:
            sensor.close()
    assert not errors
    assert (
        0.5 * sensor.nominal_rate_hz < rate < 1.5 * sensor.nominal_rate_hz or name == "touchboard"
    )
    ts = [s.t for s in samples]
    assert ts[:n] == sorted(ts[:n])
    for s in samples:
        if isinstance(s, CapacitanceFrame):
            assert 0 <= s.raw_counts <= 1023 and len(s.channels) == 13
        else:
            assert isinstance(s, ForceSample)
            assert all(math.isfinite(v) and abs(v) < 2000 for v in (*s.force, *s.torque))
