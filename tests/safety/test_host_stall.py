"""A process that is not scheduled stops as ``host_stall``, not as a device fault
(issue 22, item 11), on the live chain: the ATI RDT emulator on 127.0.0.1, the real
driver's reader thread, the monitor and its watchdog thread, the wall clock."""

from __future__ import annotations

import sys
import time

from trialrunner.emulators.faults import apply_fault
from trialrunner.types import StopReason

from .conftest import RdtChain
from .test_halt_and_watchdog import streaming, wait_for


def starve(seconds: float) -> None:
    """Keep every other thread of this process off the CPU for ``seconds``: the
    interpreter does not switch threads while one runs pure Python this long."""
    interval = sys.getswitchinterval()
    sys.setswitchinterval(seconds * 4)
    try:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pass
    finally:
        sys.setswitchinterval(interval)


def test_a_process_that_was_not_scheduled_stops_as_host_stall(rdt: RdtChain) -> None:
    streaming(rdt)
    rdt.monitor.watch(ft=True, capacitance=False)
    assert wait_for(lambda: rdt.monitor.host_stall(rdt.clock.now(), 0.0) is None)
    if rdt.monitor.stopped is not None:  # a loaded machine's own stop before the test's
        rdt.monitor.acknowledge(rdt.monitor.stopped)
    # The box falls silent as the process stalls, so no sample it buffered can reach the
    # reader before the watchdog runs again (which thread runs first after a stall is
    # the scheduler's choice); the stall covers most of the ~1.2 s the data is missing.
    apply_fault(rdt.emulator, "disconnect 1.2")
    starve(0.8)  # longer than stale_ft_s (0.5 s): every F/T detector would fire
    assert wait_for(lambda: rdt.monitor.stopped is not None, 2.0)
    stop = rdt.monitor.stopped
    assert stop is not None and stop.reason is StopReason.HOST_STALL, stop
    assert "not scheduled" in stop.detail and "overloaded" in stop.detail
    assert stop.value is not None and stop.value >= 0.5  # the stall, not the silence
    assert wait_for(lambda: bool(rdt.robot.halts))  # halting is still right (halter thread)


def test_a_sensor_that_stops_on_a_scheduled_host_is_still_the_sensors_fault(
    rdt: RdtChain,
) -> None:
    streaming(rdt)
    rdt.monitor.watch(ft=True, capacitance=False)
    time.sleep(1.2)  # no stall in memory
    apply_fault(rdt.emulator, "disconnect 2")
    assert wait_for(lambda: rdt.monitor.stopped is not None, 3.0)
    stop = rdt.monitor.stopped
    assert stop is not None and stop.reason in (StopReason.FT_FAULT, StopReason.STALE_FT), stop
