"""The ATI Net CAN OEM driver against the emulator on a python-can virtual bus."""

from __future__ import annotations

import itertools
import struct
import time
from collections.abc import Iterator

import can
import numpy as np
import pytest
from devwait import wait_for
from hypothesis import given, settings
from hypothesis import strategies as st

from trialrunner.devices.base import DeviceError
from trialrunner.drivers._common import DriverParamsError
from trialrunner.drivers.ati_can import AtiNetCanSensor
from trialrunner.drivers.ati_can_wire import (
    AnswerCollector,
    CanFormatError,
    can_id,
    decode_counts,
    decode_firmware,
    decode_matrix_row,
    decode_sg,
    describe_status,
    encode_matrix_row,
    encode_sg,
    split_id,
)
from trialrunner.drivers.units import LBF
from trialrunner.emulators.ati_can import AtiCanEmulator
from trialrunner.types import ForceSample

_channels = itertools.count()


class Sink:
    def __init__(self) -> None:
        self.samples: list[ForceSample] = []
        self.errors: list[tuple[float, BaseException]] = []

    def sample(self, s: ForceSample) -> None:
        self.samples.append(s)

    def error(self, e: BaseException) -> None:
        self.errors.append((time.monotonic(), e))


@pytest.fixture
def channel() -> str:
    return f"ati-test-{next(_channels)}"  # a fresh virtual bus per test


@pytest.fixture
def emu(channel: str) -> Iterator[AtiCanEmulator]:
    with AtiCanEmulator(channel=channel) as e:
        yield e


def sensor_on(channel: str, **extra: object) -> tuple[AtiNetCanSensor, Sink]:
    params = {"interface": "virtual", "channel": channel, "rate_hz": 500, **extra}
    sensor = AtiNetCanSensor("ft", params, None)
    sink = Sink()
    sensor.subscribe(sink.sample)
    sensor.subscribe_errors(sink.error)
    return sensor, sink


def expected(emu: AtiCanEmulator) -> list[tuple[float, ...]]:
    """The wrench of every healthy answer the board sent, computed independently."""
    m = np.array(emu.matrix)
    k = np.array([emu.counts_per_force] * 3 + [emu.counts_per_torque] * 3, dtype=float)
    return [tuple(m @ np.array(sg) / k) for status, sg in emu.sent_sg if status == 0]


def assert_contiguous_exact(
    samples: list[ForceSample], emu: AtiCanEmulator, timeouts: int = 0
) -> None:
    """Every published sample is, exactly and in order, an answer the board sent, with
    none left out but the answers of polls the driver gave up on (``timeouts``: on a
    busy machine an answer can come after the driver stopped waiting for it)."""
    truth = expected(emu)
    got = [s.force + s.torque for s in samples]
    assert got
    start = min(
        range(len(truth)),
        key=lambda i: max(abs(a - b) for a, b in zip(truth[i], got[0], strict=True)),
    )
    i, skipped = start, 0
    for g in got:
        while i < len(truth) and g != pytest.approx(truth[i], rel=1e-12, abs=1e-12):
            i, skipped = i + 1, skipped + 1
        assert i < len(truth), f"sample {g} is no answer the board sent (after {skipped} skipped)"
        i += 1
    assert skipped <= timeouts, f"{skipped} answers left out, {timeouts} polls timed out"


def test_connect_reads_calibration_and_streams_exact_samples(
    channel: str, emu: AtiCanEmulator
) -> None:
    sensor, sink = sensor_on(channel)
    with sensor:
        cal = sensor.calibration
        assert cal is not None
        assert cal.matrix == emu.matrix
        assert (cal.counts_per_force, cal.counts_per_torque) == (1000, 1000)
        assert (cal.force_units, cal.torque_units) == ("N", "N-m")
        assert str(cal.firmware) == "3.1.42"
        assert wait_for(lambda: len(sink.samples) >= 100)
        rate = sensor.measured_rate_hz
        stats = sensor.stats()
    assert_contiguous_exact(sink.samples, emu, stats.timeouts)
    # the rate said is the rate that came (a loaded machine polls slower: not a fault)
    span = sink.samples[-1].t - sink.samples[0].t
    assert rate < 700 and rate == pytest.approx((len(sink.samples) - 1) / span, rel=0.5)
    assert all(s.sequence is None and s.status == 0 for s in sink.samples)
    assert not sink.errors


def test_matrix_is_applied_the_right_way_round(channel: str) -> None:
    wrench = (3.0, -2.0, 7.5, 0.2, -0.1, 0.05)
    with AtiCanEmulator(lambda t: wrench, channel=channel) as emu:
        sensor, sink = sensor_on(channel)
        with sensor:
            assert wait_for(lambda: len(sink.samples) >= 5)
    last = sink.samples[-1]
    assert last.force == pytest.approx(wrench[:3], abs=0.02)  # within a gauge count or two
    assert last.torque == pytest.approx(wrench[3:], abs=0.001)
    assert emu.requests.count(0x2) == 6  # six matrix rows were read


def test_status_error_is_reported_with_its_bits_and_samples_withheld(
    channel: str, emu: AtiCanEmulator
) -> None:
    sensor, sink = sensor_on(channel)
    with sensor:
        assert wait_for(lambda: len(sink.samples) >= 10)
        emu.status_error(0x8040, polls=20)
        assert wait_for(lambda: bool(sink.errors))
        n = len(sink.samples)
        assert wait_for(lambda: len(sink.samples) >= n + 20)
    t_err, err = sink.errors[0]
    assert "0x8040" in str(err) and "bad active calibration" in str(err)
    assert t_err - emu.status_sent_at[0] < 0.1
    assert len(sink.errors) == 1
    assert_contiguous_exact(sink.samples[:n], emu)
    assert_contiguous_exact(sink.samples[n:], emu)


def test_unplugged_sensor_faults_within_a_control_period_then_resumes(
    channel: str, emu: AtiCanEmulator
) -> None:
    sensor, sink = sensor_on(channel, silence_error_s=0.05)
    with sensor:
        assert wait_for(lambda: len(sink.samples) >= 10)
        t_cut = time.monotonic()
        emu.disconnect(0.3)
        assert wait_for(lambda: bool(sink.errors))
        n = len(sink.samples)
        assert wait_for(lambda: len(sink.samples) >= n + 20, timeout=3.0)
        stats = sensor.stats()
    t_err, err = sink.errors[0]
    assert "no answer" in str(err)
    assert t_err - t_cut < 0.1
    assert stats.silences == 1 and stats.timeouts > 0
    assert_contiguous_exact(sink.samples[n:], emu, stats.timeouts)


def test_malformed_frames_and_half_answers_are_skipped(channel: str, emu: AtiCanEmulator) -> None:
    sensor, sink = sensor_on(channel)
    with sensor, can.Bus(interface="virtual", channel=channel) as other_node:
        assert wait_for(lambda: len(sink.samples) >= 10)
        for i in range(5):
            emu.garbage(2)
            emu.half_answers(1)
            noise = can.Message(arbitration_id=0x123 + i, data=b"\x00" * 8, is_extended_id=False)
            other_node.send(noise)
            time.sleep(0.03)  # each half answer costs a 10 ms timeout: leave good polls between
        n = len(sink.samples)
        assert wait_for(lambda: len(sink.samples) >= n + 20)
        stats = sensor.stats()
    assert stats.unexpected_frames >= 10
    assert stats.timeouts >= 1
    assert_contiguous_exact(sink.samples, emu, stats.timeouts)
    assert not sink.errors


def test_spike_and_freeze(channel: str, emu: AtiCanEmulator) -> None:
    sensor, sink = sensor_on(channel)
    with sensor:
        assert wait_for(lambda: len(sink.samples) >= 10)
        emu.spike((0.0, 0.0, 30.0, 0.0, 0.0, 0.0), polls=3)
        time.sleep(0.02)
        emu.freeze(0.05)
        n = len(sink.samples)
        assert wait_for(lambda: len(sink.samples) >= n + 40)
    assert sum(1 for s in sink.samples if s.force[2] > 25) == 3
    forces = [s.force for s in sink.samples]
    assert any(a == b == c for a, b, c in zip(forces, forces[1:], forces[2:], strict=False))
    assert_contiguous_exact(sink.samples, emu)


def test_units_and_calibration_selection(channel: str) -> None:
    with AtiCanEmulator(lambda t: (1.0, 0, 0, 0, 0, 0), channel=channel, unit_codes=(1, 1)) as emu:
        sensor, sink = sensor_on(channel, calibration_index=3)
        with sensor:
            assert wait_for(lambda: len(sink.samples) >= 5)
        assert emu.active_calibration == 3
    assert sink.samples[-1].force[0] == pytest.approx(LBF, abs=0.05)  # 1 "lbf" read as N


def test_no_sensor_fails_open_and_releases_the_bus(channel: str) -> None:
    sensor, _ = sensor_on(channel, connect_timeout_s=0.05)
    with pytest.raises(DeviceError, match="no answer to opcode 0xf"):
        sensor.open()
    assert not sensor.is_open
    sensor.close()


def test_bad_params() -> None:
    with pytest.raises(DriverParamsError) as info:
        AtiNetCanSensor("ft", {"channel": "x", "base_id": 0x80, "bitrate": 9600}, None)
    assert {p for p, _ in info.value.problems} == {"base_id", "bitrate"}
    with pytest.raises(DeviceError, match="cannot open bus"):
        AtiNetCanSensor("ft", {"interface": "no-such-iface", "channel": "x"}, None).open()


def test_ids_and_codec() -> None:
    assert can_id(0x20, 0x0) == 0x200 and can_id(0x20, 0x1) == 0x201
    assert split_id(0x20F) == (0x20, 0xF)
    with pytest.raises(ValueError):
        can_id(0x80, 0)
    a, b = encode_sg(0, (1, -2, 3, -4, 5, -32768))
    assert a == struct.pack(">Hhhh", 0, 1, 3, 5) and b == struct.pack(">hhh", -2, -4, -32768)
    assert decode_sg(a, b) == (0, (1, -2, 3, -4, 5, -32768))
    with pytest.raises(CanFormatError):
        decode_counts(struct.pack(">II", 0, 10))
    assert str(decode_firmware(bytes([2, 5, 0, 7]))) == "2.5.7"
    assert describe_status(0x8001) == "watchdog reset, any error"


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=10), st.binary(max_size=10))
def test_fuzz_sg_answers_decode_exactly_or_raise(a: bytes, b: bytes) -> None:
    try:
        status, sg = decode_sg(a, b)
    except CanFormatError:
        assert (len(a), len(b)) != (8, 6)
    else:
        assert encode_sg(status, sg) == (a, b)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(width=32, allow_nan=False), min_size=6, max_size=6))
def test_fuzz_matrix_rows_round_trip(row: list[float]) -> None:
    assert decode_matrix_row(encode_matrix_row(tuple(row))) == tuple(row)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.binary(max_size=8), min_size=3, max_size=3))
def test_fuzz_matrix_answers_never_half_decode(parts: list[bytes]) -> None:
    try:
        row = decode_matrix_row((parts[0], parts[1], parts[2]))
    except CanFormatError:
        assert any(len(p) != 8 for p in parts)
    else:
        assert len(row) == 6


frames = st.tuples(st.integers(0, 0x1FFFFFFF), st.booleans(), st.binary(max_size=8))
ANSWER = [
    (0x200, encode_sg(0, (1, 2, 3, 4, 5, 6))[0]),
    (0x201, encode_sg(0, (1, 2, 3, 4, 5, 6))[1]),
]


@settings(max_examples=300, deadline=None)
@given(st.lists(frames, max_size=12), st.lists(frames, max_size=12), st.lists(frames, max_size=4))
def test_fuzz_random_frames_around_an_answer(
    before: list[tuple[int, bool, bytes]],
    between: list[tuple[int, bool, bytes]],
    after: list[tuple[int, bool, bytes]],
) -> None:
    collector = AnswerCollector(0x20, [(0x0, 8), (0x1, 6)])
    stream = [*before, (ANSWER[0][0], False, ANSWER[0][1]), *between]
    stream += [(ANSWER[1][0], False, ANSWER[1][1]), *after]
    for arb, ext, data in stream:
        collector.offer(arb, ext, data)
    assert collector.done
    # whatever was accepted has the answer's IDs and lengths, in order
    assert [len(p) for p in collector.parts] == [8, 6]
    impostor = any(
        not ext and (arb, len(d)) in ((0x200, 8), (0x201, 6)) for arb, ext, d in before + between
    )
    if not impostor:
        assert collector.parts == [ANSWER[0][1], ANSWER[1][1]]
