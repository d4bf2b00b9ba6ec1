"""The pieces all emulators share: server lifecycle, session time, per-answer faults."""

from __future__ import annotations

import threading

from trialrunner.emulators._server import EmulatorServer
from trialrunner.emulators._wrench import WrenchFaults, add_wrench, wrench_counts


class _Probe(EmulatorServer):
    thread_name = "probe-emulator"

    def __init__(self, clock: float | None = None) -> None:
        super().__init__(seed=0, clock=(lambda: clock) if clock is not None else None)
        self.events: list[str] = []
        self.serving = threading.Event()

    def _prepare(self) -> None:
        self.events.append("prepare")

    def _run(self) -> None:
        self.events.append(f"run in {threading.current_thread().name}")
        self.serving.set()
        self._stop.wait()

    def _release(self) -> None:
        self.events.append("release")


def test_prepare_then_serve_then_release_after_the_thread_ends() -> None:
    with _Probe() as probe:
        assert probe.serving.wait(2.0)
    assert probe.events == ["prepare", "run in probe-emulator", "release"]
    assert probe._thread is None


def test_the_source_is_asked_at_session_time_when_a_clock_is_given() -> None:
    with _Probe(clock=123.5) as probe:
        assert probe._source_t() == 123.5
    with _Probe() as unclocked:
        assert 0.0 <= unclocked._source_t() < 2.0  # seconds since start


def test_faults_last_their_number_of_answers_and_garbage_goes_once() -> None:
    f = WrenchFaults(frozen_until=1.0, spike=(0, 0, 5, 0, 0, 0), spike_left=2)
    f.status, f.status_left, f.garbage, f.silent_until = 0x8040, 1, 3, 0.5
    first, second, third = f.take(0.2), f.take(0.7), f.take(1.2)
    assert (first.frozen, first.status, first.garbage) == (True, 0x8040, 3)
    assert first.spike == second.spike == (0, 0, 5, 0, 0, 0)
    assert (second.status, second.garbage, second.frozen) == (0, 0, True)
    assert third.spike is None and not third.frozen
    assert f.silent(0.4) and not f.silent(0.5)


def test_wrench_to_counts() -> None:
    w = add_wrench((1.0, -2.0, 3.0, 0.1, 0.2, -0.3), (0.0, 0.0, 10.0, 0.0, 0.0, 0.0))
    assert wrench_counts(w, 1000, 100) == (1000, -2000, 13000, 10, 20, -30)
    assert add_wrench(w, None) is w
