"""Faults on the simulated rig: the spec language, and what each device does under one.

The devices are driven on the simulated clock alone (no session): what they publish,
raise and report to the probe is what the session's monitor would see.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.clock import SimClock
from trialrunner.devices.base import DeviceError, RobotConnectionError, RobotFault
from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.devices import SimCapacitiveSensor, SimContext, SimForceTorqueSensor, SimRobot
from trialrunner.sim.fault_effects import CapacitanceWire, RdtWire
from trialrunner.sim.faults import KINDS, FaultPlan, parse_fault, parse_faults
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.probe import Probe
from trialrunner.sim.world import SimWorld
from trialrunner.types import CapacitanceFrame, ForceSample, Pose

REPO = Path(__file__).resolve().parents[2]


def _ctx(*faults: str) -> SimContext:
    clock = SimClock()
    protocol = load_protocol(REPO / "protocols/smoke.yaml").protocol
    world = SimWorld(clock, sample_participant(2, 1), Workcell(), 1, protocol.garments,
                     protocol.clothing)  # fmt: skip
    return SimContext(clock, world, FaultPlan(parse_faults(faults)), Probe(clock))


def test_the_spec_is_the_emulators_language_with_located_errors() -> None:
    f = parse_fault("8 touchboard disconnect 1")
    assert (f.at_s, f.kind.name, f.args, f.duration_s()) == (
        8.0,
        "touchboard disconnect",
        (1.0,),
        1.0,
    )
    assert parse_fault("3 ati-rdt status").args == (0x80000000, 1)  # the emulator's defaults
    assert parse_fault("3 ati-rdt status 0x80000000 4").text == "3 ati-rdt status 2147483648 4"
    assert parse_fault(parse_fault("3 ati-rdt status 0x80000000 4").text).args[1] == 4
    for bad, words in [
        ("x ati-rdt freeze 1", "expected 'SECONDS DEVICE COMMAND'"),
        ("1 ati-can freeze 1", "unknown device 'ati-can'"),
        ("1 rosbridge nope 1", "one of: drop, silence"),
        ("1 ati-rdt freeze", "expected freeze SECONDS"),
        ("1 ati-rdt freeze -2", "must not be negative"),
    ]:
        with pytest.raises(ValueError, match=words.replace("(", r"\(")):
            parse_fault(bad)
    # every kind names the hazard it stands for and the detector(s) that must catch it
    assert all(k.hazard for k in KINDS.values())


def test_a_bad_fault_on_the_command_line_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "runs"
    code = main(["dry-run", str(REPO / "protocols/smoke.yaml"), "--out", str(out),
                 "--fault", "5 touchboard melt 2"])  # fmt: skip
    assert code == 2
    assert "--fault '5 touchboard melt 2': touchboard has no simulated fault 'melt'" in (
        capsys.readouterr().err
    )
    assert not out.exists()


def _collect(sensor: object) -> list[object]:
    got: list[object] = []
    sensor.subscribe(got.append)  # type: ignore[attr-defined]
    return got


def test_frozen_and_silent_force_torque_streams() -> None:
    ctx = _ctx("0.5 ati-rdt freeze 0.3", "1.0 ati-rdt disconnect 0.2")
    ft = SimForceTorqueSensor("ft", {"rate_hz": 100}, ctx)
    got = _collect(ft)
    with ft:
        ctx.clock.sleep_until(1.5)  # type: ignore[union-attr]
    samples = [s for s in got if isinstance(s, ForceSample)]
    frozen = [s for s in samples if 0.5 <= s.t < 0.8]
    assert len(frozen) == 30 and len({(s.force, s.torque) for s in frozen}) == 1
    assert not [s for s in samples if 1.0 <= s.t < 1.2]  # nothing on the wire
    assert [s for s in samples if s.t >= 1.2]  # and back
    evs = [(e["ev"], e["command"]) for e in ctx.probe.events if e["ev"].startswith("fault")]  # type: ignore[union-attr]
    assert evs == [("fault_on", "freeze"), ("fault_off", "freeze"), ("fault_on", "disconnect"),
                   ("fault_off", "disconnect")]  # fmt: skip


def test_status_word_and_spike_are_counted_in_samples() -> None:
    ctx = _ctx("0.2 ati-rdt status 0x80000000 3", "0.5 ati-rdt spike 50 2")
    ft = SimForceTorqueSensor("ft", {"rate_hz": 100}, ctx)
    got = _collect(ft)
    errors: list[BaseException] = []
    ft.subscribe_errors(errors.append)
    with ft:
        ctx.clock.sleep_until(1.0)  # type: ignore[union-attr]
    samples = [s for s in got if isinstance(s, ForceSample)]
    # as the RDT driver: one error for the bad status, its samples withheld
    assert len(errors) == 1 and "status word 0x80000000" in str(errors[0])
    assert not [s for s in samples if 0.2 <= s.t < 0.23] and len(samples) == 97
    assert sum(1 for s in samples if s.force[2] > 40) == 2


def test_rdt_garbage_goes_through_the_real_decoder() -> None:
    wire = RdtWire("k", "ft")
    sample = ForceSample(0.0, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3), 0, 7)
    out = [wire.send(sample) for _ in range(400)]
    refused = sum(1 for o in out if not o)
    assert refused == wire.malformed > 50  # short or long datagrams: RdtFormatError
    passed = [s for o in out for s in o]
    # no checksum: what decodes is published, most of it changed by the corruption
    assert (
        passed and sum(1 for s in passed if s.force != sample.force or s.status) > len(passed) / 2
    )


def test_touchboard_garbage_goes_through_the_real_parser() -> None:
    wire = CapacitanceWire("k", "cap", 640)
    assert wire.send(600, 0) == [600]  # a clean frame is parsed as the board prints it
    lost = sum(1 for _ in range(100) if not wire.send(600, 24))
    assert (
        lost > 90 and wire.counters()["discarded_groups"] + wire.counters()["malformed_lines"] > 0
    )
    for _ in range(3):  # the parser finds the next frame once the garbage stops
        got = wire.send(600, 0)
    assert got == [600]


def test_an_unplugged_board_reports_once_stays_away_and_comes_back_when_reopened() -> None:
    ctx = _ctx("0.3 touchboard disconnect 0.5")
    cap = SimCapacitiveSensor("cap", {"rate_hz": 100}, ctx)
    got = _collect(cap)
    errors: list[BaseException] = []
    cap.subscribe_errors(errors.append)
    clock = ctx.clock
    assert isinstance(clock, SimClock)
    cap.open()
    clock.sleep_until(0.6)
    assert len(errors) == 1 and isinstance(errors[0], DeviceError)
    cap.close()
    with pytest.raises(DeviceError, match="unplugged"):
        cap.open()  # still unplugged
    clock.sleep_until(1.5)
    n = len(got)
    clock.sleep_until(2.0)
    assert len(got) == n  # a dead port publishes nothing until it is opened again
    cap.open()
    clock.sleep_until(2.5)
    assert len(got) > n and all(isinstance(f, CapacitanceFrame) for f in got)
    cap.close()


def test_robot_link_drop_fault_silence_and_stall() -> None:
    ctx = _ctx("1 rosbridge drop 0.5", "2 rosbridge fault 0.5", "3 rosbridge silence 1",
               "5 rosbridge ignore 1")  # fmt: skip
    robot = SimRobot("robot", {}, ctx)
    clock = ctx.clock
    assert isinstance(clock, SimClock)
    target = Pose((0.4, -0.5, 1.2))
    with robot:
        clock.sleep_until(1.1)
        with pytest.raises(RobotConnectionError):
            robot.move_to(target)
        with pytest.raises(RobotConnectionError):
            robot.pose()
        clock.sleep_until(2.1)
        with pytest.raises(RobotFault):
            robot.move_to(target)
        clock.sleep_until(3.0)
        before = robot.pose()
        clock.sleep_until(3.6)
        assert robot.state_time() == pytest.approx(3.0) and robot.pose() == before
        clock.sleep_until(4.2)
        assert robot.state_time() == pytest.approx(4.2)
        clock.sleep_until(5.1)
        start = robot.pose()
        robot.move_to(Pose((start.x, start.y, start.z + 0.05)))
        clock.sleep_until(5.9)
        assert math.dist(robot.pose().position, start.position) < 0.01  # the arm did not follow
    cmds = [e for e in ctx.probe.events if e["ev"] == "cmd"]  # type: ignore[union-attr]
    assert [c.get("error") for c in cmds[:2]] == ["link dropped", "robot fault"]
    assert cmds[2]["ignored"] is True


def test_a_halt_that_raises_and_one_that_hangs_on_the_simulated_clock() -> None:
    ctx = _ctx("1 rosbridge refuse 1", "3 rosbridge hang 0.4")
    robot = SimRobot("robot", {}, ctx)
    clock = ctx.clock
    assert isinstance(clock, SimClock)
    with robot:
        clock.sleep_until(1.5)
        assert isinstance(robot.halt(), DeviceError)
        clock.sleep_until(3.1)
        assert robot.halt() is None and clock.now() == pytest.approx(3.4)  # when the hang ended
        robot.close()
