"""Halts that fail or hang, a blocking adapter, a raising subscriber and a frozen F/T
stream, on the path a real device uses: the ATI RDT emulator on 127.0.0.1, the real
driver's reader thread, the safety monitor, its halter and watchdog threads, the
wall clock."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from trialrunner.emulators.faults import apply_fault
from trialrunner.safety import SafetyMonitor, SafetyWatchdog, WatchdogLimits
from trialrunner.types import Pose, SafetyStop, StopReason

from .conftest import RdtChain, rdt_chain
from .robots import BenchArm


def wait_for(cond: Callable[[], bool], timeout: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.002)
    return cond()


def real_stop(monitor: SafetyMonitor, timeout: float = 5.0) -> SafetyStop | None:
    """The first stop that is not ``host_stall``: on an overloaded machine this process
    may not be scheduled, and that stop (labelled as the machine's) is acknowledged
    here, as the simulated operator would, so the fault under test is the one seen."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        stop = monitor.stopped
        if stop is not None and stop.reason is not StopReason.HOST_STALL:
            return stop
        if stop is not None:
            monitor.acknowledge(stop)
        time.sleep(0.002)
    return None


def streaming(chain: RdtChain) -> None:
    assert wait_for(lambda: chain.streams.live.ft_samples > 100), "the RDT stream must run"


def test_a_force_stop_with_a_hanging_halt_never_blocks_the_reader_and_escalates() -> None:
    robot = BenchArm(halt="hang")
    limits = WatchdogLimits(halt_timeout_s=0.1, halt_retries=1)
    with rdt_chain(robot, limits) as chain:
        streaming(chain)
        stops: list[SafetyStop] = []
        chain.monitor.add_listener(stops.append)
        chain.emulator.spike((0.0, 0.0, 30.0, 0.0, 0.0, 0.0), records=1)
        assert wait_for(lambda: bool(robot.halts))
        first = chain.monitor.stopped
        assert first is not None and first.reason is StopReason.FORCE_LIMIT
        samples = chain.streams.live.ft_samples
        # the halt hangs in the halter's thread; the reader goes on delivering samples
        assert wait_for(lambda: chain.streams.live.ft_samples > samples + 100, 2.0)
        stop = wait_for(lambda: chain.monitor.stopped is not first, 2.0)
        escalated = chain.monitor.stopped
        assert stop and escalated is not None
        assert escalated.reason is StopReason.HALT_FAILED
        assert "HARDWARE EMERGENCY STOP" in escalated.detail and "force_limit" in escalated.detail
        assert [s.reason for s in stops] == [StopReason.FORCE_LIMIT, StopReason.HALT_FAILED]
        assert wait_for(lambda: len(robot.halts) >= 2)  # retried on a fresh thread
        assert chain.monitor.command(Pose((0.55, -0.5, 1.0))).sent is None


def test_a_halt_that_raises_is_retried_then_escalated(rdt: RdtChain) -> None:
    rdt.robot.halt_mode = "raise"
    streaming(rdt)
    rdt.emulator.spike((0.0, 0.0, 30.0, 0.0, 0.0, 0.0), records=1)
    assert wait_for(
        lambda: (
            rdt.monitor.stopped is not None and rdt.monitor.stopped.reason is StopReason.HALT_FAILED
        )
    )
    limits = rdt.monitor.watchdogs
    assert len(rdt.robot.halts) >= limits.halt_retries + 1
    assert len(rdt.monitor.halt_errors) == len(rdt.robot.halts)
    assert "refused the stop" in rdt.monitor.stopped.detail  # type: ignore[union-attr]


def test_a_subscriber_that_raises_halts_as_a_sensor_error(rdt: RdtChain) -> None:
    streaming(rdt)

    def broken(sample: object) -> None:
        raise ValueError("a bug in a live view")

    rdt.sensor.subscribe(broken)
    assert wait_for(lambda: rdt.monitor.stopped is not None)
    stop = rdt.monitor.stopped
    assert stop is not None and stop.reason is StopReason.SENSOR_ERROR
    assert "a bug in a live view" in stop.detail
    assert wait_for(lambda: bool(rdt.robot.halts))  # on the halter's thread


def test_a_frozen_force_torque_stream_halts(rdt: RdtChain) -> None:
    streaming(rdt)
    assert rdt.monitor.stopped is None  # a live, noisy stream is never taken for frozen
    frozen_at = time.monotonic()
    apply_fault(rdt.emulator, "freeze 2")
    stop = real_stop(rdt.monitor, 1.5)
    assert stop is not None and stop.reason is StopReason.FROZEN_FT
    assert wait_for(lambda: bool(rdt.robot.halts))  # on the halter's thread
    assert rdt.robot.halts[0] - frozen_at < 1.0  # 25 samples at 1 kHz


def test_the_status_word_is_a_force_torque_fault(rdt: RdtChain) -> None:
    streaming(rdt)
    apply_fault(rdt.emulator, "status")
    stop = real_stop(rdt.monitor)
    assert stop is not None and stop.reason is StopReason.FT_FAULT  # not "stale"


def test_a_blocking_move_to_is_halted_by_the_watchdog() -> None:
    """The engine's thread blocked inside the adapter checks nothing; the watchdog
    thread notices the control loop's silence and halts through the halter."""
    from trialrunner.clock import WallClock
    from trialrunner.inputs.protocol.model import SafetySpec
    from trialrunner.safety.limits import SafetyLimits

    robot = BenchArm(move="block")
    clock = WallClock()
    limits = WatchdogLimits(control_overrun_s=0.1)
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(SafetySpec()), clock, max_speed_m_s=0.1,
        watchdogs=limits, threaded_halt=True,
    )  # fmt: skip

    def control_loop() -> None:
        monitor.heartbeat()
        monitor.command(Pose((0.551, -0.5, 1.0)))  # blocks in the adapter

    with robot, SafetyWatchdog(monitor):
        loop = threading.Thread(target=control_loop)
        loop.start()
        assert robot.moving.wait(2.0)
        blocked_at = time.monotonic()
        assert wait_for(lambda: bool(robot.halts) and monitor.stopped is not None, 2.0)
        stop = monitor.stopped
        assert stop is not None and stop.reason is StopReason.CONTROL_OVERRUN
        assert robot.halts[0] - blocked_at < 1.0
        robot.release.set()
        loop.join(2.0)
    monitor.close()


def test_a_frozen_touch_board_halts_counting_frames() -> None:
    """The MPR121 FDAT may hold still at rest, so the window counts frames: at 200 Hz
    the default 180 frames is 0.9 s; a 2 s freeze is caught, a live stream is not."""
    from trialrunner.clock import WallClock
    from trialrunner.drivers.touchboard import TouchBoardSensor
    from trialrunner.emulators.touchboard import TouchBoardEmulator
    from trialrunner.engine.params import SensorModel
    from trialrunner.engine.streams import Streams
    from trialrunner.inputs.protocol.model import SafetySpec, SensorModelSpec
    from trialrunner.safety.limits import SafetyLimits

    robot = BenchArm()
    clock = WallClock()
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(SafetySpec()), clock, max_speed_m_s=0.1,
        threaded_halt=True,
    )  # fmt: skip
    streams = Streams(monitor, SensorModel.from_spec(SensorModelSpec()), clock.to_ns)
    with (
        robot,
        TouchBoardEmulator(rate_hz=200.0, clock=clock.now) as emu,
        TouchBoardSensor("cap", {"port": emu.port, "nominal_rate_hz": 200}, clock) as sensor,
    ):
        sensor.subscribe(streams.on_capacitance)
        sensor.subscribe_errors(streams.on_capacitance_error)
        assert wait_for(lambda: streams.live.cap_frames > 250)  # longer than the window
        assert monitor.stopped is None
        frames = streams.live.cap_frames
        apply_fault(emu, "freeze 2")
        stop = real_stop(monitor, 5.0)
        assert stop is not None and stop.reason is StopReason.FROZEN_CAPACITANCE
        assert wait_for(lambda: bool(robot.halts))
        assert streams.live.cap_frames - frames <= 180 + 40  # caught at the window
    monitor.close()


class FaultyArm(BenchArm):
    """An arm that reports its own fault on a command, or whose state stops arriving."""

    def __init__(self, clock: object) -> None:
        super().__init__()
        self.clock = clock
        self.fault: Exception | None = None
        self.stamped: float | None = None

    def _move_to(self, target: Pose) -> None:
        if self.fault is not None:
            raise self.fault

    def state_time(self) -> float | None:
        return self.stamped


def _faulty() -> tuple[FaultyArm, SafetyMonitor]:
    from trialrunner.clock import WallClock
    from trialrunner.inputs.protocol.model import SafetySpec
    from trialrunner.safety.limits import SafetyLimits

    clock = WallClock()
    robot = FaultyArm(clock)
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(SafetySpec()), clock, max_speed_m_s=0.1,
        watchdogs=WatchdogLimits(stale_robot_state_s=0.1), threaded_halt=True,
    )  # fmt: skip
    return robot, monitor


def test_the_robots_own_fault_and_a_lost_connection_have_their_own_stop_reasons() -> None:
    from trialrunner.devices.base import RobotConnectionError, RobotFault

    for error, reason in (
        (RobotFault("protective stop"), StopReason.ROBOT_FAULT),
        (RobotConnectionError("websocket closed"), StopReason.ROBOT_CONNECTION),
        (RuntimeError("a bug"), StopReason.ADAPTER_ERROR),
    ):
        robot, monitor = _faulty()
        with robot:
            robot.fault = error
            assert monitor.command(Pose((0.551, -0.5, 1.0))).sent is None
            assert wait_for(lambda r=robot: bool(r.halts))  # type: ignore[misc]
            stop = monitor.stopped
            assert stop is not None and stop.reason is reason
        monitor.close()


def test_a_stale_robot_state_halts_from_the_watchdog_thread() -> None:
    robot, monitor = _faulty()
    with robot, SafetyWatchdog(monitor):
        robot.stamped = monitor.now()
        monitor.heartbeat()  # an attempt runs
        for _ in range(20):  # fresh state and ticks: nothing happens
            robot.stamped = monitor.now()
            monitor.heartbeat()
            time.sleep(0.005)
        assert monitor.stopped is None
        # the state stops arriving while the loop still ticks
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            stop = monitor.stopped
            if stop is not None and stop.reason is not StopReason.HOST_STALL:
                break
            if stop is not None:  # an overloaded machine's stop, labelled as such
                monitor.acknowledge(stop)
            monitor.heartbeat()
            time.sleep(0.005)
        stop = monitor.stopped
        assert stop is not None and stop.reason is StopReason.ROBOT_CONNECTION
        assert wait_for(lambda: bool(robot.halts))
    monitor.close()


def test_the_console_banner_of_a_failed_halt_sends_the_operator_to_the_emergency_stop() -> None:
    from tests.console.test_view import plain, snap
    from trialrunner.console.view import live_screen

    stop = SafetyStop(
        StopReason.HALT_FAILED, 3.0, "halt did not return within 0.201 s (it hangs) "
        "(stopping for force_limit: |F| = 30.00 N); USE THE HARDWARE EMERGENCY STOP",
    )  # fmt: skip
    lines = plain(live_screen(snap(stop=stop)))
    assert max(map(len, lines)) <= 80
    text = " ".join(" ".join(line.strip("┃ ").split()) for line in lines)
    assert "HALT FAILED: PRESS THE HARDWARE EMERGENCY STOP NOW" in text


def test_a_halt_still_running_after_its_budget_is_halt_failed_even_with_no_watchdog() -> None:
    """The engine's halt (the end of a motion) waits for the halt to finish or be
    escalated; if neither happens within its retries' budget (the watchdog thread
    that escalates a hang late, or not running), the halt failed: the next motion is
    refused. Seen in CI at load: the engine moved on while the halt still hung."""
    from trialrunner.clock import WallClock
    from trialrunner.inputs.protocol.model import SafetySpec
    from trialrunner.safety.limits import SafetyLimits

    robot = BenchArm(halt="hang")
    monitor = SafetyMonitor(
        robot, SafetyLimits.from_spec(SafetySpec()), WallClock(), max_speed_m_s=0.1,
        watchdogs=WatchdogLimits(halt_timeout_s=0.1, halt_retries=1), threaded_halt=True,
    )  # fmt: skip
    with robot:  # no SafetyWatchdog: nothing calls check() to escalate the hang
        t0 = time.monotonic()
        monitor.halt()
        waited = time.monotonic() - t0
        stop = monitor.stopped
        assert stop is not None and stop.reason is StopReason.HALT_FAILED
        assert "did not finish within 0.40 s" in stop.detail
        assert 0.4 <= waited < 2.0
        assert monitor.command(Pose((0.551, -0.5, 1.0))).sent is None  # nothing moves
        robot.release.set()
    monitor.close()
