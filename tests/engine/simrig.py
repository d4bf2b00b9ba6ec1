"""The real engine on the real simulated devices, without a session on disk."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from trialrunner.clock import SimClock
from trialrunner.engine import Engine
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.safety import SafetyMonitor
from trialrunner.session.assembly import build_runtime
from trialrunner.sim.devices import SimCapacitiveSensor, SimContext, SimForceTorqueSensor, SimRobot
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import sim_participant
from trialrunner.sim.world import SimWorld

REPO = Path(__file__).resolve().parents[2]
PAPER = load_protocol(REPO / "protocols/erickson2018-dressing.yaml")
RIG = load_rig(REPO / "rigs/sim.yaml")


def paper_protocol() -> Protocol:
    return PAPER.protocol


@dataclass
class SimBench:
    clock: SimClock
    world: SimWorld
    participant: SimParticipant
    robot: SimRobot
    capacitive: SimCapacitiveSensor
    force_torque: SimForceTorqueSensor
    monitor: SafetyMonitor
    engine: Engine


@contextmanager
def sim_bench(number: int = 1, seed: int = 0) -> Iterator[SimBench]:
    """The dry run's own assembly (``runtime.build_runtime``) for one participant of
    the paper's study."""
    loaded = PAPER
    clock = SimClock()
    sim = sim_participant(seed, number)
    world = sim_world(clock, loaded, RIG.rig.workcell, sim, seed)
    ctx = SimContext(clock, world)
    with build_runtime(loaded, RIG, clock, SimScene(world, seed), GroundTruthOutcomes(), ctx) as rt:
        assert isinstance(rt.robot, SimRobot)
        assert isinstance(rt.capacitive, SimCapacitiveSensor)
        assert isinstance(rt.force_torque, SimForceTorqueSensor)
        yield SimBench(clock, world, sim, rt.robot, rt.capacitive, rt.force_torque,
                       rt.monitor, rt.engine)  # fmt: skip
