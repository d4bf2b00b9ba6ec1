"""The ATI RDT driver against the emulator over UDP on 127.0.0.1, with every fault kind."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterable

import pytest
from devwait import wait_for
from hypothesis import given, settings
from hypothesis import strategies as st

from trialrunner.devices.base import DeviceError
from trialrunner.drivers._common import DriverParamsError
from trialrunner.drivers.ati_rdt import AtiRdtSensor
from trialrunner.drivers.ati_rdt_wire import (
    CMD_START_STREAMING,
    CMD_STOP,
    RECORD_SIZE,
    RdtFormatError,
    RdtRecord,
    decode_packet,
    decode_request,
    encode_record,
    encode_request,
    sequence_delta,
)
from trialrunner.drivers.units import LBF
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.types import ForceSample

CPF, CPT = 1_000_000, 2_000_000


class Sink:
    def __init__(self) -> None:
        self.samples: list[ForceSample] = []
        self.errors: list[tuple[float, BaseException]] = []

    def sample(self, s: ForceSample) -> None:
        self.samples.append(s)

    def error(self, e: BaseException) -> None:
        self.errors.append((time.monotonic(), e))


def connect(emu: AtiRdtEmulator, **extra: object) -> tuple[AtiRdtSensor, Sink]:
    params = {"host": "127.0.0.1", "port": emu.port, "counts_per_force": CPF}
    params |= {"counts_per_torque": CPT, **extra}
    sensor = AtiRdtSensor("ft", params, None)
    sink = Sink()
    sensor.subscribe(sink.sample)
    sensor.subscribe_errors(sink.error)
    sensor.open()
    return sensor, sink


def assert_exact(samples: list[ForceSample], records: Iterable[RdtRecord]) -> None:
    """Every published sample is exactly a record the box sent, in N and N·m."""
    sent = {r.rdt_sequence: r for r in records}
    assert samples
    for s in samples:
        assert s.sequence is not None
        r = sent[s.sequence]
        c = r.counts
        assert s.force == (c[0] / CPF, c[1] / CPF, c[2] / CPF)
        assert s.torque == (c[3] / CPT, c[4] / CPT, c[5] / CPT)
        assert s.status == r.status == 0
    seqs = [s.sequence or 0 for s in samples]
    assert seqs == sorted(set(seqs))


def test_streams_exact_samples_at_the_configured_rate() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 300)
            rate = sensor.measured_rate_hz
            assert emu.requests[0] == (CMD_START_STREAMING, 0)
        finally:
            sensor.close()
        assert wait_for(lambda: not emu.streaming)  # close() sent the stop request
        assert emu.requests[-1] == (CMD_STOP, 0)
    assert_exact(sink.samples, emu.sent)
    assert 1.0 < sink.samples[-1].force[2] < 4.5  # untared: the synthetic 1.2 N offset shows
    assert 500 < rate < 1500
    assert not sink.errors


def test_sequence_gaps_are_counted_not_faulted() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            for _ in range(3):
                emu.sequence_gap(5)
                time.sleep(0.02)
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 20)
            stats = sensor.stats()
        finally:
            sensor.close()
    assert stats.lost_records == 15
    assert_exact(sink.samples, emu.sent)
    assert not sink.errors


def test_a_counter_reset_is_followed_and_counted() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            emu.reset_sequence()
            assert wait_for(lambda: bool(emu.reboots))
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 20)
            stats = sensor.stats()
        finally:
            sensor.close()
    assert stats.sequence_restarts == 1 and stats.lost_records == 0
    sent = list(emu.sent)
    reboot = emu.reboots[0]
    seqs = [s.sequence or 0 for s in sink.samples]
    cut = next(i for i in range(1, len(seqs)) if seqs[i] < seqs[i - 1])
    assert_exact(sink.samples[:cut], sent[:reboot])
    assert_exact(sink.samples[cut:], sent[reboot:])
    assert seqs[cut] <= 3  # at most the two records that proved the restart were held back
    assert not sink.errors


def test_garbage_and_duplicate_packets_are_dropped_and_counted() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            for _ in range(4):
                emu.garbage(2)
                emu.duplicate(1)
                time.sleep(0.01)
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 20)
            stats = sensor.stats()
        finally:
            sensor.close()
    assert stats.malformed_packets == 8
    assert stats.stale_packets == 4
    assert stats.lost_records == 0
    assert_exact(sink.samples, emu.sent)
    assert not sink.errors


def test_status_error_is_reported_at_once_and_its_samples_withheld() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            emu.status_error(0x80000004, records=30)
            assert wait_for(lambda: bool(sink.errors))
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 20)  # healthy again: resumed
        finally:
            sensor.close()
    t_err, err = sink.errors[0]
    assert isinstance(err, DeviceError) and "0x80000004" in str(err)
    assert t_err - emu.status_sent_at[0] < 0.1
    assert len(sink.errors) == 1
    bad = {r.rdt_sequence for r in emu.sent if r.status}
    assert len(bad) == 30
    assert not bad & {s.sequence for s in sink.samples}
    assert_exact(sink.samples, emu.sent)


def test_silence_is_a_fault_within_a_control_period_and_streaming_restarts() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu, silence_error_s=0.05)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            t_cut = time.monotonic()
            emu.disconnect(0.3)
            assert wait_for(lambda: bool(sink.errors))
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 50, timeout=3.0)
            stats = sensor.stats()
        finally:
            sensor.close()
    t_err, err = sink.errors[0]
    assert "no records" in str(err)
    assert t_err - t_cut < 0.1
    assert stats.silences == 1
    assert [c for c, _ in emu.requests].count(CMD_START_STREAMING) >= 2  # re-requested
    reboot = emu.reboots[0]  # the box came back counting from 1: followed, not dropped
    sent = list(emu.sent)
    assert_exact(sink.samples[:n], sent[:reboot])
    assert_exact(sink.samples[n:], sent[reboot:])
    first_after = sink.samples[n].sequence
    assert first_after is not None and first_after < 100


def test_spike_and_freeze_come_through_exactly() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu)
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            emu.spike((0.0, 0.0, 25.0, 0.0, 0.0, 0.0), records=3)
            time.sleep(0.02)
            emu.freeze(0.03)
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 60)
        finally:
            sensor.close()
    assert_exact(sink.samples, emu.sent)
    assert sum(1 for s in sink.samples if s.force[2] > 20) == 3
    forces = [s.force for s in sink.samples]
    assert any(a == b == c for a, b, c in zip(forces, forces[1:], forces[2:], strict=False))


def test_device_bias_and_units() -> None:
    with AtiRdtEmulator(counts_per_force=CPF, counts_per_torque=CPT) as emu:
        sensor, sink = connect(emu, force_units="lbf")
        try:
            assert wait_for(lambda: len(sink.samples) >= 20)
            s = sink.samples[-1]
            assert s.sequence is not None
            # the emulator logs a record just after sending it: wait for the log, too
            assert wait_for(lambda: any(r.rdt_sequence == s.sequence for r in emu.sent))
            sent = {r.rdt_sequence: r.counts for r in emu.sent}
            assert s.force[0] == pytest.approx(sent[s.sequence][0] / CPF * LBF)
            sensor.device_bias()
            n = len(sink.samples)
            assert wait_for(lambda: len(sink.samples) >= n + 50)
        finally:
            sensor.close()
    assert abs(sink.samples[-1].force[0]) < 0.5  # biased on the box: near zero


def test_bad_params_and_idempotent_close() -> None:
    with pytest.raises(DriverParamsError) as info:
        AtiRdtSensor("ft", {"host": "127.0.0.1", "counts_per_force": 0}, None)
    assert info.value.problems[0][0] == "counts_per_force"
    with pytest.raises(DriverParamsError):
        AtiRdtSensor("ft", {"hots": "x"}, None)
    with AtiRdtEmulator() as emu:
        sensor, _ = connect(emu)
        sensor.close()
        sensor.close()
        assert not sensor.is_open


def test_wire_round_trip_and_rejections() -> None:
    assert decode_request(encode_request(CMD_START_STREAMING, 0)) == (CMD_START_STREAMING, 0)
    with pytest.raises(RdtFormatError):
        decode_request(b"\x12\x35" + bytes(6))
    with pytest.raises(RdtFormatError):
        decode_request(encode_request(0x0077))
    assert sequence_delta(10, 11) == 1 and sequence_delta(10, 14) == 4
    assert sequence_delta(2**32 - 1, 0) == 1  # wraps
    assert sequence_delta(10, 10) == 0 and sequence_delta(10, 9) == -1


records = st.builds(
    RdtRecord,
    st.integers(0, 2**32 - 1),
    st.integers(0, 2**32 - 1),
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.integers(-(2**31), 2**31 - 1)] * 6),
)


@settings(max_examples=200, deadline=None)
@given(st.lists(records, min_size=1, max_size=4))
def test_fuzz_records_round_trip(rs: list[RdtRecord]) -> None:
    assert decode_packet(b"".join(encode_record(r) for r in rs)) == rs


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_random_packets_decode_or_raise_format_error(data: bytes) -> None:
    try:
        out = decode_packet(data)
    except RdtFormatError:
        assert len(data) % RECORD_SIZE or not data
    else:
        assert len(out) * RECORD_SIZE == len(data)
        assert b"".join(encode_record(r) for r in out) == data


def test_no_box_fails_open_clearly() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # bound but silent: a box that never answers
        params = {"host": "127.0.0.1", "port": port, "first_record_timeout_s": 0.2}
        sensor = AtiRdtSensor("ft", params, None)
        with pytest.raises(DeviceError, match="no RDT records"):
            sensor.open()
        assert not sensor.is_open


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(-(2**31) + 1, 2**31 - 1))
def test_fuzz_sequence_delta_is_the_signed_distance(last: int, k: int) -> None:
    assert sequence_delta(last, (last + k) % 2**32) == k
