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

import threading
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from trialrunner.clock import WallClock
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.faults import BY_DEVICE, Emulator, apply_fault
from trialrunner.emulators.touchboard import TouchBoardEmulator
from trialrunner.emulators.world import capacitance_source, wrench_source
from trialrunner.engine.result import AttemptResult
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.engine.streams import Streams
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions, open_live
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import build_runtime, create_store, file_metadata
from trialrunner.session.conductor import conduct
from trialrunner.session.resume import Resumable
from trialrunner.session.session import Go, SessionHooks, simulated_operator
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene
from trialrunner.sim.seeds import derive_seed, sim_participant
from trialrunner.sim.world import SimWorld
from trialrunner.types import StopReason

LOCAL_HOSTS = frozenset({"127.0.0.1", "localhost"})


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
    sim = sim_participant(job.seed, job.number)
    participant = sim.entry
    plan = plan_session(
        loaded.protocol,
        participant.id,
        participant.number,
        derive_seed(job.seed, "plan", job.number),
    )
    if job.trials is not None:
        plan = replace(plan, trials=plan.trials[: job.trials])
    clock = WallClock()
    world, board, box = _emulated_world(clock, loaded, rig, sim, job.seed)
    ctx = SimContext(clock, world)
    extra = {
        "sim_seed": job.seed,
        "rehearsal": "emulated Touch Board and ATI RDT, simulated robot, wall clock",
        "rehearsal_trials": len(plan.trials),
    }
    scene = SimScene(world, job.seed)
    outcomes = GroundTruthOutcomes()  # in the protocol's words: planned into each trial
    source = f"{loaded.protocol.study.id}.{participant.id}"
    # the emulators start first: the drivers connect to them when the runtime opens; the
    # live outputs before the session folder, so a taken port leaves no folder behind
    with (
        board,
        box,
        build_runtime(loaded, rig, clock, scene, outcomes, ctx) as rt,
        open_live(job.live, rt, source, announce=announce) as live,
        create_store(job.out, loaded, rig, participant, plan, dry_run=True, extra=extra) as store,
    ):
        meta = file_metadata(loaded, rig, participant, plan.seed, dry_run=True)
        hooks = SessionHooks()
        if job.attempts is not None:
            _limit(job.attempts, hooks)
        session = rt.session(
            store, plan, participant, meta, hooks=hooks, acknowledge=simulated_operator,
            taps=live.taps,
        )  # fmt: skip
        if progress is not None:
            report = progress
            hooks.after_attempt.append(
                lambda trial, result: report(session.done_count(), len(plan.trials))
            )
        conduct(session, loaded.protocol, SimulatedAnswers(job.seed, participant.id), meta)
        session.journal("session_start", participant=participant.id, seed=plan.seed, dry_run=True)
        with FaultSchedule(
            clock, {"touchboard": board, "ati-rdt": box}, job.faults, rt.engine.streams
        ):
            session.run()
    return store.dir


def _emulated_world(
    clock: WallClock, loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int
) -> tuple[SimWorld, TouchBoardEmulator, AtiRdtEmulator]:
    """The world of ``dryrun.sim_world`` on the wall clock, and the emulators it feeds."""
    ends = endpoints(rig)
    p = loaded.protocol
    world = SimWorld(
        clock, sim, rig.rig.workcell, derive_seed(seed, "world", sim.entry.number),
        garments=dict(p.garments), clothing=dict(p.clothing),
    )  # fmt: skip
    ctx = SimContext(clock, world)
    board = TouchBoardEmulator(
        capacitance_source(ctx, ends.touchboard_rate_hz),
        electrode=ends.electrode,
        rate_hz=ends.touchboard_rate_hz,
        link=ends.link,
        clock=clock.now,
        seed=seed,
    )
    box = AtiRdtEmulator(
        wrench_source(ctx, ends.rdt_rate_hz),
        port=ends.rdt_port,
        rate_hz=ends.rdt_rate_hz,
        counts_per_force=ends.counts_per_force,
        counts_per_torque=ends.counts_per_torque,
        clock=clock.now,
        seed=seed,
    )
    return world, board, box


def resume_rehearsal(
    r: Resumable, live: LiveOptions | None = None, announce: Callable[[str], None] | None = None
) -> Path:
    """Continue an interrupted rehearsal (``trialrunner resume``): the same simulated
    participant and world, fresh emulators, the journal's state (no staged faults), and
    the live outputs ``live`` asks for; journaled once all of them are open."""
    seed = int(r.store.manifest["sim_seed"])
    sim = sim_participant(seed, r.participant.number)
    clock = WallClock()
    world, board, box = _emulated_world(clock, r.loaded, r.rig, sim, seed)
    ctx = SimContext(clock, world)
    scene = SimScene(world, seed)
    source = f"{r.loaded.protocol.study.id}.{r.participant.id}"
    with (
        r.store,
        board,
        box,
        build_runtime(r.loaded, r.rig, clock, scene, GroundTruthOutcomes(), ctx) as rt,
        open_live(live, rt, source, announce=announce) as outputs,
    ):
        r.commit()  # a rehearsal has no operator to confirm
        meta = file_metadata(r.loaded, r.rig, r.participant, r.plan.seed, dry_run=True)
        session = rt.session(r.store, r.plan, r.participant, meta,
                             acknowledge=simulated_operator, taps=outputs.taps)  # fmt: skip
        conduct(session, r.loaded.protocol, SimulatedAnswers(seed, r.participant.id), meta)
        session.run(r.state)
    return r.store.dir


def _limit(n: int, hooks: SessionHooks) -> None:
    """End the session (resumably) once ``n`` attempts have run."""
    ran = [0]

    def count(trial: PlannedTrial, result: AttemptResult) -> None:
        if result.stop_reason is not StopReason.HOST_STALL:  # the machine, not the trial
            ran[0] += 1

    hooks.before_attempt.append(lambda trial, attempt: Go.GO if ran[0] < n else Go.END)
    hooks.after_attempt.append(count)


class FaultSchedule:
    """Injects each scheduled fault at its session time and logs it in the open attempt's
    recording (``/events``, warning), so the record says which faults were staged."""

    def __init__(
        self,
        clock: WallClock,
        emulators: dict[str, Emulator],
        faults: tuple[tuple[float, str, str], ...],
        streams: Streams,
    ) -> None:
        for _, device, command in faults:
            if device not in emulators:
                raise InputError(f"fault {command!r}: no emulator {device!r} (touchboard, ati-rdt)")
            name = command.split()[0] if command.split() else ""
            if name not in BY_DEVICE[device]:
                raise InputError(f"fault {command!r}: {device} has no fault {name!r}")
        self._clock = clock
        self._emulators = emulators
        self._faults = sorted(faults)
        self._streams = streams
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="rehearsal-faults", daemon=True)

    def __enter__(self) -> FaultSchedule:
        if self._faults:
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2.0)

    def _run(self) -> None:
        for t, device, command in self._faults:
            if self._stop.wait(max(0.0, t - self._clock.now())):
                return
            apply_fault(self._emulators[device], command)
            msg = f"rehearsal: {device} fault injected: {command}"
            self._streams.event(self._clock.now(), 4, "rehearsal.fault", msg)
