"""The sim devices: registry construction, lifecycle, sample streams, the robot, faults."""

from __future__ import annotations

import itertools
import math
import random
import time
from pathlib import Path

import pytest
import yaml
from sim_harness import Rig

from trialrunner.clock import SimClock, WallClock
from trialrunner.devices.base import DeviceError
from trialrunner.devices.registry import backend_class
from trialrunner.errors import InputError
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.rig import Rig as RigSpec
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.devices import (
    SimCapacitiveSensor,
    SimContext,
    SimForceTorqueSensor,
    SimRobot,
)
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.world import SimWorld
from trialrunner.types import CapacitanceFrame, ForceSample, Pose

REPO = Path(__file__).resolve().parents[2]


def _world(clock: SimClock | WallClock, protocol: Protocol) -> SimWorld:
    return SimWorld(
        clock, sample_participant(2, 1), Workcell(), 1, protocol.garments, protocol.clothing
    )


def test_registry_builds_every_sim_device_from_the_sim_rig(protocol: Protocol) -> None:
    spec = RigSpec.model_validate(yaml.safe_load((REPO / "rigs" / "sim.yaml").read_text()))
    clock = SimClock()
    ctx = SimContext(clock, _world(clock, protocol))
    devices = [
        backend_class("robot", spec.robot.driver)("robot", spec.robot.params, ctx),
        backend_class("capacitive", spec.capacitive.driver)("cap", spec.capacitive.params, ctx),
        backend_class("force_torque", spec.force_torque.driver)(
            "ft", spec.force_torque.params, ctx
        ),
    ]
    assert [type(d) for d in devices] == [SimRobot, SimCapacitiveSensor, SimForceTorqueSensor]
    for d in devices:
        d.open()
        d.open()  # idempotent
        assert d.is_open
        d.close()
        d.close()
        assert not d.is_open
    assert devices[0].halt() is None  # safe state reachable, even when closed


def test_bad_params_and_context_are_clear_errors(protocol: Protocol) -> None:
    clock = SimClock()
    ctx = SimContext(clock, _world(clock, protocol))
    with pytest.raises(InputError, match=r"params\.rate_hz"):
        SimCapacitiveSensor("cap", {"rate_hz": -1}, ctx)
    with pytest.raises(InputError, match=r"params\.port"):
        SimForceTorqueSensor("ft", {"port": "/dev/ttyUSB0"}, ctx)
    with pytest.raises(DeviceError, match="SimContext"):
        SimRobot("robot", {}, None)


def test_sensors_publish_at_their_rate_on_the_sim_clock(rig: Rig) -> None:
    frames: list[CapacitanceFrame] = []
    forces: list[ForceSample] = []
    rig.cap.subscribe(frames.append)
    rig.ft.subscribe(forces.append)
    t0 = rig.clock.now()
    rig.sleep(1.0)
    assert len(frames) == 100 and len(forces) == 100
    assert all(abs(f.t * 100 - round(f.t * 100)) < 1e-6 for f in frames)  # k / 100 s
    assert frames[0].t > t0 - 1e-9
    seqs = [s.sequence for s in forces]
    assert seqs == list(range(seqs[0], seqs[0] + 100))
    rig.close()
    n = len(frames)
    rig.sleep(0.5)  # closed sensors stop publishing
    assert len(frames) == n


def test_fdat_has_a_baseline_and_falls_as_the_plate_nears_the_arm(rig: Rig) -> None:
    w = rig.world
    counts = []
    for height in (0.25, 0.10, 0.06, 0.03, 0.01):
        rig.move_gated(w.fist_x + 0.04, w.fist_y, w.fist_top + height)
        assert rig.frame is not None
        counts.append(rig.frame.raw_counts)
    assert 600 < counts[0] < 700  # a few hundred counts on a 10-bit scale, nothing near
    assert counts == sorted(counts, reverse=True) and counts[-1] < counts[0] - 50


def test_force_torque_is_untared_and_quiet_at_rest(rig: Rig) -> None:
    forces: list[ForceSample] = []
    rig.ft.subscribe(forces.append)
    rig.sleep(1.0)
    fz = [s.force[2] for s in forces]
    # the tool's weight (0.45 kg) plus this sensor's bias: the host must tare
    assert abs(sum(fz) / len(fz) - (-0.45 * 9.81 + rig.ft.bias[2])) < 0.05
    mean = [sum(s.force[i] for s in forces) / len(forces) for i in range(3)]
    dev = [math.dist(s.force, mean) for s in forces]
    assert max(dev) < 0.3 and sum(dev) / len(dev) > 0.01  # noisy, but only a little


def test_robot_lags_like_a_compliant_arm_and_halts_at_once(rig: Rig) -> None:
    x, y, z = rig.robot.pose().position
    rig.robot.move_to(Pose((x, y, z - 0.01)))
    rig.sleep(0.1)
    part = (z - rig.robot.pose().z) / 0.01
    assert 0.1 < part < 0.6  # on its way, not there: τ ≈ 0.1–0.2 s
    rig.sleep(1.5)
    assert rig.robot.pose().z == pytest.approx(z - 0.01, abs=5e-4)
    rig.robot.move_to(Pose((x, y, z + 0.05)))
    rig.sleep(0.15)
    assert rig.robot.halt() is None
    held = rig.robot.pose().position
    rig.sleep(1.0)
    assert rig.robot.pose().position == pytest.approx(held, abs=1e-9)  # frozen where it was
    assert [round(c.target.z, 6) for c in rig.robot.commands[-2:]] == [
        round(z - 0.01, 6),
        round(z + 0.05, 6),
    ]
    assert rig.robot.halts and rig.robot.commands[-1].t <= rig.robot.halts[-1]


def test_force_faults_stop_spike_error(rig: Rig) -> None:
    forces: list[ForceSample] = []
    errors: list[BaseException] = []
    rig.ft.subscribe(forces.append)
    rig.ft.subscribe_errors(errors.append)
    t = rig.clock.now()
    rig.ft.inject("spike", t + 0.205, 25.0)
    rig.ft.inject("stop", t + 0.5)
    rig.sleep(1.0)
    assert max(s.t for s in forces) < t + 0.5 + 1e-9
    fz = [s.force[2] for s in forces]
    base = sorted(fz)[len(fz) // 2]
    spikes = [s for s in forces if s.force[2] > base + 20.0]
    assert len(spikes) == 1 and spikes[0].t >= t + 0.205  # one sample, at/after at_t
    assert not errors


def test_force_error_is_published_then_the_stream_stops(rig: Rig) -> None:
    forces: list[ForceSample] = []
    errors: list[BaseException] = []
    rig.ft.subscribe(forces.append)
    rig.ft.subscribe_errors(errors.append)
    t = rig.clock.now()
    rig.ft.inject("error", t + 0.3)
    rig.sleep(1.0)
    assert len(errors) == 1 and isinstance(errors[0], DeviceError)
    assert max(s.t for s in forces) < t + 0.3


def test_capacitive_faults(rig: Rig) -> None:
    frames: list[CapacitanceFrame] = []
    errors: list[BaseException] = []
    rig.cap.subscribe(frames.append)
    rig.cap.subscribe_errors(errors.append)
    w = rig.world
    t = rig.clock.now()
    rig.cap.inject("freeze", t + 0.2)
    rig.robot.move_to(Pose((w.fist_x + 0.04, w.fist_y, w.fist_top + 0.05)))  # readings change
    rig.sleep(1.0)
    after = [f.raw_counts for f in frames if f.t >= t + 0.2]
    assert len(after) >= 79 and len(set(after)) == 1  # frames keep coming, value stuck
    t = rig.clock.now()
    rig.cap.inject("error", t + 0.1)
    rig.sleep(0.5)
    assert len(errors) == 1 and isinstance(errors[0], DeviceError)
    assert max(f.t for f in frames) < t + 0.1


def test_capacitive_stop_goes_silent(rig: Rig) -> None:
    frames: list[CapacitanceFrame] = []
    rig.cap.subscribe(frames.append)
    t = rig.clock.now()
    rig.cap.inject("stop", t + 0.25)
    rig.sleep(1.0)
    assert frames and max(f.t for f in frames) < t + 0.25


def test_robot_error_after_at_t(rig: Rig) -> None:
    x, y, z = rig.robot.pose().position
    t = rig.clock.now()
    rig.robot.inject("error", t + 0.5)
    rig.robot.move_to(Pose((x, y, z - 0.005)))  # fine before at_t
    rig.sleep(0.6)
    with pytest.raises(DeviceError):
        rig.robot.move_to(Pose((x, y, z - 0.01)))
    assert len(rig.robot.commands) == 2  # the refused command is still on record
    with pytest.raises(ValueError):
        rig.robot.inject("explode", t)


def test_sensors_run_on_a_wall_clock_thread(protocol: Protocol) -> None:
    clock = WallClock()
    ctx = SimContext(clock, _world(clock, protocol))
    cap = SimCapacitiveSensor("cap", {"rate_hz": 100}, ctx)
    ft = SimForceTorqueSensor("ft", {"rate_hz": 200}, ctx)
    frames: list[CapacitanceFrame] = []
    forces: list[ForceSample] = []
    cap.subscribe(frames.append)
    ft.subscribe(forces.append)
    with cap, ft:
        time.sleep(0.3)
    n = len(frames), len(forces)
    time.sleep(0.05)
    assert (len(frames), len(forces)) == n  # threads stopped on close
    assert 10 <= n[0] <= 40 and 25 <= n[1] <= 80
    assert all(b.t > a.t for a, b in itertools.pairwise(frames))


def test_same_seed_same_streams_other_participant_other_noise(protocol: Protocol) -> None:
    def streams(number: int) -> tuple[list[int], list[tuple[float, float, float]]]:
        r = Rig(sample_participant(number, 9), protocol, 9)
        frames: list[CapacitanceFrame] = []
        forces: list[ForceSample] = []
        r.cap.subscribe(frames.append)
        r.ft.subscribe(forces.append)
        w = r.world
        r.move_gated(w.fist_x + 0.1, w.fist_y, w.fist_top + 0.04)
        r.close()
        return [f.raw_counts for f in frames], [s.force for s in forces]

    assert streams(3) == streams(3)  # deterministic for a seed
    assert streams(3)[1] != streams(5)[1]  # each participant's rig has its own noise


def test_the_spelt_out_rounding_is_round() -> None:
    """The F/T's and the robot's hot paths round by adding and taking off 1.5·2⁵²
    (``sim/devices.py``): the very float ``round(v)`` gives, ties to even included."""
    from trialrunner.sim.devices import _RINT, _RINT_MAX

    rng = random.Random(5)
    values = [k + 0.5 for k in range(-20, 20)] + [k - 0.5 for k in range(-20, 20)]
    values += [rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-8, 15) for _ in range(20000)]
    values += [-0.0, 0.0, 0.49999999999999994, -0.49999999999999994, _RINT_MAX - 0.5]
    values += [-_RINT_MAX + 0.5, _RINT_MAX - 1.5, 2.0**50 + 0.5, -(2.0**50) - 0.5]
    for v in values:
        assert -_RINT_MAX < v < _RINT_MAX
        got, want = v + _RINT - _RINT, float(round(v))
        assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want), v


def test_fault_free_samples_are_what_the_checked_path_makes(protocol: Protocol) -> None:
    """A sample with nothing due skips the fault checks; with a zero spike due at every
    sample the checked path builds them: the same samples, and the robot's pose is its
    measured position rounded as ``round()`` rounds it."""

    def run(checked: bool) -> tuple[list[ForceSample], list[Pose]]:
        r = Rig(sample_participant(2, 1), protocol, 1)
        forces: list[ForceSample] = []
        poses: list[tuple[Pose, tuple[float, float, float]]] = []
        r.ft.subscribe(forces.append)
        r.ft.subscribe(lambda s: poses.append((r.robot.pose(), r.world.ee_position(s.t))))
        if checked:  # due just before each sample time k / 100 of the next 12 s
            k0 = math.ceil(r.clock.now() * 100)
            for k in range(k0, k0 + 600):
                r.ft.inject("spike", k / 100 - 1e-7, 0.0)
        w = r.world
        r.move_gated(w.fist_x + 0.05, w.fist_y, w.fist_top + 0.03)
        r.move_gated(w.fist_x + 0.05, w.fist_y, w.fist_top - 0.01)  # pressed into the arm
        q = 10.0**w.constants.manipulator.position_decimals
        for pose, (x, y, z) in poses:
            assert pose == Pose((round(x * q) / q, round(y * q) / q, round(z * q) / q))
        r.close()
        return forces[:400], [p for p, _ in poses[:400]]

    fast, checked = run(False), run(True)
    assert len(fast[0]) == 400 and fast == checked
    fz = [s.force[2] for s in fast[0]]
    assert max(fz) - min(fz) > 5.0  # the plate pressed on the arm: forces, not just noise


def test_a_published_frame_is_what_read_counts_gives(protocol: Protocol) -> None:
    """A twin (same name, same world: the same noise) reading ``read_counts`` at each
    frame's time gets the counts the sensor published."""
    clock = SimClock()
    world = _world(clock, protocol)
    ctx = SimContext(clock, world)
    cap, twin = (SimCapacitiveSensor("cap", {"rate_hz": 100}, ctx) for _ in range(2))
    robot = SimRobot("robot", {}, ctx)
    pairs: list[tuple[int, int]] = []
    cap.subscribe(lambda f: pairs.append((f.raw_counts, twin.read_counts(f.t))))
    twin.open()  # its filter starts where the sensor's does; it publishes nothing
    twin.close()
    cap.open()
    robot.open()
    _, y, z = robot.pose().position
    for k in range(1, 41):  # down onto the arm and along it, 1 cm a step
        z_k = max(world.fist_top + 0.005, z - 0.01 * k)
        robot.move_to(Pose((world.fist_x - 0.05 + 0.005 * k, y, z_k)))
        clock.sleep_until(clock.now() + 0.1)
    cap.close()
    robot.close()
    counts = [c for c, _ in pairs]
    assert len(pairs) >= 390 and max(counts) - min(counts) > 50  # it saw the arm
    assert all(c == r for c, r in pairs)
