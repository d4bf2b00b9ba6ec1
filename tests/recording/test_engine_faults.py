"""A recorder that cannot write halts the robot and faults the trial (real engine).

The real engine runs a dry-run attempt on the real simulated devices with a real
``McapRecorder`` whose folder is a tiny tmpfs that fills mid-trial. Proven: stop
reason ``recorder_error``, the robot halted and sent nothing after the halt, and
the earlier recording on the same disk intact. (An unwritable folder fails the
recorder's constructor before anything moves: ``test_crash_and_faults.py``.)
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
from collections.abc import Iterator
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.clock import SimClock
from trialrunner.engine import AttemptResult
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.recording.base import RecorderError
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.session.assembly import Runtime, build_runtime
from trialrunner.sim.devices import SimContext, SimRobot
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, sim_participant
from trialrunner.types import StopReason

REPO = Path(__file__).resolve().parents[2]
PROTOCOL = load_protocol(REPO / "protocols" / "smoke.yaml")
RIG = load_rig(REPO / "rigs" / "sim.yaml")
SIM = sim_participant(0, 1)
PLAN = plan_session(PROTOCOL.protocol, SIM.entry.id, SIM.entry.number, seed=5)
TRIAL = next(t for t in PLAN.trials if t.kind == "trial" and t.method == "capacitive")


@pytest.fixture
def runtime() -> Iterator[tuple[Runtime, SimClock]]:
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS)
    world = sim_world(clock, PROTOCOL, RIG.rig.workcell, SIM, 0)
    scene = SimScene(world, 0)
    with build_runtime(
        PROTOCOL, RIG, clock, scene, GroundTruthOutcomes(), SimContext(clock, world)
    ) as rt:
        yield rt, clock


def _recorder(path: Path, clock: SimClock) -> McapRecorder:
    return McapRecorder(path, to_ns=clock.to_ns, metadata={}, start_t=clock.now(), max_wait_s=10)


def _attempt(
    rt: Runtime, clock: SimClock, path: Path, trial: PlannedTrial = TRIAL
) -> AttemptResult:
    recorder = _recorder(path, clock)
    try:
        return rt.engine.run_attempt(trial, 1, SIM.entry, recorder)
    finally:
        # The failure under test: the engine has already acted on it.
        with contextlib.suppress(RecorderError):
            recorder.close()


def _fill(folder: Path, leave_bytes: int) -> None:
    """Fill a tmpfs until only about ``leave_bytes`` are free."""
    stat = os.statvfs(folder)
    free = stat.f_bavail * stat.f_frsize
    with open(folder / "filler", "wb", buffering=0) as f:
        try:
            f.write(b"\0" * max(0, free - leave_bytes))
        except OSError as exc:
            assert exc.errno == errno.ENOSPC


def _assert_halted_for_the_recorder(rt: Runtime, result: AttemptResult) -> None:
    assert result.stop_reason is StopReason.RECORDER_ERROR
    assert result.outcome == "fault"
    robot = rt.robot
    assert isinstance(robot, SimRobot)
    assert result.stop is not None and robot.commands, "the trial never moved"
    # the halt the recorder's stop caused (earlier halts end motions normally)
    halted = [h for h in robot.halts if h >= result.stop.t]
    assert halted, "the robot was never halted for the recorder"
    assert all(c.t <= halted[0] for c in robot.commands), "motion after the halt"


def test_a_disk_that_fills_mid_trial_halts_the_robot_and_faults_the_trial(
    runtime: tuple[Runtime, SimClock], tiny_fs: Path
) -> None:
    rt, clock = runtime
    earlier = tiny_fs / "trial-001-a1.mcap"
    with _recorder(earlier, clock) as rec:
        for i in range(20):
            rec.write("/ft", i / 100, {"fx": 0, "fy": 0, "fz": i, "tx": 0, "ty": 0, "tz": 0})
    before = earlier.read_bytes()
    _fill(tiny_fs, leave_bytes=24 * 1024)  # less than one compressed chunk of a trial

    result = _attempt(rt, clock, tiny_fs / "trial-002-a1.mcap")
    _assert_halted_for_the_recorder(rt, result)

    assert earlier.read_bytes() == before
    with open(earlier, "rb") as f:
        fz = [json.loads(m.data)["fz"] for _, _, m in make_reader(f).iter_messages(topics=["/ft"])]
    assert fz == list(range(20))
