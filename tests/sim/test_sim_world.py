"""The world's physics: lazy advance, outcomes from where the sleeve really goes, forces."""

from __future__ import annotations

import dataclasses
import itertools
import math
import random
import statistics

import pytest
from sim_harness import Rig

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.model import MotionSpec, Protocol
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.behaviour import Pulse
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.motion import HandMotion
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.world import SimWorld
from trialrunner.types import Pose


def _trial(protocol: Protocol, block: str, **changes: object) -> PlannedTrial:
    plan = plan_session(protocol, "SIM01", 1, 1)
    trial = next(t for t in plan.trials if t.block == block)
    return dataclasses.replace(trial, **changes)  # type: ignore[arg-type]


def _pull(rig: Rig, hem_u: float, trial: PlannedTrial, travel: float = 0.8) -> None:
    """Hold the plate so the hem is ``hem_u`` from the fist top and pull straight along x.

    The plate is put in place first (the fist cannot catch it from behind), then
    moved at 5 cm/s in 0.5 cm steps, as the engine does.
    """
    w = rig.world
    assert w._garment is not None
    x = w.fist_x - 0.05
    rig.move_gated(x, w.fist_y, w.fist_top + 0.25)  # clear of the arm: the fist is placed
    z = w.fist_top + float(w.truth()["hand_offset_m"]) + hem_u + w._garment.hem_below_plate_m
    rig.move_gated(x, w.fist_y, z)
    for _ in range(round(travel / 0.005)):
        if rig.stopped:
            break
        x += 0.005
        rig.robot.move_to(Pose((x, w.fist_y, z)))
        rig.sleep(0.1)


@pytest.fixture
def still(protocol: Protocol) -> PlannedTrial:
    return _trial(protocol, "pose-error", motion=MotionSpec())


def test_advance_is_lazy_idempotent_and_step_size_independent(protocol: Protocol) -> None:
    states = []
    for steps in (1, 7, 250):
        clock = SimClock()
        w = SimWorld(clock, sample_participant(1, 2), Workcell(), 2, protocol.garments)
        w.command(0.0, w.fist_x, w.fist_y, w.fist_top + 0.05)
        for k in range(1, steps + 1):
            w.advance_to(2.5 * k / steps)
        clock.sleep_until(2.5)
        a = w.truth()
        assert w.truth() == a  # a second query at the same time changes nothing
        w.advance_to(1.0)  # the past: nothing happens
        assert w.truth() == a
        states.append(a)
    for s in states[1:]:  # the lags are exact; the slow sag filter is good to < 1 µm
        assert s["plate_z_m"] == pytest.approx(states[0]["plate_z_m"], abs=1e-6)
        assert s["distance_m"] == pytest.approx(states[0]["distance_m"], abs=1e-6)


def test_unknown_garment_is_a_clear_error(protocol: Protocol, still: PlannedTrial) -> None:
    clock = SimClock()
    w = SimWorld(clock, sample_participant(1, 2), Workcell(), 2, garments={})
    with pytest.raises(ValueError, match="garment 'gown'"):
        w.begin_trial(still, 1)


def test_hem_below_the_fist_dresses_the_arm(rig: Rig, still: PlannedTrial) -> None:
    rig.world.begin_trial(still, 1)
    fist = rig.world.body.fist_extent_m
    _pull(rig, -(fist - DEFAULT.garment.slide_bottom_m) - 0.02, still)
    truth = rig.world.end_trial()
    assert truth.outcome == "success" and truth.reached_fist
    assert truth.dressed_fraction > 0.9
    assert truth.max_true_force_n < 3.0  # drag of a wide sleeve: light


def test_hem_on_the_face_of_the_fist_catches_and_the_force_rises(
    rig: Rig, still: PlannedTrial
) -> None:
    rig.world.begin_trial(still, 1)
    fist = rig.world.body.fist_extent_m
    forces = []
    rig.ft.subscribe(lambda s: forces.append((s.t, s.force)))
    _pull(rig, -fist / 2, still, travel=0.25)
    truth = rig.world.end_trial()
    assert truth.outcome == "caught"
    assert truth.max_true_force_n > 10.0  # enough to trip the paper's force stop
    # the sleeve pulls the tool back (−x) and down (−z), harder as the robot goes on
    fx = [f[0] for _, f in forces]
    assert fx[-1] < fx[len(fx) // 2] - 5.0


def test_hem_above_the_fist_misses(rig: Rig, still: PlannedTrial) -> None:
    rig.world.begin_trial(still, 1)
    _pull(rig, 0.01, still)
    truth = rig.world.end_trial()
    assert truth.outcome == "missed" and truth.max_true_force_n < 1.0


def test_cardigan_drags_more_than_the_gown(rig: Rig, protocol: Protocol) -> None:
    drag, peaks = {}, {}
    for garment in ("gown", "cardigan"):
        trial = _trial(protocol, "pose-error", motion=MotionSpec(), garment=garment)
        rig.world.begin_trial(trial, 1)
        geometry = rig.world._garment
        assert geometry is not None
        _pull(rig, 0.06 - geometry.hem_below_plate_m, trial)  # plate 6 cm above the fist
        drag[garment] = -float(rig.world.truth()["fx"])  # sleeve fully on the arm
        truth = rig.world.end_trial()
        assert truth.outcome == "success"
        peaks[garment] = truth.max_true_force_n
    assert drag["cardigan"] > 2.0 * drag["gown"] > 0.0  # long and narrow vs short and wide
    assert peaks["cardigan"] < 5.0  # never near the 10 N stop on its own


def test_pressing_the_plate_into_the_arm_pushes_back(rig: Rig) -> None:
    w = rig.world
    rig.move_gated(w.fist_x + 0.04, w.fist_y, w.fist_top + 0.01)
    rig.baseline_and_tare(20)
    rig.move_gated(w.fist_x + 0.04, w.fist_y, w.fist_top - 0.0015, speed=0.01)
    rig.sleep(3.0)  # let the compliant arm settle onto its target
    truth = w.truth()
    assert truth["distance_m"] == pytest.approx(-0.0015, abs=2e-4)
    assert truth["fz"] == pytest.approx(1500 * 0.0015, rel=0.15)
    assert rig.force is not None
    assert rig.force.force[2] - rig.tare[2] == pytest.approx(2.25, abs=0.4)


def test_a_participant_pressed_on_pulls_the_arm_away(rig: Rig) -> None:
    w = rig.world
    rig.move_gated(w.fist_x + 0.04, w.fist_y, w.fist_top + 0.01)
    rig.sleep(2.0)
    rig.robot.move_to(Pose((w.fist_x + 0.04, w.fist_y, w.fist_top - 0.006)))
    peak = 0.0
    for _ in range(10):
        rig.sleep(0.05)
        peak = max(peak, float(w.truth()["fz"]))
    assert peak > 5.0  # pressed hard
    rig.robot.halt()  # as after a force stop: the robot holds where it is
    rig.sleep(1.0)
    truth = w.truth()
    assert truth["distance_m"] > 0.009 and truth["fz"] == 0.0  # the arm moved away
    assert truth["fist_top_m"] < w.fist_top - 0.01


def test_random_tilt_stays_within_amplitude_and_speed() -> None:
    spec = MotionSpec(profile="random_tilt", amplitude_cm=20, max_speed_cm_s=5)
    for seed in range(5):
        m = HandMotion(
            spec, 0.0, random.Random(seed), sway_m=0.0, sway_period_s=5.0, speed_fraction=1.0
        )
        dt = 0.005
        h = [m.offset(k * dt) for k in range(int(60 / dt))]
        assert max(abs(v) for v in h) <= 0.2 + 1e-9
        speed = [abs(b - a) / dt for a, b in itertools.pairwise(h)]
        assert max(speed) <= 0.05 + 1e-6
        assert statistics.mean(speed) > 0.03  # keeps moving: ~4 cm/s on average
        assert all(v == 0.0 for v in h[: int(1.3 / dt)])  # starts level and still


def test_scripted_motion_passes_its_waypoints() -> None:
    spec = MotionSpec(profile="scripted", waypoints=[(0.0, 0.0), (2.0, 10.0), (4.0, -5.0)])
    m = HandMotion(spec, 0.0, random.Random(0), sway_m=0.0, sway_period_s=5.0, speed_fraction=1.0)
    assert [round(m.offset(t), 9) for t in (0.0, 2.0, 4.0, 9.0)] == [0.0, 0.1, -0.05, -0.05]
    assert 0.0 < m.offset(1.0) < 0.1


def test_static_arm_sways_a_little() -> None:
    m = HandMotion(
        MotionSpec(), 0.0, random.Random(0), sway_m=0.003, sway_period_s=5.0, speed_fraction=1.0
    )
    h = [m.offset(k * 0.05) for k in range(400)]
    assert h[0] == pytest.approx(0.0, abs=1e-12) and 0.001 < max(map(abs, h)) <= 0.006


def test_a_static_arms_sudden_movement_is_added_to_its_sway() -> None:
    """``behaviour.sudden_static_rate_per_min``: the sway used to replace the pulse."""
    pulse = Pulse(start=1.0, amplitude_m=0.05, ramp_s=0.1, hold_s=0.3)

    def motion(pulses: list[Pulse]) -> HandMotion:
        return HandMotion(MotionSpec(), 0.0, random.Random(0), sway_m=0.003,
                          sway_period_s=5.0, speed_fraction=1.0, pulses=pulses)  # fmt: skip

    swaying, moving = motion([]), motion([pulse])
    for t in (0.5, 1.05, 1.2, 1.4, 2.0):
        assert moving.offset(t) == pytest.approx(swaying.offset(t) + pulse.offset(t), abs=1e-12)
    assert moving.offset(1.2) - swaying.offset(1.2) == pytest.approx(0.05)  # held up


def test_open_loop_start_dip_matches_the_paper(rig: Rig, still: PlannedTrial) -> None:
    """1.2 ± 0.5 cm below the commanded height at the start of the open-loop trials."""
    dips = []
    w = rig.world
    for k in range(16):
        w.begin_trial(still, k)
        x, z = w.fist_x - 0.05, w.fist_top + 0.20
        rig.move_gated(x, w.fist_y, z)
        rig.sleep(2.0)  # the engine takes its baseline and descends before it starts
        dip = 0.0
        for _ in range(30):
            x += 0.005
            rig.robot.move_to(Pose((x, w.fist_y, z)))
            rig.sleep(0.1)
            dip = max(dip, z - rig.robot.pose().z)
        w.end_trial()
        dips.append(dip)
    assert 0.008 < statistics.mean(dips) < 0.016
    assert 0.002 < statistics.pstdev(dips) < 0.008
    assert not math.isnan(dips[0])


def test_arm_stays_put_after_a_trial_until_the_robot_is_clear(rig: Rig, protocol: Protocol) -> None:
    """A tilted arm does not jump back to the mark into the plate between trials."""
    w = rig.world
    tilt = _trial(protocol, "tilt-gown")
    w.begin_trial(tilt, 3)
    rig.move_gated(w.fist_x - 0.05, w.fist_y, w.fist_top + 0.25)
    x = w.fist_x - 0.05
    for _ in range(80):  # pull along the arm, following the hand 6 cm above it
        x += 0.005
        hand = float(w.truth()["hand_offset_m"])
        z = w.fist_top + 0.06 + hand * (1 - (x - w.fist_x) / w.body.arm_length_m)
        rig.robot.move_to(Pose((x, w.fist_y, z)))
        rig.sleep(0.1)
    w.end_trial()
    moved = float(w.truth()["hand_offset_m"])
    assert abs(moved) > 0.02  # the trial ended with the arm away from the mark
    w.begin_trial(_trial(protocol, "tilt-shirt"), 4)
    rig.sleep(1.0)
    assert float(w.truth()["hand_offset_m"]) == moved  # still where it was
    assert float(w.truth()["distance_m"]) > 0.0
    rig.move_gated(x, w.fist_y, w.fist_top + 0.25)
    assert abs(float(w.truth()["hand_offset_m"])) < 0.04  # back at the mark (± hold error)


def test_truth_is_strict_json_everywhere(rig: Rig, still: PlannedTrial) -> None:
    import json

    w = rig.world
    w.begin_trial(still, 2)
    for x in (w.fist_x - 0.4, w.fist_x - 0.05, w.fist_x + 0.3, w.fist_x + 1.2):
        rig.move_gated(x, w.fist_y, w.fist_top + 0.3)
        json.dumps(w.truth(), allow_nan=False)  # no NaN or infinity, wherever the plate is
    json.dumps(w.end_trial().to_dict(), allow_nan=False)
