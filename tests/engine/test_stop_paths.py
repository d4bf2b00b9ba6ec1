"""Every stop path through the real engine on the real simulated devices.

Each test injects one fault mid-trial and proves: the right stop reason, the halt
at the moment of the fault (the very force sample that crossed the limit), and
that no motion command reaches the robot after the halt.
"""

from __future__ import annotations

import pytest

from trialrunner.inputs.protocol.model import SafetySpec, WorkspaceSpec
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.recording.topics import event_kind
from trialrunner.types import StopReason

from .simrig import SimBench, paper_protocol, sim_bench

PROTOCOL = paper_protocol()
PLAN = plan_session(PROTOCOL, "SIM02", 2, seed=1)
CAPACITIVE_5CM = next(t for t in PLAN.trials if t.kind == "trial" and t.method == "capacitive")


def run(bench: SimBench, trial=CAPACITIVE_5CM):
    rec = MemoryRecorder()
    result = bench.engine.run_attempt(trial, 1, bench.participant.entry, rec)
    return result, rec


@pytest.fixture(scope="module")
def t_run() -> float:
    """Sim time at which the control phase starts, from a probe run of the same
    deterministic attempt: faults are injected relative to it."""
    times: list[float] = []
    with sim_bench(number=2) as probe:
        probe.engine.on_phase = lambda ph: (
            times.append(probe.clock.now()) if ph == "running" else None
        )
        run(probe)
    return times[0]


def assert_no_command_after(bench: SimBench, t_stop: float) -> None:
    """The robot was halted at the stop, and no motion command reached it afterwards."""
    assert any(abs(h - t_stop) < 1e-9 for h in bench.robot.halts), "no halt at the stop time"
    late = [c for c in bench.robot.commands if c.t > t_stop + 1e-9]
    assert late == [], f"{len(late)} commands reached the robot after the halt at {t_stop}"


def test_completed_trial_has_no_stop(t_run: float) -> None:
    with sim_bench(number=2) as b:
        result, _ = run(b)
    assert result.stop_reason is StopReason.COMPLETED
    assert result.outcome in {"success", "caught", "missed"}
    assert result.answered_by == "simulator"
    assert result.x_covered_m > 0.6


def test_force_spike_halts_on_the_crossing_sample(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.force_torque.inject("spike", at_t=t_run + 2.0, value=25.0)
        result, rec = run(b)
    assert result.stop_reason is StopReason.FORCE_LIMIT
    stop = result.stop
    assert stop is not None
    over = [
        (t, m)
        for t, m in rec.topic("/ft")
        if (m["fx"] ** 2 + m["fy"] ** 2 + m["fz"] ** 2) ** 0.5 > 10
    ]
    assert over, "the spike must be recorded"
    assert stop.t == over[0][0]  # the stop is the first over-limit sample, not a later tick
    assert_no_command_after(b, stop.t)
    events = [event_kind(m) for _, m in rec.topic("/events")]
    assert "safety.force_limit" in events


def test_stale_force_torque(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.force_torque.inject("stop", at_t=t_run + 1.0)
        result, _ = run(b)
    assert result.stop_reason is StopReason.STALE_FT and result.outcome == "fault"
    assert result.stop is not None
    assert result.stop.t - (t_run + 1.0) <= PROTOCOL.safety.stale_ft_s + 0.02
    assert_no_command_after(b, result.stop.t)


def test_force_torque_driver_error(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.force_torque.inject("error", at_t=t_run + 1.0)
        result, _ = run(b)
    # the sensor's own fault is named as such, not as silence
    assert result.stop_reason is StopReason.FT_FAULT and result.outcome == "fault"
    assert result.stop is not None and result.stop.t - (t_run + 1.0) < 0.02
    assert_no_command_after(b, result.stop.t)


def test_stale_capacitance(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.capacitive.inject("stop", at_t=t_run + 1.0)
        result, _ = run(b)
    assert result.stop_reason is StopReason.STALE_CAPACITANCE and result.outcome == "fault"
    assert result.stop is not None
    assert result.stop.t - (t_run + 1.0) <= PROTOCOL.safety.stale_capacitance_s + 0.02
    assert_no_command_after(b, result.stop.t)


def test_adapter_exception(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.robot.inject("error", at_t=t_run + 1.0)
        result, _ = run(b)
    assert result.stop_reason is StopReason.ADAPTER_ERROR and result.outcome == "fault"
    assert result.stop is not None
    assert_no_command_after(b, result.stop.t)


def test_workspace_bound() -> None:
    # a 20 cm start with a workspace only 3 cm deep: the PD law descends past it
    tight = SafetySpec(workspace=WorkspaceSpec(z_min_cm=-3))
    trial = next(t for t in PLAN.trials
                 if t.method == "capacitive" and t.start_height_cm == 20)  # fmt: skip
    from dataclasses import replace

    with sim_bench(number=2) as b:
        result, rec = run(b, replace(trial, safety=tight))
    assert result.stop_reason is StopReason.WORKSPACE and result.outcome == "fault"
    assert result.stop is not None
    assert_no_command_after(b, result.stop.t)
    cmds = [m for _, m in rec.topic("/command")]
    start_z = min(c["z"] for c in cmds if c["source"] == "transit")
    assert all(c["z"] >= start_z - 0.03 - 1e-9 for c in cmds)  # nothing beyond the bound sent


def test_operator_abort(t_run: float) -> None:
    with sim_bench(number=2) as b:
        b.clock.schedule(t_run + 1.5, lambda t: b.engine.abort())
        result, _ = run(b)
    assert result.stop_reason is StopReason.OPERATOR and result.outcome == "aborted"
    assert result.stop is not None
    assert_no_command_after(b, result.stop.t)


def test_the_session_interrupted_mid_attempt_is_no_result(t_run: float) -> None:
    """Ctrl-C (``Engine.interrupt``) halts as the halt key does, but the attempt is
    ``interrupted``, as one a crash cut off (run again, counted by no rule)."""
    with sim_bench(number=2) as b:
        b.clock.schedule(t_run + 1.5, lambda t: b.engine.interrupt("Ctrl-C"))
        result, _ = run(b)
    assert result.stop_reason is StopReason.OPERATOR and result.outcome == "interrupted"
    assert result.stop is not None and result.stop.detail == "Ctrl-C"
    assert_no_command_after(b, result.stop.t)


def test_a_halt_before_the_interruption_keeps_its_abort(t_run: float) -> None:
    """The first stop decides: the operator's halt was a result before the Ctrl-C."""
    with sim_bench(number=2) as b:
        b.clock.schedule(t_run + 1.5, lambda t: b.engine.abort("the halt key"))
        b.clock.schedule(t_run + 1.6, lambda t: b.engine.interrupt("Ctrl-C"))
        result, _ = run(b)
    assert result.stop_reason is StopReason.OPERATOR and result.outcome == "aborted"
    assert result.stop is not None and result.stop.detail == "the halt key"
