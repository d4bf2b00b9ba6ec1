"""A real session on the simulated rig (the dry run's own assembly), for hook tests."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path

from trialrunner.clock import SimClock
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.plan import Plan, plan_session
from trialrunner.recording.base import RecordTap
from trialrunner.session.assembly import Runtime, build_runtime, create_store, file_metadata
from trialrunner.session.session import Acknowledge, Session, SessionHooks
from trialrunner.sim.devices import SimContext
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, derive_seed, sim_participant

REPO = Path(__file__).resolve().parents[2]
SMOKE = load_protocol(REPO / "protocols/smoke.yaml")
SIM_RIG = load_rig(REPO / "rigs/sim.yaml")


@dataclass
class SimSession:
    runtime: Runtime
    session: Session
    plan: Plan
    folder: Path


@contextmanager
def sim_session(
    out: Path,
    *,
    trials: int = 2,
    hooks: SessionHooks | None = None,
    acknowledge: Acknowledge | None = None,
    taps: Sequence[RecordTap] = (),
) -> Iterator[SimSession]:
    """The first ``trials`` planned trials of the smoke protocol for SIM01, seed 0."""
    sim = sim_participant(0, 1)
    who = sim.entry
    plan = plan_session(SMOKE.protocol, who.id, who.number, derive_seed(0, "plan", 1))
    plan = replace(plan, trials=plan.trials[:trials])
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS)
    world = sim_world(clock, SMOKE, SIM_RIG.rig.workcell, sim, 0)
    ctx = SimContext(clock, world)
    scene = SimScene(world, 0)
    with (
        build_runtime(SMOKE, SIM_RIG, clock, scene, GroundTruthOutcomes(), ctx, taps=taps) as rt,
        create_store(out, SMOKE, SIM_RIG, who, plan, dry_run=True) as store,
    ):
        meta = file_metadata(SMOKE, SIM_RIG, who, plan.seed, dry_run=True)
        session = rt.session(store, plan, who, meta, hooks=hooks, acknowledge=acknowledge)
        yield SimSession(rt, session, plan, store.dir)
