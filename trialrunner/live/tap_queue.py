"""A record tap that never blocks: a bounded queue and a thread of its own.

A record tap is called on the data path, right after a message is written (on a
driver's reader thread live, on the simulated clock in a dry run). Whatever a live
output does with a message (encode it, hand it to a network library) happens on this
queue's thread instead; the caller only enqueues. When the queue is full the new
message is dropped and counted: a slow or stalled viewer loses messages, the session
never waits for it. The thread also never holds the interpreter lock for long: it
pauses every 0.2 ms of work, so a driver's reader thread (the force check) does not
wait for it.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Collection, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

log = logging.getLogger(__name__)

DEFAULT_CAPACITY = 8192  # ~5 s of a live session's messages (≈1.3 k/s)
HOLD_S = 0.0002  # the longest this thread works before it sleeps ...
PAUSE_S = 0.00005  # ... this long, so the data path's threads get the GIL at once

_STOP = object()  # the sentinel that ends the thread


class LiveOutput(Protocol):
    """What a queued tap feeds, on its own thread."""

    def handle(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        """Send one message."""

    def close(self) -> None:
        """Release the output (stop the server, close the outlets)."""


@dataclass(frozen=True, slots=True)
class TapStats:
    accepted: int
    dropped: int
    sent: int
    errors: int
    thinned: int = 0


class QueuedTap:
    """``tap(topic, t, message)`` is a ``RecordTap``; ``output.handle`` runs on a thread.

    ``topics`` limits it to the topics the output uses (the others are not queued);
    ``rate_caps`` thins each topic it names to about that rate, on session time (the
    1 kHz F/T streams, for a viewer).
    A message the output fails on is logged (once per kind of error) and counted, and the tap
    goes on; ``close()`` sends what is queued, then closes the output.
    """

    def __init__(
        self,
        name: str,
        output: LiveOutput,
        *,
        capacity: int = DEFAULT_CAPACITY,
        topics: Collection[str] | None = None,
        rate_caps: Mapping[str, float] | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError("capacity must be at least 1")
        self.name = name
        self.output = output
        self._topics = None if topics is None else frozenset(topics)  # None: every topic
        # a capped topic is thinned on session time; 0.9: a stream at its cap passes whole
        self._min_gap = {topic: 0.9 / hz for topic, hz in (rate_caps or {}).items()}
        self._last_t: dict[str, float] = {}
        self._thinned = 0
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=capacity)
        # taps are called from several reader threads: the counts change under a lock
        # that is held for an increment only
        self._count_lock = threading.Lock()
        self._accepted = 0
        self._dropped = 0
        self._sent = 0  # the thread only
        self._errors = 0  # the thread only
        self._logged: set[str] = set()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=f"live-{name}", daemon=True)
        self._thread.start()

    def __call__(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if self._closed or (self._topics is not None and topic not in self._topics):
            return
        gap = self._min_gap.get(topic)
        if gap is not None:
            last = self._last_t.get(topic)
            if last is not None and 0.0 <= t - last < gap:
                self._thinned += 1  # (approximate with several callers: only a statistic)
                return
            self._last_t[topic] = t
        try:
            self._queue.put_nowait((topic, t, message))
        except queue.Full:
            with self._count_lock:
                self._dropped += 1
            return
        with self._count_lock:
            self._accepted += 1

    def opening_records(self) -> list[tuple[str, dict[str, Any]]]:
        """What the output wants at the start of each recording (``Taps.opening_records``)."""
        records = getattr(self.output, "opening_records", None)
        return list(records()) if callable(records) else []

    @property
    def stats(self) -> TapStats:
        return TapStats(self._accepted, self._dropped, self._sent, self._errors, self._thinned)

    def drain(self, timeout: float = 5.0) -> bool:
        """Wait until the thread has handled everything queued so far (tests, close)."""
        done = threading.Event()
        try:
            self._queue.put((_STOP, done), timeout=timeout)
        except queue.Full:
            return False
        return done.wait(timeout)

    def close(self, timeout: float = 5.0) -> None:
        """Send what is queued (up to ``timeout``), stop the thread, close the output."""
        if self._closed:
            return
        self._closed = True
        self.drain(timeout)
        with contextlib.suppress(queue.Full):  # a stalled output: the daemon thread is left
            self._queue.put(None, timeout=timeout)
        self._thread.join(timeout)
        try:
            self.output.close()
        finally:
            if self._dropped:
                log.warning("live output %s dropped %d message(s)", self.name, self._dropped)

    def _run(self) -> None:
        get, get_nowait, handle = self._queue.get, self._queue.get_nowait, self.output.handle
        clock, pause = time.perf_counter, time.sleep
        busy_since = clock()
        while True:
            try:
                item = get_nowait()
            except queue.Empty:
                item = get()  # waits without the GIL
                busy_since = clock()
            if clock() - busy_since > HOLD_S:
                # Let a sensor's reader thread in: left alone, CPython hands the GIL over
                # only every switch interval (5 ms), and the force check waits that long.
                pause(PAUSE_S)
                busy_since = clock()
            if item is None:
                return
            if item[0] is _STOP:
                item[1].set()
                continue
            topic, t, message = item
            try:
                handle(topic, t, message)
            except Exception as exc:  # one bad message or a gone viewer never ends the tap
                self._errors += 1
                kind = type(exc).__name__
                if kind not in self._logged:
                    self._logged.add(kind)
                    log.warning("live output %s: %s on %s: %s", self.name, kind, topic, exc)
                continue
            self._sent += 1
