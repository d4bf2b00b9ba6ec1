"""ATI Net F/T box over its CAN interface (python-can); frames in ``netft_can_wire.py``.

The protocol details beyond DESIGN.md §3 are assumptions (see the wire module):
check them on the bench before use. At open the driver polls once and fails if the
box does not answer; a thread then polls at ``rate_hz`` and publishes untared
``ForceSample``s: counts ÷ counts per force/torque (the box's configuration, in the
rig) in the box's units converted to SI. ``sequence`` is None (no counter on the
wire). No answer for ``silence_error_s`` publishes one ``DeviceError`` (as the
other ATI drivers), and polling goes on so data resumes when the box answers.
"""

from __future__ import annotations

import contextlib
import threading
import time
from dataclasses import dataclass
from typing import Any, Literal

import can
from pydantic import Field

from trialrunner.devices.base import DeviceError, ForceTorqueSensor
from trialrunner.drivers._common import (
    DriverParams,
    GuardedThread,
    RateMeter,
    host_clock,
    publish_guarded,
    report_guarded,
    validate_params,
)
from trialrunner.drivers.netft_can_wire import (
    AXES,
    MAX_ID,
    REQ_BIAS,
    REQUEST,
    AxisCollector,
    answer_ids,
)
from trialrunner.drivers.units import FORCE_TO_N, TORQUE_TO_NM
from trialrunner.types import ForceSample


class NetFtCanParams(DriverParams):
    interface: str = Field("socketcan", min_length=1, description="python-can interface name.")
    channel: str = Field(min_length=1, description="e.g. can0.")
    bitrate: Literal[125000, 250000, 500000, 1000000] = 250000
    base_id: int = Field(ge=0, le=MAX_ID - AXES, description="The box's CAN base ID (config).")
    counts_per_force: float = Field(gt=0, description="From the box's configuration page.")
    counts_per_torque: float = Field(gt=0, description="From the box's configuration page.")
    force_units: Literal["N", "lbf", "kN", "klbf", "kgf", "gf"] = "N"
    torque_units: Literal["N-m", "N-mm", "lbf-in", "lbf-ft", "kN-m", "kgf-cm"] = "N-m"
    data: Literal["long", "short"] = Field("long", description="32-bit or 16-bit counts.")
    rate_hz: float = Field(100.0, gt=0, le=1000, description="Polling rate.")
    response_timeout_s: float = Field(0.01, gt=0, le=1, description="Wait for one answer (s).")
    connect_timeout_s: float = Field(0.25, gt=0, le=10, description="Wait for the first answer.")
    silence_error_s: float = Field(
        0.08, gt=0, le=10, description="No answers this long: fault (< a 0.1 s control period)."
    )


@dataclass(frozen=True, slots=True)
class NetFtCanStats:
    samples: int
    timeouts: int
    unexpected_frames: int
    silences: int
    measured_rate_hz: float


class NetFtCanSensor(ForceTorqueSensor):
    Params = NetFtCanParams

    def __init__(self, name: str, params: dict[str, Any], context: object | None = None) -> None:
        super().__init__(name)
        self.params = p = validate_params(NetFtCanParams, "netft-can", params)
        self._now = host_clock(context)
        uf, ut = FORCE_TO_N[p.force_units], TORQUE_TO_NM[p.torque_units]
        self._per = (p.counts_per_force,) * 3 + (p.counts_per_torque,) * 3
        self._unit = (uf,) * 3 + (ut,) * 3
        self._bus: can.BusABC | None = None
        self._thread: GuardedThread | None = None
        self._rate = RateMeter()
        self._samples = self._timeouts = self._unexpected = self._silences = 0

    @property
    def nominal_rate_hz(self) -> float:
        return self.params.rate_hz

    @property
    def measured_rate_hz(self) -> float:
        return self._rate.rate_hz

    def stats(self) -> NetFtCanStats:
        return NetFtCanStats(
            samples=self._samples,
            timeouts=self._timeouts,
            unexpected_frames=self._unexpected,
            silences=self._silences,
            measured_rate_hz=self._rate.rate_hz,
        )

    def device_bias(self) -> None:
        """Ask the box to bias itself (0x04). trialrunner tares on the host instead."""
        bus = self._bus
        if bus is None:
            raise DeviceError(f"netft-can {self.name!r} is not open")
        bus.send(self._message(REQ_BIAS))

    # ---- lifecycle ---------------------------------------------------------------------
    def _open_device(self) -> None:
        p = self.params
        ids = answer_ids(p.base_id)
        filters = [{"can_id": i, "can_mask": 0x7FF, "extended": False} for i in ids]
        try:
            bus = can.Bus(interface=p.interface, channel=p.channel, bitrate=p.bitrate,
                          can_filters=filters)  # fmt: skip
        except (can.CanError, OSError, ValueError, ImportError, NotImplementedError) as exc:
            where = f"{p.interface}:{p.channel}"
            raise DeviceError(f"netft-can {self.name!r}: cannot open bus {where}: {exc}") from exc
        if self._poll(bus, p.connect_timeout_s) is None:
            bus.shutdown()
            raise DeviceError(
                f"netft-can {self.name!r}: no answer from base ID 0x{p.base_id:03x} "
                f"within {p.connect_timeout_s:g} s"
            )
        self._bus = bus
        self._thread = GuardedThread(f"netft-can:{self.name}", self._run, self._publish_error)
        self._thread.start()

    def _close_device(self) -> None:
        thread, self._thread = self._thread, None
        if thread is not None:
            thread.join()
        bus, self._bus = self._bus, None
        if bus is not None:
            bus.shutdown()

    # ---- polling ---------------------------------------------------------------------------
    def _message(self, request: int) -> can.Message:
        return can.Message(
            arbitration_id=self.params.base_id, data=bytes([request]), is_extended_id=False
        )

    def _poll(self, bus: can.BusABC, timeout: float) -> tuple[int, ...] | None:
        while bus.recv(0.0) is not None:  # late answers to an earlier poll
            self._unexpected += 1
        bus.send(self._message(REQUEST[self.params.data]), timeout=timeout)
        collector = AxisCollector(self.params.base_id, self.params.data)
        deadline = time.monotonic() + timeout
        while not collector.done:
            left = deadline - time.monotonic()
            frame = bus.recv(left) if left > 0 else None
            if frame is None:
                self._unexpected += collector.ignored
                return None
            collector.offer(frame.arbitration_id, frame.is_extended_id, bytes(frame.data))
        self._unexpected += collector.ignored
        return collector.values()

    def _run(self, stop: threading.Event) -> None:
        bus = self._bus
        assert bus is not None
        period = 1.0 / self.params.rate_hz
        next_t = last_ok = time.monotonic()
        silent = False
        while not stop.is_set():
            counts: tuple[int, ...] | None = None
            with contextlib.suppress(can.CanError):  # bus-off, interface down: as no answer
                counts = self._poll(bus, self.params.response_timeout_s)
            now = time.monotonic()
            if counts is not None:
                last_ok, silent = now, False
                self._publish_counts(counts)
            else:
                self._timeouts += 1
                if not silent and now - last_ok > self.params.silence_error_s:
                    silent = True
                    self._silences += 1
                    self._rate.reset()
                    msg = f"netft-can {self.name!r}: no answer for {now - last_ok:.3f} s"
                    report_guarded(self._publish_error, DeviceError(msg))
            next_t += period
            delay = next_t - time.monotonic()
            if delay < -period:
                next_t = time.monotonic()
            if delay > 0 and stop.wait(delay):
                return

    def _publish_counts(self, counts: tuple[int, ...]) -> None:
        t = self._now()
        self._rate.tick(t)
        self._samples += 1
        v = [c / per * u for c, per, u in zip(counts, self._per, self._unit, strict=True)]
        sample = ForceSample(t=t, force=(v[0], v[1], v[2]), torque=(v[3], v[4], v[5]))
        publish_guarded(self._publish, self._publish_error, sample)
