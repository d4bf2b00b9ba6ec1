"""The Touch Board driver against the emulator over a real pty (and TCP): faults, unplugs."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from devwait import wait_for

from trialrunner.clock import WallClock
from trialrunner.devices.base import DeviceError
from trialrunner.drivers._common import DriverParamsError
from trialrunner.drivers.touchboard import TouchBoardSensor
from trialrunner.drivers.touchboard_wire import DataStreamFrame
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.types import CapacitanceFrame

RATE = 100.0


class Sink:
    def __init__(self) -> None:
        self.frames: list[CapacitanceFrame] = []
        self.errors: list[tuple[float, BaseException]] = []

    def frame(self, f: CapacitanceFrame) -> None:
        self.frames.append(f)

    def error(self, e: BaseException) -> None:
        self.errors.append((time.monotonic(), e))


def attach(sensor: TouchBoardSensor) -> Sink:
    sink = Sink()
    sensor.subscribe(sink.frame)
    sensor.subscribe_errors(sink.error)
    return sink


def assert_contiguous_slice(received: list[CapacitanceFrame], truth: list[DataStreamFrame]) -> None:
    """What the driver published is exactly a run of the frames the board sent whole."""
    assert received, "no frames received"
    sent = [f.fdat for f in truth]
    got = [f.channels for f in received]
    start = sent.index(got[0])
    assert got == sent[start : start + len(got)]


def test_clean_stream_is_exact_timestamped_and_rate_measured() -> None:
    clock = WallClock()
    with (
        TouchBoardEmulator(rate_hz=RATE, tag_frames=True, electrode=3) as emu,
        TouchBoardSensor("cap", {"port": emu.port, "electrode": 3}, clock) as sensor,
    ):
        sink = attach(sensor)
        assert wait_for(lambda: len(sink.frames) >= 60)
        rate = sensor.measured_rate_hz
    truth = emu.intact_frames()  # once the emulator's thread ended: all it logged
    assert_contiguous_slice(sink.frames, truth)
    assert all(f.raw_counts == f.channels[3] for f in sink.frames)
    ts = [f.t for f in sink.frames]
    assert ts == sorted(ts) and 0 <= ts[0] < 5  # on the session clock, not monotonic's epoch
    assert 0.7 * RATE < rate < 1.3 * RATE
    assert not sink.errors


@pytest.mark.parametrize(
    "fault",
    ["garbage", "text", "overlong", "drop_lines", "spike", "freeze"],
)
def test_parsing_stays_exact_through_each_fault(fault: str) -> None:
    with (
        TouchBoardEmulator(rate_hz=RATE, tag_frames=True) as emu,
        TouchBoardSensor("cap", {"port": emu.port}) as sensor,
    ):
        sink = attach(sensor)
        assert wait_for(lambda: len(sink.frames) >= 10)
        injectors: dict[str, Callable[[], None]] = {
            "garbage": lambda: emu.inject_garbage(40),
            "text": lambda: emu.inject_text("error setting up MPR121"),
            "overlong": lambda: emu.inject_overlong(500),
            "drop_lines": lambda: emu.drop_lines(2),
            "spike": lambda: emu.spike(300, frames=2),
            "freeze": lambda: emu.freeze(0.05),
        }
        for _ in range(5):
            inject = injectors[fault]
            inject()
            time.sleep(0.06)
        n = len(sink.frames)
        assert wait_for(lambda: len(sink.frames) >= n + 10)
        stats = sensor.stats()
    truth = emu.intact_frames()  # once the emulator's thread ended: all it logged
    assert_contiguous_slice(sink.frames, truth)
    assert not sink.errors
    if fault in ("garbage", "drop_lines"):
        assert emu.lost_frames >= 5
        damage = stats.malformed_lines + stats.discarded_groups + stats.unknown_lines
        assert damage + stats.out_of_order_lines >= 5
    if fault == "text":
        assert stats.unknown_lines >= 5
    if fault == "overlong":
        assert stats.overlong_lines >= 5
    if fault == "spike":
        assert min(f.raw_counts for f in sink.frames) < 400  # ~700 − 300 got through exactly
    if fault == "freeze":
        raws = [f.raw_counts for f in sink.frames]
        assert any(a == b == c for a, b, c in zip(raws, raws[1:], raws[2:], strict=False))


def test_unplug_is_reported_within_a_control_period_and_reconnects(tmp_path: Path) -> None:
    link = tmp_path / "touchboard"
    with TouchBoardEmulator(rate_hz=RATE, tag_frames=True, link=link) as emu:
        params = {"port": str(link), "reconnect_interval_s": 0.05}
        with TouchBoardSensor("cap", params) as sensor:
            sink = attach(sensor)
            assert wait_for(lambda: len(sink.frames) >= 10)
            emu.disconnect(0.3)
            assert wait_for(lambda: len(sink.errors) == 1)
            n_at_error = len(sink.frames)
            time.sleep(0.1)
            assert len(sink.frames) == n_at_error  # nothing published while unplugged
            assert wait_for(lambda: len(sink.frames) >= n_at_error + 20, timeout=3.0)
            stats = sensor.stats()
    truth = emu.intact_frames()  # once the emulator's thread ended: all it logged
    t_err, err = sink.errors[0]
    assert isinstance(err, DeviceError)
    assert t_err - emu.unplugged_at[0] < 0.1
    assert stats.disconnects == 1 and stats.reconnects == 1 and stats.connected
    before, after = sink.frames[:n_at_error], sink.frames[n_at_error:]
    assert_contiguous_slice(before, truth)
    assert_contiguous_slice(after, truth)  # exact again after reconnection


def test_socket_url_transport() -> None:
    with TouchBoardEmulator(rate_hz=RATE, tag_frames=True, transport="tcp") as emu:
        assert emu.port.startswith("socket://127.0.0.1:")
        with TouchBoardSensor("cap", {"port": emu.port}) as sensor:
            sink = attach(sensor)
            assert wait_for(lambda: len(sink.frames) >= 20)
    truth = emu.intact_frames()  # once the emulator's thread ended: all it logged
    assert_contiguous_slice(sink.frames, truth)


def test_loop_url_parses_what_is_written() -> None:
    from trialrunner.drivers.touchboard_wire import encode_frame

    frame = DataStreamFrame((0,) * 13, (40,) * 13, (20,) * 13, (650,) * 13, (652,) * 13, (2,) * 13)
    with TouchBoardSensor("cap", {"port": "loop://", "first_frame_timeout_s": 0}) as sensor:
        sink = attach(sensor)
        port = sensor._port
        assert port is not None
        port.write(b"error setting up MPR121\r\n" + encode_frame(frame) * 3)
        assert wait_for(lambda: len(sink.frames) == 3)
    assert [f.raw_counts for f in sink.frames] == [650] * 3


def test_a_subscriber_that_raises_is_reported_and_reading_goes_on() -> None:
    def bad(_: CapacitanceFrame) -> None:
        raise RuntimeError("subscriber bug")

    with TouchBoardEmulator(rate_hz=RATE) as emu, TouchBoardSensor("cap", {"port": emu.port}) as s:
        sink = attach(s)
        s.subscribe(bad)
        assert wait_for(lambda: len(sink.frames) >= 10)
    assert sink.errors and "subscriber bug" in str(sink.errors[0][1])


def test_bad_params_name_the_field() -> None:
    with pytest.raises(DriverParamsError) as info:
        TouchBoardSensor("cap", {"port": "loop://", "baudrate": 9600, "electrod": 1}, None)
    fields = [path for path, _ in info.value.problems]
    assert "baudrate" in fields and "electrod" in fields
    assert "params.baudrate" in str(info.value)
    with pytest.raises(DriverParamsError):
        TouchBoardSensor("cap", {"port": "loop://", "electrode": 13}, None)


def test_missing_port_fails_open_clearly_and_close_is_idempotent(tmp_path: Path) -> None:
    sensor = TouchBoardSensor("cap", {"port": str(tmp_path / "nope")}, None)
    with pytest.raises(DeviceError, match="cannot open"):
        sensor.open()
    assert not sensor.is_open
    sensor.close()
    with TouchBoardEmulator(rate_hz=RATE) as emu:
        sensor = TouchBoardSensor("cap", {"port": emu.port}, None)
        sensor.open()
        sensor.open()
        sensor.close()
        sensor.close()
        assert not sensor.is_open


def test_close_while_unplugged_is_prompt(tmp_path: Path) -> None:
    link = tmp_path / "tb"
    with TouchBoardEmulator(rate_hz=RATE, link=link) as emu:
        sensor = TouchBoardSensor("cap", {"port": str(link)}, None)
        sink = attach(sensor)
        sensor.open()
        emu.disconnect(5.0)
        assert wait_for(lambda: bool(sink.errors))
        t0 = time.monotonic()
        sensor.close()
        assert time.monotonic() - t0 < 0.5


def test_a_port_without_datastream_output_fails_open() -> None:
    master, slave = os.openpty()
    try:
        sensor = TouchBoardSensor("cap", {"port": os.ttyname(slave), "first_frame_timeout_s": 0.2})
        with pytest.raises(DeviceError, match="no DataStream frame"):
            sensor.open()
        assert not sensor.is_open
    finally:
        os.close(master)
        os.close(slave)


def test_an_error_subscriber_that_raises_does_not_escape_the_reader(tmp_path: Path) -> None:
    link = tmp_path / "tb"

    def bad(_: BaseException) -> None:
        raise RuntimeError("error subscriber bug")

    with TouchBoardEmulator(rate_hz=RATE, link=link) as emu:
        sensor = TouchBoardSensor("cap", {"port": str(link), "reconnect_interval_s": 0.05})
        frames: list[CapacitanceFrame] = []
        sensor.subscribe(frames.append)
        sensor.subscribe_errors(bad)
        with sensor:
            assert wait_for(lambda: len(frames) >= 5)
            emu.disconnect(0.2)
            assert wait_for(lambda: sensor.stats().disconnects == 1)
            n = len(frames)
            assert wait_for(lambda: len(frames) >= n + 5, timeout=3.0)  # the reader lived on
