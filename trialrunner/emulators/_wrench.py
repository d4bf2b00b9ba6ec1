"""What the three force/torque emulators share: the wrench, its counts, per-answer faults.

``WrenchFaults`` holds the faults all of them take (no answers, frozen values,
spikes, status-word errors, malformed frames); ``take(t)`` says what they do to the
answer at ``t`` and counts down those that last a number of answers (polls or
records). Each emulator adds its own faults in a subclass. ``CanWrenchEmulator``
holds the injections the two CAN boxes share, counted in polls.
"""

from __future__ import annotations

from dataclasses import dataclass

from trialrunner.emulators._server import CanEmulator

Wrench = tuple[float, float, float, float, float, float]  # N, N·m
Counts = tuple[int, int, int, int, int, int]


@dataclass(frozen=True, slots=True)
class Shot:
    """What the faults do to one answer."""

    frozen: bool
    spike: Wrench | None
    status: int
    garbage: int


@dataclass(slots=True)
class WrenchFaults:
    silent_until: float = 0.0
    frozen_until: float = 0.0
    spike: Wrench | None = None
    spike_left: int = 0
    status: int = 0
    status_left: int = 0
    garbage: int = 0

    def silent(self, t: float) -> bool:
        return t < self.silent_until

    def take(self, t: float) -> Shot:
        """The faults on the answer at ``t`` (call under the emulator's lock)."""
        shot = Shot(
            frozen=t < self.frozen_until,
            spike=self.spike if self.spike_left > 0 else None,
            status=self.status if self.status_left > 0 else 0,
            garbage=self.garbage,
        )
        self.spike_left = max(0, self.spike_left - 1)
        self.status_left = max(0, self.status_left - 1)
        self.garbage = 0
        return shot


def add_wrench(w: Wrench, extra: Wrench | None) -> Wrench:
    if extra is None:
        return w
    return (w[0] + extra[0], w[1] + extra[1], w[2] + extra[2],
            w[3] + extra[3], w[4] + extra[4], w[5] + extra[5])  # fmt: skip


def wrench_counts(w: Wrench, per_force: float, per_torque: float) -> Counts:
    """The wrench in a box's counts (force axes at ``per_force``, torque at ``per_torque``)."""
    f, t = per_force, per_torque
    return (round(w[0] * f), round(w[1] * f), round(w[2] * f),
            round(w[3] * t), round(w[4] * t), round(w[5] * t))  # fmt: skip


class CanWrenchEmulator(CanEmulator):
    """The fault injections both CAN force/torque emulators take (thread-safe; they
    apply from the next answer)."""

    _faults: WrenchFaults

    def disconnect(self, seconds: float) -> None:
        """Answer nothing for ``seconds`` (unplugged or powered off)."""
        with self._lock:
            self._faults.silent_until = self._elapsed() + seconds

    def freeze(self, seconds: float) -> None:
        with self._lock:
            self._faults.frozen_until = self._elapsed() + seconds

    def spike(self, wrench: Wrench, polls: int = 1) -> None:
        with self._lock:
            self._faults.spike, self._faults.spike_left = wrench, polls

    def garbage(self, frames: int = 1) -> None:
        """Frames of the wrong length on the answer IDs, before the next answer."""
        with self._lock:
            self._faults.garbage += frames
