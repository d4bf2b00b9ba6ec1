"""A rehearsal: the protocol in real time against the sensor emulators and the sim robot.

What a lab runs before connecting hardware (``rigs/emulated.yaml``): the session,
engine, safety monitor and MCAP recorder run exactly as live, on the ``WallClock``,
with the real Touch Board and ATI RDT drivers reading a pty and UDP on 127.0.0.1.
The emulators behind them are fed by the simulated world (``world.py``) in this
process, so the capacitance and force follow the simulated robot and participant;
the sim robot executes the commands. Outcomes are the simulator's ground truth and
the session is marked a dry run (no real participant).

The rig must name ``touchboard`` with a filesystem ``port`` (the emulator's pty
link goes there) and ``ati-rdt`` on 127.0.0.1 (the emulator serves that port).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import WallClock
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.faults import Emulator
from trialrunner.emulators.schedule import FaultSchedule
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.emulators.world import capacitance_source, wrench_source
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import simulated
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import Runtime, run_spec
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import sim_participant

LOCAL_HOSTS = frozenset({"127.0.0.1", "localhost"})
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


@dataclass(frozen=True, slots=True)
class Endpoints:
    """Where the rig's drivers will look, so the emulators are put there."""

    link: Path
    electrode: int
    touchboard_rate_hz: float
    rdt_port: int
    rdt_rate_hz: float
    counts_per_force: float
    counts_per_torque: float


def endpoints(rig: LoadedRig) -> Endpoints:
    """Read the emulator endpoints from the rig; InputError (file:line:col) if it cannot be."""
    from trialrunner.drivers.ati_rdt import AtiRdtParams
    from trialrunner.drivers.touchboard import TouchBoardParams

    r, doc, file = rig.rig, rig.document, str(rig.path)
    problems: list[Problem] = []

    def problem(at: tuple[str, ...], msg: str) -> None:
        problems.append(Problem(file, *doc.locate(at), ".".join(at), msg))

    if r.robot.driver != "sim":
        problem(("robot", "driver"), "a rehearsal drives the simulated robot: use 'sim'")
    if r.capacitive.driver != "touchboard":
        problem(("capacitive", "driver"), "a rehearsal emulates the Touch Board: use 'touchboard'")
    if r.force_torque.driver != "ati-rdt":
        problem(("force_torque", "driver"), "a rehearsal emulates an ATI RDT box: use 'ati-rdt'")
    if problems:
        raise InputError(problems)
    tb = TouchBoardParams.model_validate(r.capacitive.params)
    rdt = AtiRdtParams.model_validate(r.force_torque.params)
    if "://" in tb.port:
        problem(("capacitive", "params", "port"), "the emulator's pty link needs a file path")
    if rdt.host not in LOCAL_HOSTS:
        problem(("force_torque", "params", "host"), "the RDT emulator serves 127.0.0.1 only")
    if problems:
        raise InputError(problems)
    return Endpoints(
        link=Path(tb.port),
        electrode=tb.electrode,
        touchboard_rate_hz=tb.nominal_rate_hz,
        rdt_port=rdt.port,
        rdt_rate_hz=rdt.rate_hz,
        counts_per_force=rdt.counts_per_force,
        counts_per_torque=rdt.counts_per_torque,
    )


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
    ends = endpoints(rig)
    clock = WallClock()
    world = sim_world(clock, loaded, rig.rig.workcell, sim, seed)
    ctx = SimContext(clock, world)
    board = TouchBoardEmulator(
        capacitance_source(ctx, ends.touchboard_rate_hz), electrode=ends.electrode,
        rate_hz=ends.touchboard_rate_hz, link=ends.link, clock=clock.now, seed=seed,
    )  # fmt: skip
    box = AtiRdtEmulator(
        wrench_source(ctx, ends.rdt_rate_hz), port=ends.rdt_port, rate_hz=ends.rdt_rate_hz,
        counts_per_force=ends.counts_per_force, counts_per_torque=ends.counts_per_torque,
        clock=clock.now, seed=seed,
    )  # fmt: skip
    extra = {"sim_seed": seed, "rehearsal": REHEARSAL, "rehearsal_trials": len(plan.trials)}
    spec = SessionSpec(
        "emulated_rehearsal", loaded, rig, participant, plan, clock, SimScene(world, seed),
        GroundTruthOutcomes(), SimulatedAnswers(seed, participant.id), context=ctx,
        extra=extra, started_first=(board, box), **more,
    )  # fmt: skip
    return spec, {"touchboard": board, "ati-rdt": box}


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
    ran = run_spec(spec, job.out, announce)
    assert ran.folder is not None  # the simulated operator always starts
    return ran.folder


def resumed_spec(r: Resumable, live: LiveOptions | None = None) -> SessionSpec:
    """The interrupted rehearsal ``r`` as a spec for ``run_spec(spec, r)``: the same
    simulated participant and world, fresh emulators, no staged faults, and the live
    outputs ``live`` asks for. A caller may replace its sources (``dataclasses.replace``)
    before running it, as with a new session's ``emulated_spec``."""
    seed = int(r.store.manifest["sim_seed"])
    sim = sim_participant(seed, r.participant.number)
    spec, _ = emulated_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, live=live)
    return spec


def resume_rehearsal(
    r: Resumable, live: LiveOptions | None = None, announce: Callable[[str], None] | None = None
) -> Path:
    """Continue an interrupted rehearsal (``trialrunner resume``) on ``resumed_spec``,
    the journal's state; journaled once the emulators, devices and outputs are open."""
    spec = resumed_spec(r, live)
    run_spec(spec, r, announce)
    return r.store.dir
