"""Simulation constants: one frozen model, provenance for each, dotted overrides that reach
the simulated world."""

from __future__ import annotations

import dataclasses

import pytest
from pydantic import ValidationError

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.constants import (
    DEFAULT,
    Provenance,
    SimConstantError,
    SimConstants,
    constants,
    names,
    parse_override,
)
from trialrunner.sim.devices import SimCapacitiveSensor, SimContext
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.scene import manifest_constants
from trialrunner.sim.world import SimWorld


def test_override_by_dotted_name_gives_a_changed_copy() -> None:
    c = SimConstants().with_overrides({"garment.hang_fraction": 0.6, "manipulator.tau_s": 0.2})
    assert c.garment.hang_fraction == 0.6 and c.manipulator.tau_s == 0.2
    assert SimConstants().garment.hang_fraction == 0.75  # the shipped one is untouched
    assert c.overrides() == {"garment.hang_fraction": 0.6, "manipulator.tau_s": 0.2}
    assert DEFAULT.overrides() == {}
    with pytest.raises(ValidationError):
        c.garment.hang_fraction = 0.7  # type: ignore[misc]  # frozen


def test_unknown_name_is_refused_with_the_valid_names() -> None:
    with pytest.raises(SimConstantError) as exc:
        DEFAULT.with_overrides({"garment.hang": 0.7})
    text = str(exc.value)
    assert "garment.hang" in text and "garment.hang_fraction" in text
    assert "did you mean garment.hang_fraction" in text
    assert "manipulator.kappa0_s" not in text  # the near names, not all ~90


def test_a_value_out_of_range_is_refused_naming_the_constant() -> None:
    with pytest.raises(SimConstantError, match=r"garment\.hang_fraction = -1"):
        DEFAULT.with_overrides({"garment.hang_fraction": -1})
    with pytest.raises(SimConstantError, match="expected NAME=VALUE"):
        parse_override("garment.hang_fraction")
    assert parse_override("population.upper_arm_m=[0.3,0.3]") == (
        "population.upper_arm_m",
        [0.3, 0.3],
    )


def test_every_constant_has_a_unit_provenance_and_source() -> None:
    rows = list(constants())
    assert len(rows) == len(names()) > 60
    for row in rows:
        assert row.unit and row.source, row.name
        assert DEFAULT.get(row.name) == row.default
    fitted = {r.name for r in rows if r.provenance is Provenance.FITTED}
    # the constants the paper's open-loop outcome and start bump were fitted with
    assert {"garment.hang_fraction", "garment.top_below_plate_m", "manipulator.kappa0_s"} <= fitted


def test_manifest_overrides_round_trip() -> None:
    c = DEFAULT.with_overrides({"population.upper_arm_m": [0.3, 0.3]})
    assert manifest_constants({"sim_constants": c.overrides()}) == c
    assert manifest_constants({}) == DEFAULT


def test_overrides_reach_participants_garment_and_sensor(protocol: Protocol) -> None:
    c = DEFAULT.with_overrides(
        {
            "population.p_woman": 1.0,
            "garment.hang_fraction": 0.5,
            "sensing.baseline_counts": 700.0,
            "manipulator.tau_s": 0.3,
        }
    )
    assert all(sample_participant(n, 3, c).body.sex == "f" for n in range(1, 8))
    clock = SimClock()
    world = SimWorld(
        clock, sample_participant(1, 3, c), Workcell(), 3, protocol.garments, constants=c
    )
    trial = next(t for t in plan_session(protocol, "SIM01", 1, 1).trials if t.garment == "gown")
    world.begin_trial(dataclasses.replace(trial), 1)
    assert world._garment is not None
    width = protocol.garments["gown"].opening_width_cm / 100
    assert world._garment.hem_below_plate_m == pytest.approx(0.03 + 0.5 * width)
    assert world.robot.tau == 0.3
    cap = SimCapacitiveSensor("cap", {"rate_hz": 100}, SimContext(clock, world))
    assert cap.read_counts(0.01) == pytest.approx(700, abs=3)  # far from the arm: baseline
    # a rig's own parameter still wins over the constant
    cap = SimCapacitiveSensor(
        "cap", {"rate_hz": 100, "baseline_counts": 500}, SimContext(clock, world)
    )
    assert cap.read_counts(0.02) == pytest.approx(500, abs=3)
