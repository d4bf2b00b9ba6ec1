"""What every emulator shares: its serving thread, its time, its faults' lock and dice.

An emulator is started once (``start()`` or ``with``), serves from one daemon thread
until ``stop()``, and then releases its transport. Values are asked of the source at
``_source_t()``: the session clock when one is given (so a rehearsal's world and
the emulator agree on time), else seconds since start. Fault injections arrive from
other threads and take ``_lock``; ``_rng`` (seeded) makes every fault reproducible.
"""

from __future__ import annotations

import random
import threading
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from types import TracebackType
from typing import Any, ClassVar, Self

import can


class EmulatorServer(ABC):
    """Start, serve from one thread, stop: the lifecycle of every emulator."""

    thread_name: ClassVar[str]

    def __init__(self, seed: int, clock: Callable[[], float] | None) -> None:
        self._rng = random.Random(seed)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = 0.0
        self._clock = clock  # the time the source is asked at: session time if given

    def start(self) -> Self:
        self._prepare()
        self._t0 = time.monotonic()
        self._thread = threading.Thread(target=self._run, name=self.thread_name, daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
            self._thread = None
        self._release()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self, et: type[BaseException] | None, ev: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    def _prepare(self) -> None:
        """Set up what must exist before serving (a transport created at start)."""

    @abstractmethod
    def _run(self) -> None:
        """Serve until ``_stop`` is set."""

    @abstractmethod
    def _release(self) -> None:
        """Close the transport once the thread has stopped."""

    def _elapsed(self) -> float:
        return time.monotonic() - self._t0

    def _source_t(self) -> float:
        return self._clock() if self._clock is not None else self._elapsed()


class CanEmulator(EmulatorServer):
    """An emulator answering requests on a python-can bus (standard 11-bit IDs)."""

    def __init__(
        self,
        seed: int,
        clock: Callable[[], float] | None,
        interface: str,
        channel: str,
        bus_kwargs: dict[str, Any] | None,
    ) -> None:
        super().__init__(seed, clock)
        self._bus = can.Bus(interface=interface, channel=channel, **(bus_kwargs or {}))

    @abstractmethod
    def _request(self, msg: can.Message) -> None:
        """Answer one standard frame received on the bus."""

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._bus.recv(0.02)  # the timeout bounds how late stop() is noticed
            if msg is not None and not msg.is_extended_id:
                self._request(msg)

    def _release(self) -> None:
        self._bus.shutdown()

    def _send_frame(self, arbitration_id: int, data: bytes) -> None:
        self._bus.send(can.Message(arbitration_id=arbitration_id, data=data, is_extended_id=False))
