"""Faults staged at session times, injected into running emulators (a rehearsal's
``--fault SECONDS DEVICE COMMAND``): each is logged in the open attempt's recording
(``/events``, warning), so the record says which faults were staged and when.
"""

from __future__ import annotations

import threading

from trialrunner.clock import Clock
from trialrunner.emulators.faults import BY_DEVICE, Emulator, apply_fault
from trialrunner.engine.streams import Streams
from trialrunner.errors import InputError

__all__ = ["FaultSchedule"]


class FaultSchedule:
    """Injects each scheduled fault at its session time and logs it in the open attempt's
    recording (``/events``, warning), so the record says which faults were staged."""

    def __init__(
        self,
        clock: Clock,
        emulators: dict[str, Emulator],
        faults: tuple[tuple[float, str, str], ...],
        streams: Streams,
    ) -> None:
        self.check(emulators, faults)
        self._clock = clock
        self._emulators = emulators
        self._faults = sorted(faults)
        self._streams = streams
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rehearsal-faults", daemon=True)

    @staticmethod
    def check(emulators: dict[str, Emulator], faults: tuple[tuple[float, str, str], ...]) -> None:
        """Refuse (``InputError``) a fault no emulator here can inject."""
        for _, device, command in faults:
            if device not in emulators:
                raise InputError(f"fault {command!r}: no emulator {device!r} (touchboard, ati-rdt)")
            name = command.split()[0] if command.split() else ""
            if name not in BY_DEVICE[device]:
                raise InputError(f"fault {command!r}: {device} has no fault {name!r}")

    def __enter__(self) -> FaultSchedule:
        if self._faults:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)

    def _run(self) -> None:
        for t, device, command in self._faults:
            if self._stop.wait(max(0.0, t - self._clock.now())):
                return
            apply_fault(self._emulators[device], command)
            msg = f"rehearsal: {device} fault injected: {command}"
            self._streams.event(self._clock.now(), 4, "rehearsal.fault", msg)
