"""Counts to SI, as both counts-per-unit drivers (ati-rdt, netft-can) convert."""

from __future__ import annotations

import pytest

from trialrunner.drivers.units import LBF, CountsScale


def test_counts_per_unit_then_the_unit_in_si() -> None:
    scale = CountsScale(1_000_000, 1000, "lbf", "N-mm")
    force, torque = scale.wrench((1_000_000, -2_000_000, 500_000, 1000, -3000, 0))
    assert force == pytest.approx((LBF, -2 * LBF, 0.5 * LBF))
    assert torque == pytest.approx((0.001, -0.003, 0.0))


def test_an_unknown_unit_is_refused() -> None:
    with pytest.raises(KeyError):
        CountsScale(1, 1, "stone", "N-m")
