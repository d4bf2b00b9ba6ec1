"""The reader side every driver shares: its thread, measured rate, publishing and faults.

A driver owns one ``Reader``: it starts the guarded thread that reads the transport,
counts arrivals for ``measured_rate_hz``, delivers samples so that a failing
subscriber is reported instead of killing the thread, and words every fault as
``"<driver> '<name>': <detail>"``. ``SilenceWatch`` is the "no data for this long"
rule the drivers share: it fires once per outage and re-arms on the next arrival.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Generic, TypeVar

from trialrunner.devices.base import DeviceError
from trialrunner.drivers._common import GuardedThread, RateMeter, publish_guarded, report_guarded

T = TypeVar("T")


class Reader(Generic[T]):
    """One driver's reader thread and how it tells the sensor's subscribers."""

    def __init__(
        self,
        driver: str,
        name: str,
        publish: Callable[[T], None],
        publish_error: Callable[[BaseException], None],
    ) -> None:
        self.who = f"{driver} {name!r}"  # how every message names the device
        self.rate = RateMeter()
        self._thread_name = f"{driver}:{name}"
        self._publish = publish
        self._publish_error = publish_error
        self._thread: GuardedThread | None = None

    def start(self, body: Callable[[threading.Event], None]) -> None:
        self._thread = GuardedThread(self._thread_name, body, self._publish_error)
        self._thread.start()

    def stop(self, wake: Callable[[], None] | None = None) -> None:
        """Stop and join the thread; ``wake`` unblocks a read the timeout would end later."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        thread.stop.set()
        if wake is not None:
            wake()
        thread.join()

    def emit(self, sample: T) -> None:
        publish_guarded(self._publish, self._publish_error, sample)

    def fault(self, detail: str, sep: str = ": ") -> None:
        report_guarded(self._publish_error, DeviceError(f"{self.who}{sep}{detail}"))


class SilenceWatch:
    """Nothing arrived for ``limit_s``: say so once, until something arrives again."""

    def __init__(self, limit_s: float, now: float | None = None) -> None:
        self.limit_s = limit_s
        self.last_ok = time.monotonic() if now is None else now
        self.silent = False

    def arrived(self, now: float) -> None:
        self.last_ok, self.silent = now, False

    def overdue(self, now: float) -> float | None:
        """The silence so far when it first exceeds the limit, else None."""
        quiet = now - self.last_ok
        if self.silent or quiet <= self.limit_s:
            return None
        self.silent = True
        return quiet


def pace(stop: threading.Event, period: float, step: Callable[[], None]) -> None:
    """Call ``step`` every ``period`` s until ``stop``; after falling behind by more than a
    period, start again from now rather than bursting to catch up."""
    next_t = time.monotonic()
    while not stop.is_set():
        step()
        next_t += period
        delay = next_t - time.monotonic()
        if delay < -period:
            next_t = time.monotonic()
        if delay > 0 and stop.wait(delay):
            return
