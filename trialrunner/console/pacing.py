"""A simulated clock for rehearsals at the console, paced from the operator's "go".

``SimClock`` paces against the wall time since its creation, so while the operator
reads a prompt the simulation falls behind and then races to catch up: the live
view would show a trial flash by. ``repace()`` (called as each attempt begins)
re-anchors the pacing at the current simulated time, so every trial runs at the
chosen pace however long the operator took.
"""

from __future__ import annotations

import time

from trialrunner.clock import SimClock


class RehearsalClock(SimClock):
    def __init__(self, wall_anchor_ns: int, pace: float) -> None:
        super().__init__(wall_anchor_ns=wall_anchor_ns, pace=pace)
        self.pace = pace

    def repace(self) -> None:
        """From now on, ``pace`` × real time again (no catching up)."""
        self._real_t0 = time.monotonic() - self.now() / self.pace
