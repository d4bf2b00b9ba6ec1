"""Dry runs: whole sessions for simulated participants on the simulated rig.

The same session, engine, safety monitor and recorder as a live session; only the
devices (the rig's ``sim`` backends) and the clock (discrete-event, as fast as the
CPU allows, or ``pace`` × real time) differ. Deterministic for a seed: the plan
seed and the simulated participant derive from (seed, participant number).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import SimClock
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import simulated
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import run_spec
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import Mode, SessionSpec
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, manifest_constants, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, sim_participant


@dataclass(frozen=True, slots=True)
class DryRunJob:
    protocol: Path
    rig: Path
    out: Path
    number: int
    seed: int
    pace: float | None = None
    constants: SimConstants = DEFAULT  # the simulation (``sim/constants.py``)
    session: int = 1  # which of the participant's sessions (format /2)
    live: LiveOptions | None = None  # --foxglove / --lsl (one participant, paced)


def sim_spec(
    loaded: LoadedProtocol,
    rig: LoadedRig,
    sim: SimParticipant,
    participant: Participant,
    plan: Plan,
    seed: int,
    clock: SimClock,
    constants: SimConstants = DEFAULT,
    *,
    pace: float | None = None,
    mode: Mode = "dry_run",
    extra: dict[str, Any] | None = None,
    **more: Any,
) -> SessionSpec:
    """A session on the simulated rig and the simulated clock (a dry run, a sweep):
    the world, the simulated answers and outcomes; ``more`` are ``SessionSpec`` fields."""
    world = sim_world(clock, loaded, rig.rig.workcell, sim, seed, constants)
    extra = {"sim_seed": seed, **(extra or {})}
    if constants.overrides():  # the shipped simulation leaves the manifest as it was
        extra["sim_constants"] = constants.overrides()
    return SessionSpec(
        mode, loaded, rig, participant, plan, clock, SimScene(world, seed),
        GroundTruthOutcomes(),  # in the protocol's words: planned into each trial
        SimulatedAnswers(seed, participant.id), context=SimContext(clock, world),
        extra=extra, live_pace=pace, **more,
    )  # fmt: skip


def run_participant(job: DryRunJob, announce: Callable[[str], None] | None = None) -> Path:
    """One simulated participant's whole session; returns the session folder.

    ``announce`` gets the live outputs' lines (where to connect) for the operator."""
    loaded = load_protocol(job.protocol)
    require_simulable(loaded)  # a leg or a washcloth is refused, not simulated as a sleeve
    rig = load_rig(job.rig)
    sim, plan = simulated(loaded, job.seed, job.number, job.session, job.constants)
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS, pace=job.pace)
    spec = sim_spec(loaded, rig, sim, sim.entry, plan, job.seed, clock, job.constants,
                    pace=job.pace, live=job.live)  # fmt: skip
    ran = run_spec(spec, job.out, announce)
    assert ran.folder is not None  # the simulated operator always starts
    return ran.folder


def resume_dry_run(
    r: Resumable,
    pace: float | None = None,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
) -> Path:
    """Continue an interrupted dry run (or a sweep's recorded session) where its
    journal ends (journaled once the devices and the live outputs are open)."""
    manifest = r.store.manifest
    seed = int(manifest["sim_seed"])
    constants = manifest_constants(manifest)
    sim = sim_participant(seed, r.participant.number, constants)
    # Anchor the new simulated clock after the journal's last entry: time stays monotonic.
    clock = SimClock(wall_anchor_ns=r.last_time_ns + 1_000_000_000, pace=pace)
    spec = sim_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, clock, constants,
                    pace=pace, live=live)  # fmt: skip
    run_spec(spec, r, announce)
    return r.store.dir
