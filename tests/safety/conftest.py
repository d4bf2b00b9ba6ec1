"""Fixtures of the hazard tests: an ATI RDT emulator and its real driver on 127.0.0.1."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import pytest

from trialrunner.clock import WallClock
from trialrunner.drivers.ati_rdt import AtiRdtSensor
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.engine.params import SensorModel
from trialrunner.engine.streams import Streams
from trialrunner.inputs.protocol.model import SafetySpec, SensorModelSpec
from trialrunner.safety import SafetyMonitor, SafetyWatchdog, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits

from .robots import BenchArm


@dataclass
class RdtChain:
    """Emulator → real RDT driver (its reader thread) → Streams → SafetyMonitor."""

    clock: WallClock
    emulator: AtiRdtEmulator
    sensor: AtiRdtSensor
    monitor: SafetyMonitor
    streams: Streams
    robot: BenchArm


@contextmanager
def rdt_chain(robot: BenchArm, limits: WatchdogLimits | None = None) -> Iterator[RdtChain]:
    clock = WallClock()
    spec = SafetySpec(force_limit_n=10.0, stale_ft_s=0.5)
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(spec), clock, max_speed_m_s=0.1,
        watchdogs=limits or WatchdogLimits(), threaded_halt=True,
    )  # fmt: skip
    streams = Streams(monitor, SensorModel.from_spec(SensorModelSpec()), clock.to_ns)
    with AtiRdtEmulator(rate_hz=1000.0, clock=clock.now) as emu:
        params = {"host": "127.0.0.1", "port": emu.port, "rate_hz": 1000.0}
        with robot, AtiRdtSensor("ft", params, clock) as sensor:
            sensor.subscribe(streams.on_ft)
            sensor.subscribe_errors(streams.on_ft_error)
            with SafetyWatchdog(monitor):
                yield RdtChain(clock, emu, sensor, monitor, streams, robot)
            robot.release.set()
            monitor.close()


@pytest.fixture
def rdt() -> Iterator[RdtChain]:
    with rdt_chain(BenchArm()) as chain:
        yield chain
