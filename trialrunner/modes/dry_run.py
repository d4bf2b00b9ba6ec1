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
from trialrunner.modes import worlds
from trialrunner.modes.common import resumed_sim, run_to_folder, simulated
from trialrunner.modes.faults import FaultInjector
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import Mode, SessionSpec
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.faults import parse_faults
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import manifest_constants
from trialrunner.sim.seeds import WALL_ANCHOR_NS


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
    faults: FaultInjector | None = None,
    **more: Any,
) -> SessionSpec:
    """A session on the simulated rig and the simulated clock (a dry run, a sweep):
    the world, the simulated answers and outcomes, and ``faults`` if any (the devices,
    the watchdog on session time, the store and the acknowledgement under them);
    ``more`` are ``SessionSpec`` fields."""
    extra = {"sim_seed": seed, **(extra or {})}
    if constants.overrides():  # the shipped simulation leaves the manifest as it was
        extra["sim_constants"] = constants.overrides()
    if faults is not None:
        extra.update(faults.manifest())
        more.update(faults.spec_fields())
    world = worlds.simulated_rig(clock, loaded, rig, sim, seed, constants, pace=pace,
                                 context=None if faults is None else faults.context)  # fmt: skip
    return world.spec(
        mode, loaded, rig, participant, plan,
        GroundTruthOutcomes(),  # in the protocol's words: planned into each trial
        SimulatedAnswers(seed, participant.id), extra=extra, **more,
    )  # fmt: skip


def run_participant(job: DryRunJob, announce: Callable[[str], None] | None = None) -> Path:
    """One simulated participant's whole session; returns the session folder.

    ``announce`` gets the live outputs' lines (where to connect) for the operator."""
    loaded = load_protocol(job.protocol)
    require_simulable(loaded)  # a leg or a washcloth is refused, not simulated as a sleeve
    rig = load_rig(job.rig)
    sim, plan = simulated(loaded, job.seed, job.number, job.session, job.constants)
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS, pace=job.pace)
    faults = None
    if job.faults is not None:
        faults = FaultInjector(parse_faults(job.faults), clock, journal_only=job.journal_only)
    spec = sim_spec(loaded, rig, sim, sim.entry, plan, job.seed, clock, job.constants,
                    pace=job.pace, live=job.live, faults=faults)  # fmt: skip
    return run_to_folder(spec, job.out, announce)


def resume_dry_run(
    r: Resumable,
    pace: float | None = None,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
) -> Path:
    """Continue an interrupted dry run (or a sweep's recorded session) where its
    journal ends (journaled once the devices and the live outputs are open)."""
    constants = manifest_constants(r.store.manifest)
    sim, seed = resumed_sim(r, constants)
    # Anchor the new simulated clock after the journal's last entry: time stays monotonic.
    clock = SimClock(wall_anchor_ns=r.last_time_ns + 1_000_000_000, pace=pace)
    # a session that ran under faults goes on without them, still probed and watched
    faults = FaultInjector((), clock) if "sim_faults" in r.store.manifest else None
    spec = sim_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, clock, constants,
                    pace=pace, live=live, faults=faults)  # fmt: skip
    return run_to_folder(spec, r, announce)
