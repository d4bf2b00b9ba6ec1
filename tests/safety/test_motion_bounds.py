"""Orientation, the workspace box and following error, on the real engine, gate and
simulated arm (the dry run's assembly with an edited rig)."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import yaml

from trialrunner.clock import SimClock
from trialrunner.devices.registry import BACKENDS
from trialrunner.engine import AttemptResult
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.safety import Envelope, SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.session.assembly import Runtime, build_runtime
from trialrunner.sim.devices import SimContext
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import sim_participant
from trialrunner.types import Pose, StopReason

from .robots import BenchArm

REPO = Path(__file__).resolve().parents[2]
SMOKE = load_protocol(REPO / "protocols/smoke.yaml")


@contextmanager
def sim_runtime(tmp_path: Path, **edits: dict[str, Any]) -> Iterator[Runtime]:
    data = yaml.safe_load((REPO / "rigs/sim.yaml").read_text())
    for section, values in edits.items():
        data.setdefault(section, {}).update(values)
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    rig = load_rig(path)
    clock = SimClock()
    sim = sim_participant(0, 1)
    world = sim_world(clock, SMOKE, rig.rig.workcell, sim, 0)
    scene = SimScene(world, 0)
    with build_runtime(
        SMOKE, rig, clock, scene, GroundTruthOutcomes(), SimContext(clock, world)
    ) as rt:
        yield rt


def first_attempt(rt: Runtime) -> tuple[AttemptResult, MemoryRecorder]:
    sim = sim_participant(0, 1)
    plan = plan_session(SMOKE.protocol, sim.entry.id, 1, 0)
    rec = MemoryRecorder()
    phases: list[str] = []
    rt.engine.on_phase = phases.append
    result = rt.engine.run_attempt(plan.trials[0], 1, sim.entry, rec)
    result.note = ",".join(phases)
    return result, rec


def test_a_tool_declared_pointing_down_is_never_rotated_by_the_first_command(
    tmp_path: Path,
) -> None:
    """The rig says the tool points down (180° about x); the arm reports identity:
    commanding the rig's orientation would turn the tool over. Refused in transit."""
    with sim_runtime(tmp_path, workcell={"tool_orientation_xyzw": [1.0, 0.0, 0.0, 0.0]}) as rt:
        result, rec = first_attempt(rt)
        assert result.stop_reason is StopReason.ORIENTATION
        assert "rotate the tool" in result.stop.detail  # type: ignore[union-attr]
        assert rt.robot.commands == []  # type: ignore[attr-defined]
        assert rec.topic("/command") == []
        assert "transit" in result.note.split(",")


def test_every_setpoint_carries_the_tool_orientation(tmp_path: Path) -> None:
    q = (0.0, 0.0, math.sin(math.radians(2) / 2), math.cos(math.radians(2) / 2))  # 2° yaw
    with sim_runtime(tmp_path, workcell={"tool_orientation_xyzw": list(q)}) as rt:
        result, _ = first_attempt(rt)
        sent = [c.target.orientation for c in rt.robot.commands]  # type: ignore[attr-defined]
    assert result.stop_reason is StopReason.COMPLETED  # 2° is within the 5° tilt
    assert sent and all(o == pytest.approx(q) for o in sent)


def test_a_transit_outside_the_rigs_box_is_refused(tmp_path: Path) -> None:
    """The transit climbs to the fist + clearance height; a box lower than that stops it
    before the setpoint is sent, and every command sent was inside the box."""
    top = sim_participant(0, 1).entry.fist_height_cm + 25.0  # the transit height (cm)
    box = {"z_max_cm": top - 3.0}
    with sim_runtime(tmp_path, limits={"workspace_box": box}) as rt:
        result, _ = first_attempt(rt)
        z_sent = [c.target.z for c in rt.robot.commands]  # type: ignore[attr-defined]
    assert result.stop_reason is StopReason.WORKSPACE
    assert "workspace box" in result.stop.detail  # type: ignore[union-attr]
    assert max(z_sent, default=0.0) <= (top - 3.0) / 100 + 1e-9
    assert result.note.split(",")[-2] in ("transit", "retreat")


def test_an_arm_that_stops_following_halts(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(BACKENDS["robot"], "stuck", "tests.safety.robots:StuckRobot")
    # the sim rig's own bound (35 cm, 0.5 s): the arm stops mid-pull, the command goes on
    with sim_runtime(tmp_path, robot={"driver": "stuck", "params": {}}) as rt:
        result, _ = first_attempt(rt)
        stop = result.stop
        received = rt.robot.received  # type: ignore[attr-defined]
    assert result.stop_reason is StopReason.FOLLOWING_ERROR and result.outcome == "fault"
    assert stop is not None and stop.value is not None and stop.value > 0.35
    assert received > 185  # it stopped following mid-pull, then was caught


def test_the_gates_kept_angles_never_pass_a_turn_a_tilt_or_a_broken_orientation() -> None:
    """The gate keeps the angles of the orientation every setpoint carries (checked
    by identity): many setpoints with one tuple, then a turn, a tilt, a NaN and a
    list in its place are each judged afresh, and an equal new tuple passes."""
    from trialrunner.clock import SimClock

    robot = BenchArm()
    clock = SimClock()
    monitor = SafetyMonitor(robot, SafetyLimits.from_spec(SafetySpec()), clock,
                            max_speed_m_s=0.1, envelope=Envelope())  # fmt: skip
    tool = (0.0, 0.0, 0.0, 1.0)
    turn = math.radians(1.0)  # 1° in 10 ms = 100°/s: over the 30°/s bound
    tilt = math.radians(8.0)  # over the 5° bound
    for wrong, says in [
        ((0.0, 0.0, math.sin(turn / 2), math.cos(turn / 2)), "°/s"),
        ((math.sin(tilt / 2), 0.0, 0.0, math.cos(tilt / 2)), "from the tool orientation"),
        ((0.0, 0.0, 0.0, math.nan), "from the tool orientation"),
    ]:
        with robot:
            p = (0.55, -0.5, 1.0)
            for i in range(20):  # the same orientation object: the kept angles
                clock.sleep_until(clock.now() + 0.01)
                assert monitor.command(Pose(p, tool)).sent is not None, i
            clock.sleep_until(clock.now() + 0.01)
            assert monitor.command(Pose(p, (0.0, 0.0, 0.0, 1.0))).sent is not None  # equal
            clock.sleep_until(clock.now() + 0.01)
            assert monitor.command(Pose(p, wrong)).sent is None
            stop = monitor.stopped
            assert stop is not None and stop.reason is StopReason.ORIENTATION
            assert says in stop.detail
            assert monitor.acknowledge(stop)
    with robot:  # a list (mutable) is never kept: changed in place, it is judged again
        p = (0.55, -0.5, 1.0)
        q = [0.0, 0.0, 0.0, 1.0]
        assert monitor.command(Pose(p, q)).sent is not None  # type: ignore[arg-type]
        q[0], q[3] = math.sin(tilt / 2), math.cos(tilt / 2)
        clock.sleep_until(clock.now() + 0.01)
        assert monitor.command(Pose(p, q)).sent is None  # type: ignore[arg-type]
        assert monitor.stopped is not None and monitor.stopped.reason is StopReason.ORIENTATION


def test_the_angular_rate_and_the_tilt_are_bounded_at_the_gate() -> None:
    from trialrunner.clock import SimClock

    robot = BenchArm()
    clock = SimClock()
    env = Envelope(max_angular_speed_rad_s=math.radians(30))
    monitor = SafetyMonitor(robot, SafetyLimits.from_spec(SafetySpec()), clock,
                            max_speed_m_s=0.1, envelope=env)  # fmt: skip
    with robot:
        p = Pose((0.55, -0.5, 1.0))
        assert monitor.command(p).sent is not None
        clock.sleep_until(0.01)
        turn = math.radians(1.0)  # 1° in 10 ms = 100°/s
        q = (0.0, 0.0, math.sin(turn / 2), math.cos(turn / 2))
        assert monitor.command(Pose(p.position, q)).sent is None
        stop = monitor.stopped
        assert stop is not None and stop.reason is StopReason.ORIENTATION
        assert "°/s" in stop.detail
        assert monitor.acknowledge(stop)
        tilt = math.radians(8.0)
        q = (math.sin(tilt / 2), 0.0, 0.0, math.cos(tilt / 2))
        assert monitor.command(Pose(p.position, q)).sent is None
        assert monitor.stopped is not None and "from the tool orientation" in monitor.stopped.detail
