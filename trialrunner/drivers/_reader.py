"""The reader side every driver shares: its thread, measured rate, publishing and faults.

A driver owns one ``Reader``: it starts the thread that reads the transport (nothing
it raises escapes: it becomes a ``DeviceError`` for the error subscribers),
counts arrivals for ``measured_rate_hz``, delivers samples so that a failing
subscriber is reported instead of killing the thread, and words every fault as
``"<driver> '<name>': <detail>"``. ``SilenceWatch`` is the "no data for this long"
rule the drivers share: it fires once per outage and re-arms on the next arrival.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable
from typing import Generic, TypeVar

from trialrunner.devices.base import DeviceError

T = TypeVar("T")


class RateMeter:
    """Measured sample rate over the last ``window`` arrivals (Hz; 0 until two)."""

    def __init__(self, window: int = 100) -> None:
        self._times: deque[float] = deque(maxlen=window)

    def tick(self, t: float) -> None:
        self._times.append(t)

    def reset(self) -> None:
        self._times.clear()

    @property
    def rate_hz(self) -> float:
        times = self._times  # appended by the reader; a snapshot is enough
        if len(times) < 2:
            return 0.0
        span = times[-1] - times[0]
        return (len(times) - 1) / span if span > 0 else 0.0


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
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.first_data = threading.Event()  # set by the driver when data first arrives

    def start(self, body: Callable[[threading.Event], None]) -> None:
        """Run ``body(stop)`` on a daemon thread; whatever it raises becomes a fault."""
        self.first_data.clear()
        self._stop = stop = threading.Event()
        self._thread = threading.Thread(
            target=self._guarded, args=(body, stop), name=self._thread_name, daemon=True
        )
        self._thread.start()

    def _guarded(self, body: Callable[[threading.Event], None], stop: threading.Event) -> None:
        try:
            body(stop)
        except Exception as exc:  # the thread's last resort: report, never escape
            self._report(exc if isinstance(exc, DeviceError) else DeviceError(repr(exc)))

    def await_first(self, timeout: float) -> bool:
        """False if no data came within ``timeout`` s (0: do not wait)."""
        return timeout <= 0 or self.first_data.wait(timeout)

    def stop(self, wake: Callable[[], None] | None = None, timeout: float = 2.0) -> None:
        """Stop and join the thread; ``wake`` unblocks a read the timeout would end later."""
        thread, self._thread = self._thread, None
        if thread is None:
            return
        self._stop.set()
        if wake is not None:
            wake()
        if thread is not threading.current_thread():  # a thread cannot join itself
            thread.join(timeout)
        if thread.is_alive():
            raise DeviceError(f"thread {thread.name!r} did not stop within {timeout} s")

    def emit(self, sample: T) -> None:
        """Deliver a sample; a subscriber that raises is reported, not let kill the reader."""
        try:
            self._publish(sample)
        except Exception as exc:
            self._report(DeviceError(f"a subscriber failed on a sample: {exc!r}"))

    def fault(self, detail: str, sep: str = ": ") -> None:
        self._report(DeviceError(f"{self.who}{sep}{detail}"))

    def _report(self, error: BaseException) -> None:
        # an error subscriber that raises has nobody left to tell, and the reader must go on
        with contextlib.suppress(Exception):
            self._publish_error(error)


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
