"""What the two polled CAN force/torque drivers share (``ati_can``, ``netft_can``).

Both open a python-can bus with filters for their IDs, then poll from a thread at
``rate_hz``: drain late answers, send one request, collect the answer frames until
complete or ``response_timeout_s``. An answer is handed to the driver; no answer is
counted, and none for ``silence_error_s`` publishes one ``DeviceError`` (polling
goes on, so data resumes when the sensor answers). Bus errors (bus-off, interface
down) count as no answer. Each driver keeps only its frames and its conversion.
"""

from __future__ import annotations

import contextlib
import threading
import time
from abc import abstractmethod
from typing import Any, Generic, Protocol, TypeVar

import can

from trialrunner.devices.base import DeviceError, ForceTorqueSensor
from trialrunner.drivers._common import host_clock
from trialrunner.drivers._reader import Reader, SilenceWatch, pace
from trialrunner.types import ForceSample

R = TypeVar("R")


class PollSettings(Protocol):
    """The rig parameters a polled CAN driver runs by (fields of its params model)."""

    @property
    def interface(self) -> str: ...
    @property
    def channel(self) -> str: ...
    @property
    def bitrate(self) -> int: ...
    @property
    def rate_hz(self) -> float: ...
    @property
    def response_timeout_s(self) -> float: ...
    @property
    def silence_error_s(self) -> float: ...


class Collector(Protocol):
    """Gathers the frames of one answer (the wire modules' ``*Collector`` classes)."""

    ignored: int

    @property
    def done(self) -> bool: ...
    def offer(self, arbitration_id: int, is_extended_id: bool, data: bytes) -> bool: ...


LATE_DRAIN_MAX_FRAMES = 64  # a few answers' worth


class PolledCanSensor(ForceTorqueSensor, Generic[R]):
    """A force/torque sensor that answers polls on a CAN bus; answers are of type ``R``."""

    def __init__(
        self, name: str, driver: str, settings: PollSettings, context: object | None
    ) -> None:
        super().__init__(name)
        self._settings = settings
        self._now = host_clock(context)
        self._reader: Reader[ForceSample] = Reader(driver, name, self._publish, self._publish_error)
        self._bus: can.BusABC | None = None
        self._samples = self._timeouts = self._unexpected = self._silences = 0

    @property
    def nominal_rate_hz(self) -> float:
        return self._settings.rate_hz

    @property
    def measured_rate_hz(self) -> float:
        return self._reader.rate.rate_hz

    # ---- what each driver says on the wire ------------------------------------------
    @abstractmethod
    def _poll_once(self, bus: can.BusABC, timeout: float) -> R | None:
        """Send one data request and return its answer, or None if it did not come."""

    @abstractmethod
    def _answered(self, answer: R) -> None:
        """Turn one answer into a published sample (or a fault)."""

    # ---- lifecycle -------------------------------------------------------------------
    def _open_bus(self, filters: list[dict[str, Any]]) -> can.BusABC:
        s = self._settings
        try:
            return can.Bus(interface=s.interface, channel=s.channel, bitrate=s.bitrate,
                           can_filters=filters)  # fmt: skip
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            where = f"{s.interface}:{s.channel}"
            raise DeviceError(f"{self._reader.who}: cannot open bus {where}: {exc}") from exc

    def _start_polling(self, bus: can.BusABC) -> None:
        self._bus = bus
        self._reader.start(self._run)

    def _close_device(self) -> None:
        self._reader.stop()
        bus, self._bus = self._bus, None
        if bus is not None:
            bus.shutdown()

    # ---- one request and its answer ---------------------------------------------------
    def _exchange(
        self, bus: can.BusABC, request: can.Message, collector: Collector, timeout: float
    ) -> bool:
        """Send ``request`` and feed answer frames to ``collector``; False on timeout."""
        while bus.recv(0.0) is not None:  # late answers to an earlier request
            self._unexpected += 1
        bus.send(request, timeout=timeout)
        deadline = time.monotonic() + timeout
        try:
            while not collector.done:
                # Past the deadline still look once without waiting: after a late
                # wake-up (a GC pause, a loaded machine) the answer may be queued already.
                left = max(deadline - time.monotonic(), 0.0)
                frame = bus.recv(left)
                if frame is None:
                    self._drain_late(bus, timeout)
                    return False
                collector.offer(frame.arbitration_id, frame.is_extended_id, bytes(frame.data))
            return True
        finally:
            self._unexpected += collector.ignored

    def _drain_late(self, bus: can.BusABC, quiet_s: float) -> None:
        """A timed-out answer may still be on its way: wait until the bus has been quiet
        for ``quiet_s`` so that none of its frames is taken for the next answer's (the
        frames carry no sequence number). Bounded, in case the bus never goes quiet."""
        for _ in range(LATE_DRAIN_MAX_FRAMES):
            if bus.recv(quiet_s) is None:
                return
            self._unexpected += 1

    # ---- the polling thread -------------------------------------------------------------
    def _run(self, stop: threading.Event) -> None:
        bus = self._bus
        assert bus is not None
        watch = SilenceWatch(self._settings.silence_error_s)

        def step() -> None:
            answer: R | None = None
            with contextlib.suppress(can.CanError):  # bus-off, interface down: as no answer
                answer = self._poll_once(bus, self._settings.response_timeout_s)
            now = time.monotonic()
            if answer is not None:
                watch.arrived(now)
                self._answered(answer)
                return
            self._timeouts += 1
            quiet = watch.overdue(now)
            if quiet is not None:
                self._silences += 1
                self._reader.rate.reset()
                self._reader.fault(f"no answer for {quiet:.3f} s")

        pace(stop, 1.0 / self._settings.rate_hz, step)
