"""A rehearsal: the protocol in real time against the sensor emulators and the sim robot.

What a lab runs before connecting hardware (``rigs/emulated.yaml``): the session,
engine, safety monitor and MCAP recorder run exactly as live, on the ``WallClock``,
with the real Touch Board and ATI RDT drivers reading a pty and UDP on 127.0.0.1.
The emulators behind them are fed by the simulated world (``world.py``) in this
process, so the capacitance and force follow the simulated robot and participant;
the sim robot executes the commands. Outcomes are the simulator's ground truth and
the session is marked a dry run (no real participant).

The rig must name ``touchboard`` with a filesystem ``port`` (the emulator's pty
link goes there) and ``ati-rdt`` on 127.0.0.1 (the emulator serves that port):
``emulators/endpoints.py`` reads them, ``modes/worlds.py`` builds the world.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.emulators.endpoints import endpoints
from trialrunner.emulators.faults import Emulator
from trialrunner.emulators.schedule import FaultSchedule
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes import worlds
from trialrunner.modes.common import resumed_sim, run_to_folder, simulated
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import Runtime
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.participants import SimParticipant

REHEARSAL = "emulated Touch Board and ATI RDT, simulated robot, wall clock"


@dataclass(frozen=True, slots=True)
class RehearsalJob:
    protocol: Path
    rig: Path
    out: Path
    number: int = 1
    seed: int = 0
    trials: int | None = None  # only the first N planned trials (a quick check)
    attempts: int | None = None  # stop (resumably) after this many attempts
    faults: tuple[tuple[float, str, str], ...] = ()  # (session s, "touchboard"|"ati-rdt", command)
    live: LiveOptions | None = None  # --foxglove / --lsl
    session: int = 1  # which of the participant's sessions (format /2)


def emulated_spec(
    loaded: LoadedProtocol,
    rig: LoadedRig,
    sim: SimParticipant,
    participant: Participant,
    plan: Plan,
    seed: int,
    **more: Any,
) -> tuple[SessionSpec, dict[str, Emulator]]:
    """The rehearsal's session on the wall clock, and its emulators (started first:
    the drivers connect to them when the devices open); ``more`` are spec fields."""
    world, emulators = worlds.emulated_rig(loaded, rig, sim, seed)
    extra = {"sim_seed": seed, "rehearsal": REHEARSAL, "rehearsal_trials": len(plan.trials)}
    spec = world.spec("emulated_rehearsal", loaded, rig, participant, plan, GroundTruthOutcomes(),
                      SimulatedAnswers(seed, participant.id), extra=extra, **more)  # fmt: skip
    return spec, emulators


def run_rehearsal(
    job: RehearsalJob,
    progress: Callable[[int, int], None] | None = None,
    announce: Callable[[str], None] | None = None,
) -> Path:
    """One simulated participant's session in real time; returns the session folder.
    ``progress(done, planned)`` is called after each attempt (trials done so far);
    ``announce`` gets the live outputs' lines (where to connect) for the operator."""
    loaded = load_protocol(job.protocol)
    require_simulable(loaded)  # the world is simulated: a leg or a washcloth is refused
    rig = load_rig(job.rig)
    endpoints(rig)  # refuse a rig that cannot be emulated before anything is written
    sim, plan = simulated(loaded, job.seed, job.number, job.session, trials=job.trials)
    faults = job.faults

    def staged(rt: Runtime) -> FaultSchedule:
        return FaultSchedule(rt.clock, emulators, faults, rt.engine.streams)

    spec, emulators = emulated_spec(
        loaded, rig, sim, sim.entry, plan, job.seed, live=job.live, attempts=job.attempts,
        progress=progress, while_running=staged,
    )  # fmt: skip
    FaultSchedule.check(emulators, faults)  # a bad schedule is refused before anything starts
    return run_to_folder(spec, job.out, announce)


def resumed_spec(r: Resumable, live: LiveOptions | None = None) -> SessionSpec:
    """The interrupted rehearsal ``r`` as a spec for ``run_spec(spec, r)``: the same
    simulated participant and world, fresh emulators, no staged faults, and the live
    outputs ``live`` asks for. A caller may replace its sources (``dataclasses.replace``)
    before running it, as with a new session's ``emulated_spec``."""
    sim, seed = resumed_sim(r)
    return emulated_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, live=live)[0]


def resume_rehearsal(
    r: Resumable, live: LiveOptions | None = None, announce: Callable[[str], None] | None = None
) -> Path:
    """Continue an interrupted rehearsal (``trialrunner resume``) on ``resumed_spec``,
    the journal's state; journaled once the emulators, devices and outputs are open."""
    return run_to_folder(resumed_spec(r, live), r, announce)
