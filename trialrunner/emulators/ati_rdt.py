"""A Net F/T box's RDT server on UDP 127.0.0.1, streaming records at ``rate_hz``, with faults.

It answers the real requests (``ati_rdt_wire``): start streaming (count 0 = until
stopped), stop, and set bias (subsequent records read relative to the wrench at
that moment). Values come from ``source(t)`` → (Fx, Fy, Fz, Tx, Ty, Tz) in N, N·m,
scaled by ``counts_per_force`` / ``counts_per_torque``.

Ground truth: ``sent`` holds every record that left (bounded), ``spike_sent_ns``
the ``perf_counter_ns`` just before each spike record was sent (the force-stop
latency bench starts its clock there).
"""

from __future__ import annotations

import socket
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from trialrunner.drivers.ati_rdt_wire import (
    CMD_SET_BIAS,
    CMD_START_STREAMING,
    CMD_STOP,
    RdtFormatError,
    RdtRecord,
    decode_request,
    encode_record,
)
from trialrunner.emulators._server import EmulatorServer
from trialrunner.emulators._wrench import Wrench, WrenchFaults, add_wrench, wrench_counts
from trialrunner.emulators.signals import SyntheticWrench

Source = Callable[[float], Wrench]


@dataclass(slots=True)
class _Faults(WrenchFaults):
    gap: int = 0
    duplicate: int = 0
    reset: bool = False


class AtiRdtEmulator(EmulatorServer):
    thread_name = "ati-rdt-emulator"

    def __init__(
        self,
        source: Source | None = None,
        *,
        port: int = 0,
        rate_hz: float = 1000.0,
        counts_per_force: float = 1_000_000,
        counts_per_torque: float = 1_000_000,
        history: int = 100_000,
        seed: int = 0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        super().__init__(seed, clock)
        self.source: Source = source or SyntheticWrench(seed=seed)
        self.rate_hz = rate_hz
        self.counts_per_force = counts_per_force
        self.counts_per_torque = counts_per_torque
        self._faults = _Faults()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind(("127.0.0.1", port))
        self._sock.settimeout(0.0)
        self.port: int = self._sock.getsockname()[1]
        self._client: tuple[str, int] | None = None
        self._remaining: int | None = None  # records left to send; None = until stopped
        self._bias: tuple[int, ...] = (0,) * 6
        self._rdt_seq = 0
        self._ft_seq = 0
        self._last_counts: tuple[int, int, int, int, int, int] = (0,) * 6
        self.sent: deque[RdtRecord] = deque(maxlen=history)
        self.spike_sent_ns: list[int] = []
        self.reboots: list[int] = []  # indices into ``sent`` where the sequence restarted
        self.status_sent_at: list[float] = []  # monotonic time of each faulty status record
        self.requests: list[tuple[int, int]] = []
        self.bad_requests = 0

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.port}"

    def _release(self) -> None:
        self._sock.close()

    @property
    def streaming(self) -> bool:
        return self._client is not None

    # ---- faults ---------------------------------------------------------------------
    def disconnect(self, seconds: float) -> None:
        """Send nothing for ``seconds`` (cable pulled / box rebooting), then forget the
        streaming request and restart the RDT sequence, as a rebooted box does."""
        with self._lock:
            self._faults.silent_until = self._elapsed() + seconds

    def sequence_gap(self, n: int) -> None:
        """Skip ``n`` RDT sequence numbers (records lost on the network)."""
        with self._lock:
            self._faults.gap += n

    def reset_sequence(self) -> None:
        """Start the RDT sequence again from 1 without a pause (a counter reset)."""
        with self._lock:
            self._faults.reset = True

    def status_error(self, status: int = 0x80000000, records: int = 1) -> None:
        with self._lock:
            self._faults.status, self._faults.status_left = status, records

    def freeze(self, seconds: float) -> None:
        with self._lock:
            self._faults.frozen_until = self._elapsed() + seconds

    def spike(self, wrench: Wrench, records: int = 1) -> None:
        """Add ``wrench`` (N, N·m) to the next ``records`` records."""
        with self._lock:
            self._faults.spike, self._faults.spike_left = wrench, records

    def garbage(self, packets: int = 1) -> None:
        """Send malformed packets (not a multiple of 36 bytes)."""
        with self._lock:
            self._faults.garbage += packets

    def duplicate(self, packets: int = 1) -> None:
        """Send the last packet again (UDP may duplicate)."""
        with self._lock:
            self._faults.duplicate += packets

    # ---- the box -------------------------------------------------------------------
    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            self._serve_requests()
            now = time.monotonic()
            if now < next_t:
                time.sleep(min(next_t - now, 0.002))
                continue
            next_t += period
            if now - next_t > 0.05:
                next_t = now  # fell far behind (the machine is busy): do not burst
            self._tick()

    def _serve_requests(self) -> None:
        while True:
            try:
                data, addr = self._sock.recvfrom(64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return  # e.g. ICMP unreachable from a vanished client
            if self._faults.silent(self._elapsed()):
                continue  # the box is down: requests go unanswered
            try:
                command, count = decode_request(data)
            except RdtFormatError:
                self.bad_requests += 1
                continue
            self.requests.append((command, count))
            if command == CMD_START_STREAMING:
                self._client = addr
                self._remaining = count or None
            elif command == CMD_STOP:
                self._client = None
            elif command == CMD_SET_BIAS:
                self._bias = tuple(
                    a + b for a, b in zip(self._bias, self._last_counts, strict=True)
                )

    def _tick(self) -> None:
        t = self._elapsed()
        with self._lock:
            f = self._faults
            silent = f.silent(t)
            shot = f.take(t)
            gap, f.gap = f.gap, 0
            duplicate, f.duplicate = f.duplicate, 0
            reset, f.reset = f.reset, False
        self._ft_seq += 1  # the box samples whether or not anyone listens
        if silent:
            if self._client is not None or self._rdt_seq:
                self.reboots.append(len(self.sent))  # where in ``sent`` the counter restarts
            self._client = None  # a rebooted box forgets the request
            self._rdt_seq = 0  # and counts its packets from 1 again
            return
        if reset:
            self.reboots.append(len(self.sent))
            self._rdt_seq = 0
        counts = self._last_counts if shot.frozen else self._counts(shot.spike)
        self._last_counts = counts
        client = self._client
        if client is None:
            return
        self._rdt_seq = (self._rdt_seq + 1 + gap) % (1 << 32)
        b = self._bias
        biased = (counts[0] - b[0], counts[1] - b[1], counts[2] - b[2],
                  counts[3] - b[3], counts[4] - b[4], counts[5] - b[5])  # fmt: skip
        record = RdtRecord(self._rdt_seq, self._ft_seq, shot.status, biased)
        packet = encode_record(record)
        try:
            for _ in range(shot.garbage):
                self._sock.sendto(self._rng.randbytes(self._rng.choice((7, 35, 37, 50))), client)
            if shot.spike is not None:
                self.spike_sent_ns.append(time.perf_counter_ns())
            if shot.status:
                self.status_sent_at.append(time.monotonic())
            self._sock.sendto(packet, client)
            for _ in range(duplicate):
                self._sock.sendto(packet, client)
        except OSError:
            return  # the client's port is gone; keep going like a box would
        self.sent.append(record)
        if self._remaining is not None:
            self._remaining -= 1
            if self._remaining <= 0:
                self._client = None

    def _counts(self, spike: Wrench | None) -> tuple[int, int, int, int, int, int]:
        w = add_wrench(self.source(self._source_t()), spike)
        return wrench_counts(w, self.counts_per_force, self.counts_per_torque)
