"""Session clocks: simulated (discrete-event, as fast as the CPU allows) and wall.

The engine only calls ``now()`` and ``sleep_until(t)``. On the simulated clock,
``sleep_until`` runs every scheduled device event up to ``t`` in time order, so a
dry run is deterministic for a seed and never waits; ``pace`` slows it to a
multiple of real time for demos and crash tests. Times are seconds from the
session start; ``wall_anchor_ns`` is the wall time (ns since the epoch) of t = 0,
so recordings carry absolute ``log_time`` values.
"""

from __future__ import annotations

import heapq
import itertools
import time
from abc import ABC, abstractmethod
from collections.abc import Callable

Event = Callable[[float], None]


class Clock(ABC):
    wall_anchor_ns: int

    @abstractmethod
    def now(self) -> float:
        """Seconds since the session clock's start."""

    @abstractmethod
    def sleep_until(self, t: float) -> None:
        """Return once ``now() >= t`` (at once if it already is)."""

    def to_ns(self, t: float) -> int:
        """Absolute log time in ns for session time ``t``."""
        return self.wall_anchor_ns + round(t * 1e9)


class WallClock(Clock):
    """Monotonic time anchored to the wall clock at construction."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()
        self.wall_anchor_ns = time.time_ns()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t: float) -> None:
        while (remaining := t - self.now()) > 0:
            time.sleep(remaining)


class SimClock(Clock):
    """A discrete-event clock: callers schedule events; sleeping runs them in order."""

    def __init__(self, wall_anchor_ns: int = 0, pace: float | None = None) -> None:
        if pace is not None and pace <= 0:
            raise ValueError("pace must be positive")
        self.wall_anchor_ns = wall_anchor_ns
        self._now = 0.0
        self._queue: list[tuple[float, int, Event]] = []
        self._order = itertools.count()  # FIFO among events at the same time
        self._pace = pace
        self._real_t0 = time.monotonic()

    def now(self) -> float:
        return self._now

    def schedule(self, t: float, event: Event) -> None:
        """Run ``event(t)`` when the clock reaches ``t`` (not before now)."""
        now = self._now  # max(t, now), spelt out: three events per tick are scheduled
        heapq.heappush(self._queue, (now if now > t else t, next(self._order), event))

    def sleep_until(self, t: float) -> None:
        queue = self._queue
        if self._pace is not None:
            while queue and queue[0][0] <= t:
                te, _, event = heapq.heappop(queue)
                self._advance(te)
                event(te)
            self._advance(max(t, self._now))
            return
        # unpaced (every dry run and campaign): _advance is only ``self._now = t``
        pop = heapq.heappop
        while queue and queue[0][0] <= t:
            te, _, event = pop(queue)
            self._now = te
            event(te)
        now = self._now
        self._now = now if now > t else t

    def repace(self) -> None:
        """From now on ``pace`` × real time again, without catching up on a wait (e.g.
        for a live viewer to connect) that happened before the session started."""
        if self._pace is not None:
            self._real_t0 = time.monotonic() - self._now / self._pace

    def _advance(self, t: float) -> None:
        if self._pace is not None:
            lag = (t / self._pace) - (time.monotonic() - self._real_t0)
            if lag > 0:
                time.sleep(lag)
        self._now = t
