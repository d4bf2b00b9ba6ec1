"""The arm's top surface and the plate's distance to it."""

from __future__ import annotations

import math

import pytest

from trialrunner.sim.arm import HALF_PLATE, ArmSurface
from trialrunner.sim.participants import sample_participant


@pytest.fixture
def arm() -> ArmSurface:
    return ArmSurface(sample_participant(2, 3).body)


def test_surface_shape_fist_wrist_shoulder(arm: ArmSurface) -> None:
    body = sample_participant(2, 3).body
    assert arm.height(0.0) == 0.0 and arm.height(body.fist_length_m) == 0.0
    wrist = arm.height(body.fist_length_m + 0.02)
    assert wrist == pytest.approx(-body.wrist_drop_m)
    shoulder = arm.height(body.arm_length_m)
    elbow = arm.height(body.arm_length_m - body.upper_arm_m)
    assert wrist < elbow < shoulder  # thickens toward the shoulder
    assert arm.height(-0.01) == -math.inf and arm.height(body.arm_length_m + 0.5) == -math.inf


def test_plate_distance_straight_down_and_pressed(arm: ArmSurface) -> None:
    assert arm.plate_distance(0.04, 0.05, 0.0) == pytest.approx(0.05)
    assert arm.plate_distance(0.04, -0.003, 0.0) == pytest.approx(-0.003)


def test_plate_sees_the_fist_before_it_is_over_it(arm: ArmSurface) -> None:
    # the engine's start pose: plate centre 5 cm before the fist, its front edge over it
    assert arm.plate_distance(-0.05, 0.05, 0.0) == pytest.approx(0.05)
    # further out, the nearest point is the fist's front top edge, diagonally
    d = arm.plate_distance(-0.15, 0.05, 0.0)
    off = 0.15 - HALF_PLATE
    assert d == pytest.approx(math.hypot(0.05, off))
    assert arm.plate_distance(-0.15, 0.05, 0.0) > arm.plate_distance(-0.10, 0.05, 0.0)


def test_tilt_moves_the_hand_fully_and_the_shoulder_by_the_lift(arm: ArmSurface) -> None:
    body = sample_participant(2, 3).body
    assert arm.height(0.0, hand=0.1) == pytest.approx(0.1)
    lifted = arm.height(body.arm_length_m, hand=0.1) - arm.height(body.arm_length_m)
    assert lifted == pytest.approx(0.1 * body.lift_fraction)
    assert arm.plate_distance(0.04, 0.05, 0.02) == pytest.approx(0.03)
