"""The force limit enters once: from the protocol, converted at the boundary
(``SafetyLimits.from_spec``), capped by the rig's hard maximum inside the monitor
itself, and never carried from one trial into the time between attempts."""

from __future__ import annotations

from dataclasses import replace

import pytest

from tests.engine.simrig import PAPER, sim_bench
from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.base import NullRecorder
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import ForceSample, StopReason


class _Robot:
    def __init__(self) -> None:
        self.halts = 0

    def halt(self) -> None:
        self.halts += 1


def _monitor(limit_n: float, max_n: float) -> tuple[SafetyMonitor, _Robot]:
    robot = _Robot()
    limits = SafetyLimits.from_spec(SafetySpec(force_limit_n=limit_n))
    monitor = SafetyMonitor(robot, limits, SimClock(), max_speed_m_s=0.1,  # type: ignore[arg-type]
                            max_force_n=max_n)  # fmt: skip
    monitor.set_bias((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))  # tared at rest
    return monitor, robot


def _push(monitor: SafetyMonitor, newtons: float, t: float = 1.0) -> None:
    monitor.on_ft(ForceSample(t, (0.0, 0.0, newtons), (0.0, 0.0, 0.0), 0))


def test_the_boundary_converts_every_limit_once() -> None:
    spec = SafetySpec(force_limit_n=7.5, max_z_step_cm=2.0)
    limits = SafetyLimits.from_spec(spec)
    assert limits.force_limit_n == 7.5  # newtons stay newtons
    assert limits.max_z_step_m == pytest.approx(0.02)  # cm become m here, nowhere else
    assert limits.workspace.z_max == pytest.approx(spec.workspace.z_max_cm / 100)


def test_the_rigs_hard_maximum_is_enforced_by_the_monitor_itself() -> None:
    # limits that ask for more than the rig allows (as a bug or a stand-in would)
    monitor, robot = _monitor(limit_n=50.0, max_n=10.0)
    assert monitor.force_limit_n == 10.0
    _push(monitor, 9.5)
    assert monitor.stopped is None
    _push(monitor, 12.0, t=1.1)
    stop = monitor.stopped
    assert stop is not None and stop.reason == StopReason.FORCE_LIMIT
    assert "10 N limit" in stop.detail and robot.halts >= 1
    # and a later configure() cannot raise it either
    monitor.configure(SafetyLimits.from_spec(SafetySpec(force_limit_n=80.0)))
    assert monitor.force_limit_n == 10.0


def test_a_lower_protocol_limit_still_wins_under_the_hard_maximum() -> None:
    monitor, _ = _monitor(limit_n=6.0, max_n=10.0)
    _push(monitor, 7.0)
    assert monitor.stopped is not None and monitor.stopped.reason == StopReason.FORCE_LIMIT


def test_a_trials_limit_does_not_outlive_its_attempt() -> None:
    """A block that lowers the force limit: once its attempt ends (the engine's own
    run_attempt on the simulated rig), the monitor checks the session's limit again,
    between attempts and for the next trial until that trial sets its own."""
    plan = plan_session(PAPER.protocol, "SIM01", 1, 0)
    trial = plan.trials[0]
    lower = replace(trial, safety=trial.safety.model_copy(update={"force_limit_n": 3.0}))
    with sim_bench() as bench:
        session_limit = bench.monitor.force_limit_n
        during: list[float] = []
        bench.engine.on_phase = lambda phase: during.append(bench.monitor.force_limit_n)
        bench.engine.run_attempt(lower, 1, bench.participant.entry, NullRecorder())
        assert 3.0 in during  # the trial's own limit held while it ran
        assert bench.monitor.force_limit_n == session_limit == 10.0
        assert bench.monitor.limits == bench.monitor.session_limits
