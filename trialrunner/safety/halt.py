"""The halt: bounded, retried and escalated, and never blocking the thread that trips.

``RobotAdapter.halt`` must stop all motion and never raise, but a real adapter can
fail (returns the exception) or hang (a dead connection). A halt that failed must
not be silent: after ``halt_retries`` failed retries (or as soon as one has not
returned within ``halt_timeout_s``) the monitor escalates the latched stop to
``halt_failed``, the console tells the operator to use the hardware emergency stop,
and the record says so.

* ``ThreadedHalter`` (live sessions, rehearsals: real time): the tripping thread,
  often a sensor's reader thread, only hands the request to the halter's own
  thread, so a hanging ``halt()`` never blocks the data path. The safety watchdog
  calls ``check`` to notice a halt that hangs; retries of a hung halt run on fresh
  threads.
* ``InlineHalter`` (dry runs: the simulated clock): halts in the calling thread, so
  a dry run stays deterministic; failures are retried and escalated the same way.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

from trialrunner.devices.base import RobotAdapter

log = logging.getLogger(__name__)

HaltFailed = Callable[[str], None]  # escalation: the monitor latches halt_failed
RETRY_PAUSE_S = 0.005


class Halter(ABC):
    def __init__(self, robot: RobotAdapter, retries: int, on_failed: HaltFailed) -> None:
        self.robot = robot
        self.retries = retries
        self.on_failed = on_failed
        self.errors: list[Exception] = []  # every halt error, for the record
        # called before each halt reaches the adapter (the monitor: let an admitted
        # setpoint's send finish first, so the halt arrives after it)
        self.before_halt: Callable[[], None] = lambda: None

    @abstractmethod
    def halt(self) -> None:
        """Stop the robot now (asynchronously for ``ThreadedHalter``)."""

    def check(self, now_mono: float) -> None:
        """Called by the watchdog thread: notice a halt that hangs."""

    def settled(self, timeout_s: float, until: Callable[[], bool] = lambda: False) -> bool:
        """Wait until no halt is in progress (done, or failed and escalated) or
        ``until()``; False if one still runs after ``timeout_s``. A halt finishes
        before the stop it serves is acknowledged and before anything reconnects."""
        return True

    def close(self) -> None:
        """Stop the halter's thread, if any."""

    def _halt_with_retries(self) -> bool:
        """Halt, retrying a halt that returns an error; escalate when all fail."""
        error: Exception | None = None
        for attempt in range(self.retries + 1):
            self.before_halt()
            error = self.robot.halt()
            if error is None:
                return True
            self.errors.append(error)
            log.error("halt attempt %d of %d failed: %r", attempt + 1, self.retries + 1, error)
            if attempt < self.retries:
                time.sleep(RETRY_PAUSE_S)
        self.on_failed(f"halt failed {self.retries + 1} times: {error!r}")
        return False


class InlineHalter(Halter):
    def halt(self) -> None:
        self._halt_with_retries()


class ThreadedHalter(Halter):
    def __init__(
        self, robot: RobotAdapter, retries: int, on_failed: HaltFailed, timeout_s: float
    ) -> None:
        super().__init__(robot, retries, on_failed)
        self.timeout_s = timeout_s
        # each request names the robot's connection it was made on (None: close)
        self._requests: queue.SimpleQueue[int | None] = queue.SimpleQueue()  # fast wake-up
        self._pending = 0  # requests not yet taken by the halter's thread
        self._count_lock = threading.Lock()
        self._busy_link = 0  # the connection of the halt in progress
        self._busy_since: float | None = None  # monotonic start of the halt in progress
        self._hung_retries = 0
        self._escalated = False
        self._thread = threading.Thread(target=self._run, name="safety-halt", daemon=True)
        self._thread.start()

    def halt(self) -> None:
        with self._count_lock:  # held for an increment only
            self._pending += 1
        self._requests.put(_link(self.robot))
        time.sleep(0)  # let the halter's thread take the GIL now, not after this sample

    def _run(self) -> None:
        while (link := self._requests.get()) is not None:
            taken = 1
            while not self._requests.empty():  # coalesce: one halt covers every request
                next_link = self._requests.get_nowait()
                if next_link is None:
                    return
                link, taken = next_link, taken + 1
            if link != _link(self.robot):
                # a halt belongs to the connection it was issued on: that one is gone
                log.info("halt of a closed robot connection dropped (reopened since)")
                self._taken(taken)
                continue
            self._busy_link = link
            self._busy_since = time.monotonic()
            self._taken(taken)
            ok = self._halt_with_retries()
            self._busy_since = None
            if ok:
                self._hung_retries = 0
                self._escalated = False

    def _taken(self, n: int) -> None:
        with self._count_lock:
            self._pending -= n

    def settled(self, timeout_s: float, until: Callable[[], bool] = lambda: False) -> bool:
        deadline = time.monotonic() + timeout_s
        while self._pending > 0 or self._busy_since is not None:
            if until():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.002)
        return True

    def check(self, now_mono: float) -> None:
        started = self._busy_since
        if started is None or now_mono - started <= self.timeout_s:
            return
        if self._busy_link != _link(self.robot):
            # the connection this halt was issued on was closed and reopened: its
            # failure was recorded then; it is not the new link's halt hanging
            self._busy_since = None
            return
        if not self._escalated:
            self._escalated = True
            waited = now_mono - started
            self.on_failed(f"halt did not return within {waited:.3f} s (it hangs)")
        if self._hung_retries < self.retries:  # retry on a fresh thread: the first is stuck
            self._hung_retries += 1
            self._busy_since = now_mono
            threading.Thread(target=self._retry, name="safety-halt-retry", daemon=True).start()

    def _retry(self) -> None:
        if self._busy_link != _link(self.robot):
            return  # its connection is gone: never retried against a new one
        error = self.robot.halt()
        if error is not None:
            self.errors.append(error)
        else:
            self._busy_since = None  # this retry stopped it (the stuck call may never return)

    def close(self) -> None:
        self._requests.put(None)
        self._thread.join(0.5)  # a halt that hangs keeps its (daemon) thread: do not wait


def _link(robot: RobotAdapter) -> int:
    """Which connection of ``robot`` is open now (``Device.opens``)."""
    return robot.opens
