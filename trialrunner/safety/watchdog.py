"""The safety watchdog: a thread independent of the control loop.

The engine's loop checks sensor freshness every tick, but a loop blocked in
``move_to`` or ``pose()`` checks nothing. This thread does, every ``period_s`` of
real time: sensor freshness (stale F/T, stale capacitance), the robot's state
freshness (adapters that stamp their state), the control loop's own liveness (no
tick for longer than ``watchdogs.control_overrun_s`` while an attempt runs) and a
halt that hangs; and its own schedule: a gap in its runs longer than
``monitor.HOST_STALL_S`` means this process was not scheduled (an overloaded
machine), and a detector of missing data that fires then records ``host_stall``
instead of blaming the device. It only trips the monitor (which never blocks), so
it cannot be blocked by what it watches. It runs on real-time sessions; a dry run's
simulated clock has no real time to watch (the loop's own checks run there).
"""

from __future__ import annotations

import logging
import threading
import time

from trialrunner.safety.monitor import SafetyMonitor

log = logging.getLogger(__name__)
PERIOD_S = 0.005


class SafetyWatchdog:
    def __init__(self, monitor: SafetyMonitor, period_s: float = PERIOD_S) -> None:
        self.monitor = monitor
        self.period_s = period_s
        self.checks = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="safety-watchdog", daemon=True)

    def start(self) -> SafetyWatchdog:
        self._thread.start()
        return self

    def _run(self) -> None:
        monitor = self.monitor
        while not self._stop.wait(self.period_s):
            try:
                monitor.scheduled(monitor.now())  # first: its own gap says the host stalled
                monitor.check_watchdogs(monitor.now())
                monitor.check_liveness(time.monotonic())
            except Exception:  # the watchdog must outlive any one bad check
                log.exception("safety watchdog check failed")
            self.checks += 1

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(1.0)

    def __enter__(self) -> SafetyWatchdog:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
