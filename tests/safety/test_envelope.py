"""``angle_between``, the orientation check's measure (its fast path included)."""

from __future__ import annotations

import math

import pytest

from trialrunner.safety.envelope import IDENTITY, angle_between

DOWN = (1.0, 0.0, 0.0, 0.0)  # the tool pointing down: 180° about x


def _about_z(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    return (0.0, 0.0, math.sin(h), math.cos(h))


def test_the_same_orientation_is_no_angle_and_q_and_minus_q_are_the_same() -> None:
    assert angle_between(DOWN, DOWN) == 0.0
    assert angle_between(DOWN, tuple(DOWN)) == 0.0  # equal, not the same object
    assert angle_between(IDENTITY, (0.0, 0.0, 0.0, -1.0)) == pytest.approx(0.0)
    assert angle_between((0.0, 0.0, 0.0, 2.0), IDENTITY) == pytest.approx(0.0)  # not unit


@pytest.mark.parametrize("deg", [1.0, 15.0, 90.0, 179.0])
def test_a_turn_is_measured(deg: float) -> None:
    assert math.degrees(angle_between(IDENTITY, _about_z(deg))) == pytest.approx(deg)
    assert math.degrees(angle_between(DOWN, (0.0, 1.0, 0.0, 0.0))) == pytest.approx(180.0)


@pytest.mark.parametrize(
    "q", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0.0, 0.0, 1.0)]
)
def test_what_is_not_an_orientation_is_infinitely_far(q: tuple[float, float, float, float]) -> None:
    assert angle_between(q, IDENTITY) == math.inf
    assert angle_between(IDENTITY, q) == math.inf
    assert angle_between(q, q) == math.inf  # equal to itself
