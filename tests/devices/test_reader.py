"""The reader pieces all drivers share: silence rule, pacing, thread stop, publishing."""

from __future__ import annotations

import itertools
import threading
import time

import pytest

from trialrunner.devices.base import DeviceError
from trialrunner.drivers._reader import Reader, SilenceWatch, pace


def test_silence_is_reported_once_per_outage_and_rearms_on_arrival() -> None:
    watch = SilenceWatch(0.1, now=0.0)
    assert watch.overdue(0.1) is None  # at the limit is not yet silence
    assert watch.overdue(0.15) == 0.15
    assert watch.silent
    assert watch.overdue(0.5) is None  # one report per outage
    watch.arrived(1.0)
    assert not watch.silent
    assert watch.overdue(1.05) is None
    assert watch.overdue(1.2) is not None


def test_pace_does_not_burst_after_falling_behind() -> None:
    stop = threading.Event()
    calls: list[float] = []

    def step() -> None:
        calls.append(time.monotonic())
        if len(calls) == 1:
            time.sleep(0.1)  # ten periods late
        if len(calls) == 4:
            stop.set()

    pace(stop, 0.01, step)
    gaps = [b - a for a, b in itertools.pairwise(calls[1:])]
    assert len(calls) == 4
    # back to the period, not back-to-back (a burst is microseconds apart; a busy
    # machine may wake the thread a few ms early or late within a period)
    assert all(g >= 0.002 for g in gaps), gaps


def test_reader_runs_the_body_and_stop_wakes_then_joins() -> None:
    errors: list[BaseException] = []
    reader: Reader[int] = Reader("dev", "x", lambda s: None, errors.append)
    started, woken = threading.Event(), threading.Event()

    def body(stop: threading.Event) -> None:
        started.set()
        woken.wait(5.0)  # a blocking read that only the wake-up ends early
        assert threading.current_thread().name == "dev:x"

    reader.start(body)
    assert started.wait(2.0)
    reader.stop(wake=woken.set)
    reader.stop()  # a second stop is a no-op
    assert errors == []


def test_a_body_that_raises_becomes_a_device_error() -> None:
    errors: list[BaseException] = []
    reader: Reader[int] = Reader("dev", "x", lambda s: None, errors.append)

    def body(stop: threading.Event) -> None:
        raise RuntimeError("parser bug")

    reader.start(body)
    reader.stop()
    assert len(errors) == 1 and isinstance(errors[0], DeviceError)
    assert "parser bug" in str(errors[0])


def test_emit_reports_a_failing_subscriber_and_fault_names_the_device() -> None:
    errors: list[BaseException] = []

    def bad(sample: int) -> None:
        raise ValueError(f"cannot take {sample}")

    reader: Reader[int] = Reader("touchboard", "cap", bad, errors.append)
    reader.emit(7)
    reader.fault("no frames for 0.100 s")
    reader.fault("on 'loop://' disconnected: gone", sep=" ")
    assert "cannot take 7" in str(errors[0])
    assert str(errors[1]) == "touchboard 'cap': no frames for 0.100 s"
    assert str(errors[2]) == "touchboard 'cap' on 'loop://' disconnected: gone"


def test_open_waits_for_first_data_only_when_asked() -> None:
    reader: Reader[int] = Reader("dev", "x", lambda s: None, lambda e: None)
    reader.start(lambda stop: None)
    reader.stop()
    assert reader.await_first(0)  # 0: do not wait
    assert not reader.await_first(0.01)
    reader.first_data.set()
    assert reader.await_first(0.01)
    reader.start(lambda stop: None)  # a new start forgets the last session's data
    reader.stop()
    assert not reader.first_data.is_set()


def test_a_reader_that_does_not_stop_is_an_error_not_a_hang() -> None:
    reader: Reader[int] = Reader("dev", "stuck", lambda s: None, lambda e: None)
    release = threading.Event()

    def hung(stop: threading.Event) -> None:
        release.wait(5.0)  # ignores stop, like a driver call that hangs

    reader.start(hung)
    try:
        with pytest.raises(DeviceError, match=r"'dev:stuck' did not stop within 0\.05 s"):
            reader.stop(timeout=0.05)
    finally:
        release.set()
