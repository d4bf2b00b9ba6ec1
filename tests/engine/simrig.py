"""Build the real engine on the real simulated devices, without a session on disk."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import yaml

from trialrunner.clock import SimClock
from trialrunner.dryrun import SimScene, derive_seed
from trialrunner.engine import Engine, EngineConfig
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.params import CM, SafetyLimits
from trialrunner.protocol.model import Protocol
from trialrunner.rig import Rig
from trialrunner.safety import SafetyMonitor
from trialrunner.sim.devices import (
    SimCapacitiveSensor,
    SimContext,
    SimForceTorqueSensor,
    SimRobot,
)
from trialrunner.sim.participants import SimParticipant, sample_participant
from trialrunner.sim.world import SimWorld

REPO = Path(__file__).resolve().parents[2]


def load_yaml_model(path: Path, model: type[Protocol] | type[Rig]) -> Protocol | Rig:
    return model.model_validate(yaml.safe_load(path.read_text()))


def paper_protocol() -> Protocol:
    p = load_yaml_model(REPO / "protocols/erickson2018-dressing.yaml", Protocol)
    assert isinstance(p, Protocol)
    return p


def sim_rig() -> Rig:
    r = load_yaml_model(REPO / "rigs/sim.yaml", Rig)
    assert isinstance(r, Rig)
    return r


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
def sim_bench(protocol: Protocol, number: int = 1, seed: int = 0) -> Iterator[SimBench]:
    rig = sim_rig()
    clock = SimClock()
    sim = sample_participant(number, derive_seed(seed, "participant", number))
    world = SimWorld(
        clock, sim, rig.workcell, derive_seed(seed, "world", number),
        garments=dict(protocol.garments), clothing=dict(protocol.clothing),
    )  # fmt: skip
    ctx = SimContext(clock, world)
    robot = SimRobot("robot", dict(rig.robot.params), ctx)
    cap = SimCapacitiveSensor("capacitive", dict(rig.capacitive.params), ctx)
    ft = SimForceTorqueSensor("force_torque", dict(rig.force_torque.params), ctx)
    speed = rig.limits.max_speed_cm_s * CM
    monitor = SafetyMonitor(robot, SafetyLimits.from_spec(protocol.safety), clock,
                            max_speed_m_s=speed)  # fmt: skip
    engine = Engine(
        clock, robot, cap, ft, monitor,
        EngineConfig(workcell=rig.workcell, max_speed_m_s=speed),
        SimScene(world, seed), GroundTruthOutcomes(),
    )  # fmt: skip
    with robot, cap, ft:
        yield SimBench(clock, world, sim, robot, cap, ft, monitor, engine)
