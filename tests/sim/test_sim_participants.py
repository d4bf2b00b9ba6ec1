"""Simulated participants: deterministic, pseudonymous, anthropometrically plausible."""

from __future__ import annotations

import statistics

import pytest

from trialrunner.inputs.participant import Participant
from trialrunner.sim.participants import parse_sim_id, sample_participant, sim_id


def test_same_number_and_seed_give_the_same_person() -> None:
    assert sample_participant(3, 11) == sample_participant(3, 11)
    assert sample_participant(3, 11) != sample_participant(4, 11)
    assert sample_participant(3, 11) != sample_participant(3, 12)


def test_entry_is_a_valid_registry_entry_with_consent() -> None:
    p = sample_participant(7, 1)
    assert p.entry.id == "SIM07" and p.entry.number == 7
    assert p.entry.consents_to("1")
    # round-trips through the registry schema (extra fields would be rejected)
    assert Participant.model_validate(p.entry.model_dump()) == p.entry


def test_ids_parse_back_to_numbers() -> None:
    assert sim_id(3) == "SIM03" and parse_sim_id("SIM03") == 3
    assert parse_sim_id("SIM120") == 120
    for bad in ("P03", "SIM3", "SIM00", "sim03"):
        with pytest.raises(ValueError):
            parse_sim_id(bad)


def test_population_matches_the_study_and_anthropometrics() -> None:
    people = [sample_participant(n, 5) for n in range(1, 301)]
    arms = [p.entry.arm_length_cm for p in people]
    assert min(arms) >= 65.0 and max(arms) <= 76.0
    heights = [p.entry.fist_height_cm for p in people]
    assert min(heights) >= 70.0 and max(heights) <= 90.0
    women = [p for p in people if p.body.sex == "f"]
    men = [p for p in people if p.body.sex == "m"]
    assert 0.2 < len(women) / len(people) < 0.4  # the study: 3 of 10
    assert abs(statistics.mean(p.body.upper_arm_m for p in men) - 0.36) < 0.005
    # women's arms are drawn inside the study's 0.65–0.76 m, which cuts off their short
    # tail: the kept mean sits a little above ANSUR's 0.33
    assert 0.33 <= statistics.mean(p.body.upper_arm_m for p in women) < 0.345
    # men's arms and fists are bigger on average
    assert statistics.mean(p.body.arm_length_m for p in men) > statistics.mean(
        p.body.arm_length_m for p in women
    )
    assert statistics.mean(p.body.fist_extent_m for p in men) > statistics.mean(
        p.body.fist_extent_m for p in women
    )
    # the entry's arm length is the body's, as measured (to 1 mm)
    assert all(abs(p.entry.arm_length_cm / 100 - p.body.arm_length_m) < 0.0006 for p in people)
    # coupling varies little between people (the paper: distance s.d. < 0.2 cm)
    assert statistics.pstdev(p.body.alpha_factor for p in people) < 0.05
