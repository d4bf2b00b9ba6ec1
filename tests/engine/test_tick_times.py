"""The engine's clock stays on its tick grid however long the session has run."""

from __future__ import annotations

from collections.abc import Callable

from trialrunner.engine.attempt import next_tick
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.base import MemoryRecorder

from .simrig import paper_protocol, sim_bench

PLAN = plan_session(paper_protocol(), "SIM02", 2, seed=1)
TRIAL = next(t for t in PLAN.trials if t.kind == "trial" and t.method == "capacitive")


def test_ticks_late_in_a_session_are_whole_10ms_steps_and_stamp_the_poses() -> None:
    # one attempt late in a session: whole 10 ms steps, and each pose stamped with its
    # log time (one attempt is too short to drift; the drift is the next test's)
    with sim_bench(number=2) as b:
        b.clock.sleep_until(1200.0)  # where the paper's sessions spend their last trials
        rec = MemoryRecorder()
        b.engine.run_attempt(TRIAL, 1, b.participant.entry, rec)
        to_ns = b.clock.to_ns
    poses = rec.topic("/ee_pose")
    commands = rec.topic("/command")
    assert len(poses) > 1000 and len(commands) > 100
    for t, _ in [*poses, *commands]:
        assert (to_ns(t) - to_ns(0.0)) % 10_000_000 == 0, t
    for t, pose in poses:
        assert pose["timestamp"]["sec"] * 1_000_000_000 + pose["timestamp"]["nsec"] == to_ns(t)


def test_a_long_run_of_ticks_stays_on_the_nanosecond_grid() -> None:
    def off_grid(step: Callable[[float, float], float]) -> int:
        t, n_off = 700.0, 0  # where the paper's study had drifted by a nanosecond
        for k in range(1, 100_001):
            t = step(t, 0.01)
            n_off += round(t * 1e9) != 700_000_000_000 + 10_000_000 * k
        return n_off

    assert off_grid(lambda t, dt: t + dt) > 0  # the premise: a float sum drifts
    assert off_grid(next_tick) == 0
