"""The rig check on the real simulated rig (devices, monitor, engine as in a session)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from trialrunner.clock import SimClock
from trialrunner.console.preflight import check_rig, consent_refusal
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.participant import Consent
from trialrunner.session.assembly import Runtime, build_runtime
from trialrunner.sim.devices import SimContext
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import sim_participant

from .term import SIM_RIG, TINY

LOADED = load_protocol(TINY)


@pytest.fixture
def rt() -> Iterator[Runtime]:
    rig = load_rig(SIM_RIG)
    clock = SimClock()
    sim = sim_participant(0, 1)
    world = sim_world(clock, LOADED, rig.rig.workcell, sim, 0)
    with build_runtime(
        LOADED, rig, clock, SimScene(world, 0), GroundTruthOutcomes(), SimContext(clock, world)
    ) as runtime:
        yield runtime


def test_the_sim_rig_passes_and_is_tared(rt: Runtime) -> None:
    report = check_rig(rt, force_limit_n=10.0)
    assert report.ok, report.checks
    names = ["robot", "capacitive rate", "F/T rate", "F/T tare", "capacitive baseline",
             "safety monitor"]  # fmt: skip
    assert [c.name for c in report.checks] == names
    assert 95 <= report.cap_rate_hz <= 105 and 95 <= report.ft_rate_hz <= 105
    assert rt.clock.now() == pytest.approx(1.0)
    # the monitor now tares: the next samples read near zero however large the bias
    rt.clock.sleep_until(rt.clock.now() + 0.2)
    assert rt.engine.streams.live.force_n < 1.0


def test_a_silent_force_sensor_fails_the_check(rt: Runtime) -> None:
    rt.force_torque.inject("stop", at_t=0.3)  # type: ignore[attr-defined]
    report = check_rig(rt, force_limit_n=10.0)
    failed = {c.name: c for c in report.checks if not c.ok}
    assert not report.ok and "F/T rate" in failed
    assert 25 <= report.ft_rate_hz <= 31  # samples up to 0.3 s of the 1 s window


def test_consent_refusals() -> None:
    participant = sim_participant(0, 1).entry
    protocol = LOADED.protocol
    assert consent_refusal(participant, protocol) is None
    pending = participant.model_copy(
        update={"consent": Consent(status="pending", form_version="1")}
    )
    assert "consent is pending (not yet given)" in (consent_refusal(pending, protocol) or "")
    other = participant.model_copy(update={"consent": Consent(status="given", form_version="0")})
    assert "requires version '1'" in (consent_refusal(other, protocol) or "")
