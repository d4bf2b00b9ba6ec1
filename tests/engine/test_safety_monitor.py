"""The safety monitor on its own: the force stop, the latch, the gate, the watchdogs."""

from __future__ import annotations

import threading

import pytest

from trialrunner.clock import SimClock
from trialrunner.devices.base import DeviceError, RobotAdapter
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import ForceSample, Pose, SafetyStop, StopReason


class RecordingRobot(RobotAdapter):
    """A robot that records every call, in order (the monitor is the unit under test)."""

    def __init__(self) -> None:
        super().__init__("recording")
        self.calls: list[tuple[str, Pose | None]] = []
        self.position = Pose((0.0, 0.0, 0.0))
        self.fail_moves = False

    def _open_device(self) -> None: ...

    def pose(self) -> Pose:
        return self.position

    def _move_to(self, target: Pose) -> None:
        if self.fail_moves:
            raise DeviceError("joint limit")
        self.calls.append(("move", target))
        self.position = target

    def _halt(self) -> None:
        self.calls.append(("halt", None))


@pytest.fixture
def rig(untared):
    """A monitor whose F/T has been tared at rest (zero offset)."""
    untared[2].set_bias((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    return untared


@pytest.fixture
def untared():
    clock = SimClock()
    robot = RecordingRobot()
    robot.open()
    stops: list[SafetyStop] = []
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(SafetySpec()), clock, max_speed_m_s=0.25,
        on_stop=stops.append,
    )  # fmt: skip
    yield clock, robot, monitor, stops
    robot.close()


def ft(t: float, fz: float) -> ForceSample:
    return ForceSample(t, (0.0, 0.0, fz), (0.0, 0.0, 0.0))


def test_force_stop_halts_on_the_very_sample_over_the_limit(rig) -> None:
    _clock, robot, monitor, stops = rig
    for i, fz in enumerate([1.0, 5.0, 9.99, 10.0]):  # 10.0 is not *over* 10 N
        monitor.on_ft(ft(i * 0.01, fz))
        assert monitor.stopped is None
    assert robot.calls == []
    monitor.on_ft(ft(0.05, 10.01))
    assert robot.calls == [("halt", None)]  # halted inside on_ft, before it returned
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.FORCE_LIMIT
    assert monitor.stopped.t == 0.05 and stops == [monitor.stopped]


def test_before_the_first_tare_forces_count_from_the_first_sample(untared) -> None:
    """An untared offset is no force on anyone: a sensor reading 6.7 N at rest must
    not stop a 2 N study at its first sample (the offset can only be tared after it),
    and a push of more than the limit beyond that first sample still stops."""
    _clock, robot, monitor, _stops = untared
    monitor.configure(SafetyLimits.from_spec(SafetySpec(force_limit_n=2.0)))
    for i, fz in enumerate([-6.7, -6.6, -5.0, -4.75]):  # up to 1.95 N over the first
        monitor.on_ft(ft(i * 0.01, fz))
    assert monitor.stopped is None and robot.calls == []
    monitor.on_ft(ft(0.04, -4.6))  # 2.1 N over the first sample
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.FORCE_LIMIT
    assert robot.calls == [("halt", None)]


def test_a_non_finite_first_sample_is_no_reference(untared) -> None:
    _, _, monitor, _ = untared
    monitor.on_ft(ft(0.0, float("nan")))
    assert monitor.stopped is not None  # a stop, and the next finite sample is the reference
    assert monitor.on_ft(ft(0.01, 3.0)).magnitude_n == 0.0


def test_force_is_tared_on_the_host(rig) -> None:
    _, _robot, monitor, _ = rig
    monitor.set_bias((0.0, 0.0, -8.0), (0.0, 0.0, 0.0))  # the garment's weight
    tared = monitor.on_ft(ft(0.0, -9.0))
    assert tared.magnitude_n == pytest.approx(1.0)
    monitor.on_ft(ft(0.01, 3.0))  # 11 N above the tare
    assert monitor.stopped is not None


def test_nan_force_is_a_stop(rig) -> None:
    _, _, monitor, _ = rig
    monitor.on_ft(ft(0.0, float("nan")))
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.FORCE_LIMIT


def test_stop_latches_and_refuses_every_command_until_acknowledged(rig) -> None:
    _, robot, monitor, _ = rig
    monitor.on_ft(ft(0.0, 20.0))
    robot.calls.clear()
    for _ in range(3):
        assert monitor.command(Pose((0.001, 0.0, 0.0))).sent is None
    monitor.on_ft(ft(0.01, 0.0))  # force back to zero does not clear the latch
    assert monitor.command(Pose((0.001, 0.0, 0.0))).sent is None
    assert [c for c in robot.calls if c[0] == "move"] == []
    stale = monitor.stopped
    monitor.trip(StopReason.OPERATOR, 0.02, "a later trip keeps the first stop")
    assert monitor.stopped is stale
    assert not monitor.acknowledge(SafetyStop(StopReason.FORCE_LIMIT, 0.0, "another stop"))
    assert monitor.command(Pose((0.001, 0.0, 0.0))).sent is None  # a stale ack clears nothing
    assert monitor.acknowledge(stale)
    assert monitor.command(Pose((0.001, 0.0, 0.0))).sent is not None


def test_only_the_first_stop_is_kept_but_every_trip_halts(rig) -> None:
    _, robot, monitor, stops = rig
    monitor.on_ft(ft(0.0, 20.0))
    monitor.trip(StopReason.OPERATOR, 0.1, "second")
    assert [c[0] for c in robot.calls] == ["halt", "halt"]
    assert len(stops) == 1 and stops[0].reason is StopReason.FORCE_LIMIT


def test_stale_force_and_capacitance(rig) -> None:
    _clock, robot, monitor, _ = rig
    monitor.watch(ft=True, capacitance=True)
    monitor.on_ft(ft(0.0, 0.0))
    monitor.on_capacitance_time(0.0)
    monitor.check_watchdogs(0.09)
    assert monitor.stopped is None
    monitor.on_capacitance_time(0.1)
    monitor.check_watchdogs(0.11)  # F/T last seen at 0.0: 0.11 s > 0.1 s
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.STALE_FT
    assert robot.calls[-1] == ("halt", None)

    assert monitor.acknowledge(monitor.stopped)
    monitor.on_ft(ft(0.3, 0.0))
    monitor.check_watchdogs(0.36)  # capacitance last at 0.1: 0.26 s > 0.25 s
    assert monitor.stopped is not None
    assert monitor.stopped.reason is StopReason.STALE_CAPACITANCE


def test_watchdogs_count_from_when_they_are_armed(rig) -> None:
    clock, _, monitor, _ = rig
    clock.sleep_until(5.0)
    monitor.watch(ft=True, capacitance=False)
    monitor.check_watchdogs(5.05)
    assert monitor.stopped is None
    monitor.check_watchdogs(5.2)
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.STALE_FT


def test_gate_clamps_the_vertical_step_and_the_speed(rig) -> None:
    clock, _robot, monitor, _ = rig
    r = monitor.command(Pose((0.0, 0.0, -0.10)))  # 10 cm down in one command
    assert r.clamped and r.sent is not None
    assert r.sent.z == pytest.approx(-0.02)  # max_z_step_cm = 2
    clock.sleep_until(0.01)
    r = monitor.command(Pose((0.5, 0.0, -0.02)))  # 50 cm in 10 ms
    assert r.clamped and r.sent is not None
    assert r.sent.x == pytest.approx(0.25 * 0.01)  # the rig's 25 cm/s


def test_workspace_bound_halts(rig) -> None:
    clock, robot, monitor, _ = rig
    monitor.set_origin(Pose((0.0, 0.0, 0.0)))
    monitor.command(Pose((0.0, 0.0, 0.01)))
    robot.position = Pose((0.0, 0.095, 0.0))
    monitor.halt()
    robot.calls.clear()
    clock.sleep_until(0.2)
    assert monitor.command(Pose((0.0, 0.101, 0.0))).sent is None  # y bound is 10 cm
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.WORKSPACE
    assert robot.calls == [("halt", None)]


def test_adapter_exception_halts(rig) -> None:
    _, robot, monitor, _ = rig
    robot.fail_moves = True
    assert monitor.command(Pose((0.0, 0.0, 0.001))).sent is None
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.ADAPTER_ERROR
    assert robot.calls == [("halt", None)]


def test_a_halt_that_races_a_command_wins(rig) -> None:
    """A trip from the F/T thread while move_to is in flight is followed by a halt."""
    _, robot, monitor, _ = rig
    in_move, release = threading.Event(), threading.Event()
    original = robot._move_to

    def slow_move(target: Pose) -> None:
        in_move.set()
        release.wait(5)
        original(target)

    robot._move_to = slow_move  # type: ignore[method-assign]
    sender = threading.Thread(target=monitor.command, args=(Pose((0.0, 0.0, 0.001)),))
    sender.start()
    assert in_move.wait(5)
    monitor.on_ft(ft(0.0, 50.0))  # does not wait for the command lock
    assert robot.calls[0] == ("halt", None)
    release.set()
    sender.join(5)
    assert robot.calls[-1] == ("halt", None)  # the late move is undone by a second halt


def test_a_tare_counts_forces_from_its_own_first_sample(rig) -> None:
    """A gown hung on the tool after the last tare (2.5 N more along z) is no force on
    anyone while the next tare is taken; a push of more than the limit during it is."""
    _clock, robot, monitor, _stops = rig  # tared at zero
    monitor.configure(SafetyLimits.from_spec(SafetySpec(force_limit_n=2.0)))
    monitor.rebase_force()  # Streams.start_tare, at each attempt's tare
    for i, fz in enumerate([-2.5, -2.55, -4.45]):  # within 1.95 N of the tare's first
        monitor.on_ft(ft(i * 0.01, fz))
    assert monitor.stopped is None and robot.calls == []
    monitor.on_ft(ft(0.03, -4.6))  # 2.1 N beyond it
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.FORCE_LIMIT


def test_a_stall_whose_samples_are_read_before_the_watchdog_runs_is_no_stop(rig) -> None:
    """After a stall the reader may deliver the buffered samples before the watchdog
    runs: nothing is missing, each buffered force is checked as it is read, and the
    arm held its last setpoint meanwhile (no setpoint was sent). The stall is logged
    and remembered (a detector of missing data firing now blames the host), not a stop."""
    _clock, _robot, monitor, _ = rig
    monitor.watch(ft=True, capacitance=False)
    monitor.scheduled(1.0)
    monitor.on_ft(ft(1.15, 0.0))  # the reader caught up first
    monitor.scheduled(1.15)
    monitor.check_watchdogs(1.15)
    assert monitor.stopped is None
    assert monitor.host_stall(1.15, 0.2) == pytest.approx(0.15)
    monitor.on_ft(ft(1.16, 11.0))  # a buffered sample over the limit still stops
    assert monitor.stopped is not None and monitor.stopped.reason is StopReason.FORCE_LIMIT
