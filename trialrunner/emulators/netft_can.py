"""A Net F/T box answering its CAN protocol (``netft_can_wire``) on a python-can bus.

Long/short data requests on the base ID are answered with the six axes on
base+1 … base+6 (little-endian counts, ``source(t)`` scaled by counts per unit);
bias (0x04) zeroes the reading at that moment. Faults: no answers, frozen values,
spikes, malformed frames, answers missing an axis. ``sent`` holds every full
answer's counts (ground truth).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from trialrunner.drivers.netft_can_wire import (
    REQ_BIAS,
    REQ_LONG,
    REQ_SHORT,
    Mode,
    answer_ids,
    encode_axis,
)
from trialrunner.emulators._wrench import (
    CanWrenchEmulator,
    Counts,
    Wrench,
    WrenchFaults,
    add_wrench,
    wrench_counts,
)
from trialrunner.emulators.signals import SyntheticWrench

_LIMIT = {"long": 2**31 - 1, "short": 2**15 - 1}


@dataclass(slots=True)
class _Faults(WrenchFaults):
    missing_axis: int = 0


class NetFtCanEmulator(CanWrenchEmulator):
    _faults: _Faults
    thread_name = "netft-can-emulator"

    def __init__(
        self,
        source: Callable[[float], Wrench] | None = None,
        *,
        interface: str = "virtual",
        channel: str = "netft-can",
        base_id: int = 0x1B0,
        counts_per_force: float = 1_000_000,
        counts_per_torque: float = 1_000_000,
        history: int = 100_000,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
        bus_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(seed, clock, interface, channel, bus_kwargs)
        self.source = source or SyntheticWrench(seed=seed)
        self.base_id = base_id
        self.ids = answer_ids(base_id)
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self._faults = _Faults()
        self._bias: Counts = (0,) * 6
        self._last: Counts = (0,) * 6
        self.sent: deque[tuple[Mode, Counts]] = deque(maxlen=history)
        self.requests: list[int] = []

    # ---- faults (and CanWrenchEmulator's: disconnect, freeze, spike, garbage) ----
    def missing_axis(self, polls: int = 1) -> None:
        """Leave one axis out of the next answers (a frame lost on the bus)."""
        with self._lock:
            self._faults.missing_axis += polls

    # ---- the box --------------------------------------------------------------------------
    def _request(self, msg: can.Message) -> None:
        if msg.arbitration_id != self.base_id or len(msg.data) != 1:
            return
        if self._faults.silent(self._elapsed()):
            return
        request = msg.data[0]
        self.requests.append(request)
        if request in (REQ_LONG, REQ_SHORT):
            self._answer("long" if request == REQ_LONG else "short")
        elif request == REQ_BIAS:
            self._bias = _add(self._bias, self._last)

    def _answer(self, mode: Mode) -> None:
        t = self._elapsed()
        with self._lock:
            f = self._faults
            shot = f.take(t)
            missing = f.missing_axis > 0
            f.missing_axis = max(0, f.missing_axis - 1)
        raw = self._last if shot.frozen else self._counts(shot.spike)
        self._last = raw
        limit = _LIMIT[mode]
        counts = _clip(_add(raw, tuple(-b for b in self._bias)), limit)
        for _ in range(shot.garbage):
            arbitration_id = self._rng.choice(self.ids)
            self._send_frame(arbitration_id, self._rng.randbytes(self._rng.choice((0, 1, 3, 8))))
        skip = self._rng.randrange(6) if missing else -1
        order = list(range(6))
        self._rng.shuffle(order)  # the driver may not rely on the order of the axes
        for axis in order:
            if axis != skip:
                self._send_frame(self.ids[axis], encode_axis(mode, counts[axis]))
        if not missing:
            self.sent.append((mode, counts))

    def _counts(self, spike: Wrench | None) -> Counts:
        w = add_wrench(self.source(self._source_t()), spike)
        return wrench_counts(w, self.counts_per_force, self.counts_per_torque)


def _add(a: tuple[int, ...], b: tuple[int, ...]) -> Counts:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


def _clip(c: Counts, limit: int) -> Counts:
    def one(v: int) -> int:
        return max(-limit - 1, min(limit, v))

    return (one(c[0]), one(c[1]), one(c[2]), one(c[3]), one(c[4]), one(c[5]))
