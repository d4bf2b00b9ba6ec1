"""An ATI Net CAN OEM board answering on a python-can bus (e.g. ``interface="virtual"``).

It answers the requests of ``ati_can_wire`` — firmware, serial number, calibration
select, matrix rows, counts per unit, unit codes, strain-gauge data — on IDs
``(base << 4) | opcode``. Strain gauges are computed from ``source(t)`` → (Fx, Fy,
Fz, Tx, Ty, Tz) in N and N·m through the inverse of its calibration matrix, so a
driver that applies the matrix correctly reads back the source within one gauge
count. Ground truth for tests: ``sent_sg`` holds (status, SG0…SG5) of every full
answer; faults: no answers, status errors, frozen values, spikes, malformed
frames and half answers.
"""

from __future__ import annotations

import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can
import numpy as np

from trialrunner.drivers.ati_can_wire import (
    OP_CALIBRATION,
    OP_COUNTS,
    OP_FIRMWARE,
    OP_MATRIX,
    OP_MATRIX_B,
    OP_MATRIX_C,
    OP_SERIAL,
    OP_SG_DATA,
    OP_SG_DATA_B,
    OP_UNITS,
    Firmware,
    can_id,
    encode_counts,
    encode_firmware,
    encode_matrix_row,
    encode_sg,
    split_id,
)
from trialrunner.emulators._wrench import CanWrenchEmulator, Wrench, WrenchFaults
from trialrunner.emulators.signals import SyntheticWrench

DEFAULT_FIRMWARE = Firmware(3, 1, 42)
SG = tuple[int, int, int, int, int, int]


def default_matrix(seed: int = 0) -> tuple[tuple[float, ...], ...]:
    """A plausible, well-conditioned matrix (~290 N and ~5 N·m over ±30000 gauge counts
    at 1000 counts per unit), exactly representable in float32 like the board's."""
    rng = random.Random(seed)
    rows = []
    for i in range(6):
        scale = 9.6 if i < 3 else 0.16
        row = [scale * rng.uniform(-0.05, 0.05) for _ in range(6)]
        row[i] = scale * rng.uniform(0.95, 1.05)
        rows.append(tuple(float(np.float32(v)) for v in row))
    return tuple(rows)


@dataclass(slots=True)
class _Faults(WrenchFaults):
    half_answers: int = 0


class AtiCanEmulator(CanWrenchEmulator):
    _faults: _Faults
    thread_name = "ati-can-emulator"

    def __init__(
        self,
        source: Callable[[float], Wrench] | None = None,
        *,
        interface: str = "virtual",
        channel: str = "ati-can",
        base_id: int = 0x20,
        matrix: tuple[tuple[float, ...], ...] | None = None,
        counts_per_force: int = 1000,
        counts_per_torque: int = 1000,
        unit_codes: tuple[int, int] = (2, 3),  # N, N·m
        firmware: Firmware = DEFAULT_FIRMWARE,
        serial: bytes = b"FT-EMU01",
        history: int = 100_000,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
        bus_kwargs: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(seed, clock, interface, channel, bus_kwargs)
        self.source = source or SyntheticWrench(seed=seed)
        self.base_id = base_id
        self.matrix = matrix or default_matrix(seed)
        self._inverse = np.linalg.inv(np.array(self.matrix, dtype=float))
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self.unit_codes = unit_codes
        self.firmware = firmware
        self.serial = serial
        self.active_calibration = 0
        self._faults = _Faults()
        self._last_sg: SG = (0,) * 6
        self.sent_sg: deque[tuple[int, SG]] = deque(maxlen=history)
        self.requests: list[int] = []
        self.status_sent_at: list[float] = []  # monotonic time of each faulty status answer

    # ---- faults (and CanWrenchEmulator's: disconnect, freeze, spike, garbage) ----
    def status_error(self, status: int = 0x8040, polls: int = 1) -> None:
        with self._lock:
            self._faults.status, self._faults.status_left = status, polls

    def half_answers(self, polls: int = 1) -> None:
        """Answer only the first frame of the next SG reads (a frame lost on the bus)."""
        with self._lock:
            self._faults.half_answers += polls

    # ---- the board ---------------------------------------------------------------------------
    def _send(self, opcode: int, data: bytes) -> None:
        self._send_frame(can_id(self.base_id, opcode), data)

    def _request(self, msg: can.Message) -> None:
        base, opcode = split_id(msg.arbitration_id)
        if base != self.base_id or self._faults.silent(self._elapsed()):
            return
        self.requests.append(opcode)
        self._answer(opcode, bytes(msg.data))

    def _answer(self, opcode: int, data: bytes) -> None:
        if opcode == OP_SG_DATA and not data:
            self._answer_sg()
        elif opcode == OP_MATRIX and len(data) == 1 and data[0] < 6:
            for op, part in zip(
                (OP_MATRIX, OP_MATRIX_B, OP_MATRIX_C),
                encode_matrix_row(self.matrix[data[0]]),
                strict=True,
            ):
                self._send(op, part)
        elif opcode == OP_COUNTS and not data:
            self._send(OP_COUNTS, encode_counts(self.counts_per_force, self.counts_per_torque))
        elif opcode == OP_UNITS and not data:
            self._send(OP_UNITS, bytes(self.unit_codes))
        elif opcode == OP_FIRMWARE and not data:
            self._send(OP_FIRMWARE, encode_firmware(self.firmware))
        elif opcode == OP_SERIAL and not data:
            self._send(OP_SERIAL, self.serial[:8].ljust(8, b" "))
        elif opcode == OP_CALIBRATION and len(data) == 1 and data[0] < 16:
            self.active_calibration = data[0]
            self._send(OP_CALIBRATION, data)

    def _answer_sg(self) -> None:
        t = self._elapsed()
        with self._lock:
            f = self._faults
            shot = f.take(t)
            half = f.half_answers > 0
            f.half_answers = max(0, f.half_answers - 1)
        sg = self._last_sg if shot.frozen else self._gauges(shot.spike)
        self._last_sg = sg
        for _ in range(shot.garbage):
            op = self._rng.choice((OP_SG_DATA, OP_SG_DATA_B))
            self._send(op, self._rng.randbytes(self._rng.choice((0, 3, 5, 7))))
        a, b = encode_sg(shot.status, sg)
        if shot.status:
            self.status_sent_at.append(time.monotonic())
        self._send(OP_SG_DATA, a)
        if half:
            return
        self._send(OP_SG_DATA_B, b)
        self.sent_sg.append((shot.status, sg))

    def _gauges(self, spike: Wrench | None) -> SG:
        w = np.array(self.source(self._source_t()), dtype=float)
        if spike is not None:
            w = w + np.array(spike, dtype=float)
        counts = np.array([self.counts_per_force] * 3 + [self.counts_per_torque] * 3, dtype=float)
        sg = np.clip(np.rint(self._inverse @ (w * counts)), -32768, 32767).astype(int)
        return (int(sg[0]), int(sg[1]), int(sg[2]), int(sg[3]), int(sg[4]), int(sg[5]))
