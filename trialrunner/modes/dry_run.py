"""Dry runs: whole sessions for simulated participants on the simulated rig.

The same session, engine, safety monitor and recorder as a live session; only the
devices (the rig's ``sim`` backends) and the clock (discrete-event, as fast as the
CPU allows, or ``pace`` × real time) differ. Deterministic for a seed: the plan
seed and the simulated participant derive from (seed, participant number).

With ``faults`` (``dry-run --fault``, a campaign's sessions) the session runs under
those faults on the simulated clock (``modes/faults.py``); they are recorded in the
manifest (``sim_faults``) and what the rig did is in the folder's probe file.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import SimClock
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions, open_live
from trialrunner.modes.faults import FaultInjector
from trialrunner.recording.store import SessionStore
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import build_runtime, create_store, file_metadata
from trialrunner.session.conductor import conduct
from trialrunner.session.resume import Resumable
from trialrunner.session.session import Acknowledge, simulated_operator
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.devices import SimContext
from trialrunner.sim.faults import parse_faults
from trialrunner.sim.scene import SimScene, manifest_constants, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, derive_seed, sim_participant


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
    faults: tuple[str, ...] | None = None  # "SECONDS DEVICE COMMAND" (sim/faults.py)
    journal_only: bool = False  # with faults: no attempt MCAP files (campaign sessions)


def run_participant(job: DryRunJob, announce: Callable[[str], None] | None = None) -> Path:
    """One simulated participant's whole session; returns the session folder.

    ``announce`` gets the live outputs' lines (where to connect) for the operator."""
    loaded = load_protocol(job.protocol)
    require_simulable(loaded)  # a leg or a washcloth is refused, not simulated as a sleeve
    rig = load_rig(job.rig)
    sim = sim_participant(job.seed, job.number, job.constants)
    participant = sim.entry
    plan = plan_session(
        loaded.protocol,
        participant.id,
        participant.number,
        derive_seed(job.seed, "plan", job.number),
        job.session,
    )
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS, pace=job.pace)
    world = sim_world(clock, loaded, rig.rig.workcell, sim, job.seed, job.constants)
    scene = SimScene(world, job.seed)
    faults = None
    if job.faults is not None:
        faults = FaultInjector(parse_faults(job.faults), clock, journal_only=job.journal_only)
    ctx = SimContext(clock, world) if faults is None else faults.context(world)
    # Devices first: a rig that cannot open leaves no session folder behind.
    outcomes = GroundTruthOutcomes()  # in the protocol's words: planned into each trial
    try:
        return _run(job, loaded, rig, participant, plan, clock, scene, outcomes, ctx, faults,
                    announce)  # fmt: skip
    finally:
        if faults is not None:
            faults.close()  # after the devices closed: the probe hears the last halt


def _run(
    job: DryRunJob, loaded: Any, rig: Any, participant: Any, plan: Any, clock: SimClock,
    scene: SimScene, outcomes: GroundTruthOutcomes, ctx: SimContext,
    faults: FaultInjector | None, announce: Callable[[str], None] | None,
) -> Path:  # fmt: skip
    with (
        build_runtime(loaded, rig, clock, scene, outcomes, ctx) as rt,
        open_live(
            job.live, rt, f"{loaded.protocol.study.id}.{participant.id}", job.pace, announce
        ) as live,
    ):
        extra: dict[str, Any] = {"sim_seed": job.seed}
        if plan.v2:
            extra["session_number"] = plan.session
        overrides = job.constants.overrides()
        if overrides:  # the shipped simulation leaves the manifest as it was
            extra["sim_constants"] = overrides
        if faults is not None:
            faults.attach_runtime(rt)
            extra["sim_faults"] = faults.plan.texts
        store_class = SessionStore if faults is None else faults.store_class
        with create_store(
            job.out, loaded, rig, participant, plan, dry_run=True, extra=extra,
            store_class=store_class,
        ) as store:  # fmt: skip
            acknowledge: Acknowledge = simulated_operator
            if faults is not None:
                faults.attach_store(store)
                acknowledge = faults.acknowledge(simulated_operator)
            meta = file_metadata(loaded, rig, participant, plan.seed, dry_run=True)
            session = rt.session(
                store, plan, participant, meta, acknowledge=acknowledge, taps=live.taps
            )
            answers = SimulatedAnswers(job.seed, participant.id)
            conduct(session, loaded.protocol, answers, meta)
            number = {"session": plan.session} if plan.v2 else {}
            session.journal("session_start", participant=participant.id, seed=plan.seed,
                            dry_run=True, **number)  # fmt: skip
            session.run()
    return store.dir


def resume_dry_run(
    r: Resumable,
    pace: float | None = None,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
) -> Path:
    """Continue an interrupted dry run where its journal ends (journaled once the
    devices and the live outputs ``live`` asks for are open)."""
    manifest = r.store.manifest
    seed = int(manifest["sim_seed"])
    constants = manifest_constants(manifest)
    sim = sim_participant(seed, r.participant.number, constants)
    # Anchor the new simulated clock after the journal's last entry: time stays monotonic.
    clock = SimClock(wall_anchor_ns=r.last_time_ns + 1_000_000_000, pace=pace)
    world = sim_world(clock, r.loaded, r.rig.rig.workcell, sim, seed, constants)
    scene = SimScene(world, seed)
    # a session that ran under faults goes on without them, still probed and watched
    faults = FaultInjector((), clock) if "sim_faults" in manifest else None
    ctx = SimContext(clock, world) if faults is None else faults.context(world)
    outcomes = GroundTruthOutcomes()
    source = f"{r.loaded.protocol.study.id}.{r.participant.id}"
    with (
        contextlib.ExitStack() as stack,
        r.store,
        build_runtime(r.loaded, r.rig, clock, scene, outcomes, ctx) as rt,
        open_live(live, rt, source, pace, announce) as outputs,
    ):
        if faults is not None:
            stack.callback(faults.close)  # after the devices closed: it hears the last halt
        r.commit()  # a dry run has no operator to confirm
        acknowledge: Acknowledge = simulated_operator
        if faults is not None:
            faults.attach_runtime(rt)
            faults.attach_store(r.store)
            acknowledge = faults.acknowledge(simulated_operator)
        meta = file_metadata(r.loaded, r.rig, r.participant, r.plan.seed, dry_run=True)
        session = rt.session(r.store, r.plan, r.participant, meta,
                             acknowledge=acknowledge, taps=outputs.taps)  # fmt: skip
        conduct(session, r.loaded.protocol, SimulatedAnswers(seed, r.participant.id), meta)
        session.run(r.state)
    return r.store.dir
