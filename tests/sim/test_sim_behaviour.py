"""Participants who behave like people (sudden movements, drift, learning, a wrong
answer, drop-out), and noise drawn per attempt (common random numbers per stream)."""

from __future__ import annotations

import itertools
import random

import pytest

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.behaviour import (
    DropOut,
    FallibleOperator,
    Placement,
    sudden_pulses,
)
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.devices import SimCapacitiveSensor, SimContext, SimForceTorqueSensor
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.world import SimWorld

B = DEFAULT.behaviour


def test_sudden_movements_follow_their_rate_amplitude_and_speed() -> None:
    pulses = sudden_pulses(random.Random(1), 6.0, B)
    assert 40 <= len(pulses) <= 80  # 6 per minute over 600 s: 60 expected
    lo, hi = B.sudden_amplitude_range_m
    for p, q in itertools.pairwise(pulses):
        assert q.start >= p.end  # one at a time
    for p in pulses:
        assert lo <= abs(p.amplitude_m) <= hi
        peak = max(abs(p.offset(p.start + k * 1e-3)) for k in range(int(p.end * 1e3) + 1))
        assert peak == pytest.approx(abs(p.amplitude_m), rel=1e-3)
        assert p.offset(p.start) == 0.0 and p.offset(p.end) == 0.0
        speed = abs(p.amplitude_m) * 3.14159265 / (2 * p.ramp_s)
        assert B.sudden_speed_range_m_s[0] - 1e-9 <= speed <= B.sudden_speed_range_m_s[1] + 1e-9
    assert sudden_pulses(random.Random(1), 0.0, B) == []


def test_learning_shrinks_the_placement_error_and_drift_walks() -> None:
    c = B.model_copy(update={"learning_fraction": 0.5, "learning_trials": 5.0})
    p = Placement("k", 0.01, c)
    first = p.place(1.0, 1)
    for seed in range(2, 40):
        last = p.place(1.0, seed)
    assert first == pytest.approx(0.01) and last == pytest.approx(0.005, rel=0.01)
    walk = Placement("k", 0.0, B.model_copy(update={"height_drift_sd_m": 0.01}))
    spots = [walk.place(0.0, s) for s in range(50)]
    assert len(set(spots)) == 50 and max(map(abs, spots)) > 0.01
    off = Placement("k", 0.01, B)
    assert [off.place(0.5, s) for s in range(5)] == [0.005] * 5  # defaults: neither


def test_a_fallible_operator_answers_wrong_and_keeps_the_truth(protocol: Protocol) -> None:
    trial = plan_session(protocol, "SIM01", 1, 0).trials[0]
    always = FallibleOperator(0, "SIM01", 1.0).ask(trial, 1, None, "success")
    assert always.outcome != "success" and "truth: success" in always.note
    never = FallibleOperator(0, "SIM01", 0.0).ask(trial, 1, None, "success")
    assert never.outcome == "success" and never.note == ""
    share = sum(
        FallibleOperator(s, "SIM01", 0.2).ask(trial, 1, None, "caught").outcome != "caught"
        for s in range(500)
    )
    assert 60 <= share <= 140


def test_drop_out_ends_every_later_trial(protocol: Protocol) -> None:
    trials = plan_session(protocol, "SIM01", 1, 0).trials
    gone = DropOut(0, "SIM01", 1.0)
    assert gone.withdraws(trials[0], 1) and gone.at_trial == trials[0].index
    assert gone.withdraws(trials[1], 1)
    stays = DropOut(0, "SIM01", 0.0)
    assert not any(stays.withdraws(t, 1) for t in trials) and stays.at_trial is None
    some = [DropOut(s, "SIM01", 0.1) for s in range(200)]
    firsts = [next((t.index for t in trials if d.withdraws(t, 1)), None) for d in some]
    assert 0 < sum(f == trials[0].index for f in firsts) < 50


def _noise_after(protocol: Protocol, opened_at: float) -> tuple[list[int], list[float]]:
    """Counts and F/T samples of one attempt starting at 1 s, by sensors that have
    sampled since ``opened_at`` (the same sample times: only how much came before
    differs)."""
    constants = DEFAULT.with_overrides({"sensing.drift_counts": 0.0})
    clock = SimClock()
    world = SimWorld(clock, sample_participant(2, 1), Workcell(), 1, protocol.garments,
                     protocol.clothing, constants)  # fmt: skip
    ctx = SimContext(clock, world)
    cap = SimCapacitiveSensor("cap", {}, ctx)
    ft = SimForceTorqueSensor("ft", {}, ctx)
    counts: list[tuple[float, int]] = []
    forces: list[tuple[float, float]] = []
    cap.subscribe(lambda f: counts.append((f.t, f.raw_counts)))
    ft.subscribe(lambda s: forces.append((s.t, s.force[2])))
    clock.sleep_until(opened_at)
    cap.open()
    ft.open()
    clock.sleep_until(1.0)
    world.begin_trial(plan_session(protocol, "SIM02", 2, 0).trials[0], 7)
    clock.sleep_until(3.0)
    cap.close()
    ft.close()
    return [c for t, c in counts if t > 1.0], [f for t, f in forces if t > 1.0]


def test_an_attempts_noise_does_not_depend_on_what_came_before(protocol: Protocol) -> None:
    a, fa = _noise_after(protocol, 0.0)
    b, fb = _noise_after(protocol, 0.9)
    assert len(a) == len(b) >= 150 and len(fa) == len(fb) >= 150
    assert a == b and fa == fb
    assert len(set(a)) > 2 and len(set(fa)) > 2  # there is noise to compare
