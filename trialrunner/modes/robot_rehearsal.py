"""The robot-in-the-loop rehearsal: a real arm runs the whole protocol with a virtual participant.

A rig whose robot is real (``rosbridge`` or a lab's plugin) and whose capacitive and
F/T drivers are ``sim`` rehearses in free air before anyone sits down. Everything
runs as live, on the wall clock: the session, engine, safety monitor, recorder and
the real robot adapter, which receives every setpoint through the gate. The
simulated participant, garment and sensors are computed from the robot's
*measured* pose (``MeasuredArm`` stands in for the simulated manipulator in the
world), so the capacitive control loop closes through the real arm's own lags
and errors. The simulated F/T leaves out the tool's inertia (a measured pose
differentiated twice is noise, not force).

No software acknowledges a stop here: the person at the terminal does (``prompt``;
with no terminal the session pauses, resumably, at the first stop).

The session is a dry run in the record (``dry_run: true``, ``rehearsal`` in the
manifest), the participant is always simulated (``SIMnn``) and outcomes are the
simulator's ground truth: a registered participant is refused.
"""

from __future__ import annotations

import collections
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from trialrunner.clock import Clock, WallClock
from trialrunner.devices.base import RobotAdapter
from trialrunner.devices.registry import Role
from trialrunner.engine.result import AttemptResult
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, plan_session
from trialrunner.inputs.rig import Rig
from trialrunner.inputs.simulable import require_simulable
from trialrunner.live.outputs import LiveOptions, open_live
from trialrunner.recording.base import RecordTap
from trialrunner.recording.store import SessionStore
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import Runtime, build_runtime, create_store, file_metadata
from trialrunner.session.conductor import conduct
from trialrunner.session.person import Prompt, nobody, person_acknowledges, unacknowledged_stop
from trialrunner.session.reconnect import reconnect_between_attempts
from trialrunner.session.resume import Resumable
from trialrunner.session.session import Go, Session, SessionHooks
from trialrunner.sim.devices import SimContext
from trialrunner.sim.manipulator import Manipulator
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene
from trialrunner.sim.seeds import derive_seed, sim_participant
from trialrunner.sim.world import SimWorld
from trialrunner.types import Pose, SafetyStop, StopReason, Vec3

log = logging.getLogger(__name__)

VELOCITY_WINDOW_S = 0.03  # measured poses at least this far apart give the velocity
CM = 0.01
REHEARSAL = "robot-in-the-loop: real robot, simulated participant and sensors, wall clock"


def is_robot_in_the_loop(rig: Rig) -> bool:
    """A real robot with both sensors simulated."""
    return (
        rig.robot.driver != "sim" and rig.capacitive.driver == "sim"
        and rig.force_torque.driver == "sim"
    )  # fmt: skip


def require_robot_in_the_loop(rig: LoadedRig) -> None:
    r, doc, file = rig.rig, rig.document, str(rig.path)
    problems = []

    def problem(role: str, message: str) -> None:
        problems.append(Problem(file, *doc.locate((role, "driver")), f"{role}.driver", message))

    if r.robot.driver == "sim":
        problem("robot", "a robot-in-the-loop rehearsal drives a real robot, not 'sim'")
    for role in ("capacitive", "force_torque"):
        if getattr(r, role).driver != "sim":
            problem(role, "the virtual participant's sensors are simulated: use 'sim'")
    if problems:
        raise InputError(problems)


class MeasuredArm(Manipulator):
    """The world's end effector, read from a real robot's measured pose.

    Commands never reach it (they go to the robot through the gate); ``advance``
    samples the robot's pose for a finite-difference velocity. Until ``attach`` it
    stands at ``home``; a pose the robot cannot give (stale, lost) leaves the last
    one in place: the safety monitor, not the world, deals with that. The world is
    in the robot's command frame (the fist at ``workcell.fist_top_m``), as the pose is.
    """

    def __init__(self, home: Vec3) -> None:
        super().__init__(home)
        self._robot: RobotAdapter | None = None
        self._pos: Vec3 = home
        self._vel: Vec3 = (0.0, 0.0, 0.0)
        self._history: collections.deque[tuple[float, Vec3]] = collections.deque(maxlen=32)

    def attach(self, robot: RobotAdapter) -> None:
        self._robot = robot

    def _read(self) -> None:
        if self._robot is None:
            return
        try:
            pose: Pose = self._robot.pose()
        except Exception:  # stale or lost: the monitor trips on it; keep the last pose
            return
        self._pos = pose.position
        hist = self._history
        hist.append((self.t, self._pos))
        for t0, p0 in reversed(hist):
            if self.t - t0 >= VELOCITY_WINDOW_S:
                dt = self.t - t0
                self._vel = (
                    (self._pos[0] - p0[0]) / dt,
                    (self._pos[1] - p0[1]) / dt,
                    (self._pos[2] - p0[2]) / dt,
                )
                break

    def set_target(self, x: float, y: float, z: float) -> None:
        return None  # the real robot takes its targets from the gate

    def halt(self) -> None:
        return None

    def advance(self, dt: float) -> None:
        if dt > 0.0:
            self.t += dt
            self._read()

    def position(self) -> Vec3:
        return self._pos

    def velocity(self) -> Vec3:
        return self._vel

    def acceleration(self) -> Vec3:
        return (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class LoopWorld:
    """The virtual participant's world and the per-role device contexts for it."""

    world: SimWorld
    arm: MeasuredArm
    contexts: dict[Role, object]


def loop_world(
    clock: Clock, loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int
) -> LoopWorld:
    require_simulable(loaded)  # the participant is simulated: a leg or a washcloth is refused
    w = rig.rig.workcell
    home = (
        (w.fist_x_cm - w.lead_in_cm) * CM,
        w.fist_y_cm * CM,
        w.fist_top_m(sim.entry.fist_height_cm) + w.clearance_cm * CM,
    )
    arm = MeasuredArm(home)
    p = loaded.protocol
    world = SimWorld(
        clock, sim, w, derive_seed(seed, "world", sim.entry.number),
        garments=dict(p.garments), clothing=dict(p.clothing), manipulator=arm,
    )  # fmt: skip
    ctx = SimContext(clock, world)
    return LoopWorld(world, arm, {"robot": clock, "capacitive": ctx, "force_torque": ctx})


@dataclass(frozen=True, slots=True)
class LoopJob:
    protocol: Path
    rig: Path
    out: Path
    number: int = 1
    seed: int = 0
    trials: int | None = None
    attempts: int | None = None
    live: LiveOptions | None = None  # --foxglove / --lsl


def run_robot_rehearsal(
    job: LoopJob, announce: Callable[[str], None] | None = None, prompt: Prompt = nobody
) -> Path:
    """Rehearse the protocol with the rig's real robot and a simulated participant;
    ``announce`` gets the live outputs' lines (where to connect); ``prompt`` asks the
    person at the terminal to acknowledge each stop (``session/person.py``)."""
    loaded = load_protocol(job.protocol)
    rig = load_rig(job.rig)
    require_robot_in_the_loop(rig)
    sim = sim_participant(job.seed, job.number)
    participant = sim.entry
    plan = plan_session(loaded.protocol, participant.id, participant.number,
                        derive_seed(job.seed, "plan", job.number))  # fmt: skip
    if job.trials is not None:
        plan = replace(plan, trials=plan.trials[: job.trials])
    clock = WallClock()
    loop = loop_world(clock, loaded, rig, sim, job.seed)
    scene = SimScene(loop.world, job.seed)
    # the robot opens first: a robot that cannot be reached leaves no session folder
    source = f"{loaded.protocol.study.id}.{participant.id}"
    with (
        build_runtime(
            loaded, rig, clock, scene, GroundTruthOutcomes(), contexts=loop.contexts
        ) as rt,
        open_live(job.live, rt, source, announce=announce) as live,
    ):
        loop.arm.attach(rt.robot)
        extra: dict[str, Any] = {"sim_seed": job.seed, "rehearsal": REHEARSAL,
                                 "robot_in_the_loop": True,
                                 "rehearsal_trials": len(plan.trials)}  # fmt: skip
        with create_store(job.out, loaded, rig, participant, plan, dry_run=True,
                          extra=extra) as store:  # fmt: skip
            meta = file_metadata(loaded, rig, participant, plan.seed, dry_run=True)
            hooks = SessionHooks()
            if job.attempts is not None:
                _limit(job.attempts, hooks)
            session = _session(rt, store, plan, participant, meta, hooks, prompt, live.taps)
            conduct(session, loaded.protocol, SimulatedAnswers(job.seed, participant.id), meta)
            session.journal("session_start", participant=participant.id, seed=plan.seed,
                            dry_run=True, rehearsal=REHEARSAL)  # fmt: skip
            session.run()
    return store.dir


def resume_robot_rehearsal(
    r: Resumable,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
    prompt: Prompt = nobody,
) -> Path:
    """Continue an interrupted robot-in-the-loop rehearsal (``trialrunner resume``): the
    same simulated participant, the robot reconnected, the journal's state, and the live
    outputs ``live`` asks for."""
    seed = int(r.store.manifest["sim_seed"])
    sim = sim_participant(seed, r.participant.number)
    clock = WallClock()
    loop = loop_world(clock, r.loaded, r.rig, sim, seed)
    scene = SimScene(loop.world, seed)
    source = f"{r.loaded.protocol.study.id}.{r.participant.id}"
    with r.store, build_runtime(
        r.loaded, r.rig, clock, scene, GroundTruthOutcomes(), contexts=loop.contexts
    ) as rt:  # fmt: skip
        loop.arm.attach(rt.robot)
        with open_live(live, rt, source, announce=announce) as outputs:
            r.commit()  # nothing is journaled before the robot and the outputs are up
            meta = file_metadata(r.loaded, r.rig, r.participant, r.plan.seed, dry_run=True)
            session = _session(rt, r.store, r.plan, r.participant, meta, SessionHooks(),
                               prompt, outputs.taps)  # fmt: skip
            conduct(session, r.loaded.protocol, SimulatedAnswers(seed, r.participant.id), meta)
            earlier = unacknowledged_stop(r.store.entries())
            if earlier is not None and not _acknowledged(session, earlier):
                session.ended_early = True  # nothing moves: the stop was not cleared
                return r.store.dir
            session.run(r.state)
    return r.store.dir


def _session(
    rt: Runtime, store: SessionStore, plan: Plan, participant: Participant,
    meta: dict[str, dict[str, str]], hooks: SessionHooks, prompt: Prompt,
    taps: Sequence[RecordTap] = (),
) -> Session:  # fmt: skip
    """The rehearsal's session: a real arm moves, so the person at the terminal (never
    the software) acknowledges every stop (``person.py``); a robot lost in an attempt
    reconnects after that acknowledgement, before the next attempt."""
    journal: list[Session] = []
    ack = person_acknowledges(prompt, lambda *a, **k: journal[0].journal(*a, **k))
    session = rt.session(store, plan, participant, meta, hooks=hooks,
                         acknowledge=ack, taps=taps)  # fmt: skip
    journal.append(session)
    hooks.before_attempt.append(
        reconnect_between_attempts(
            rt.robot, lambda text: _note(session, text), rt.monitor, rt.clock, rt.watchdogs
        )
    )
    return session


def _acknowledged(session: Session, stop: SafetyStop) -> bool:
    """An earlier run's unacknowledged stop, put to the person before anything moves."""
    ack = session.acknowledger
    by = None if ack is None else ack(stop)
    if by is None:
        session.journal("note", kind="resume_declined", stop_reason=str(stop.reason),
                        text=f"the earlier stop was not acknowledged: {stop.detail}")  # fmt: skip
        return False
    session.journal("note", kind="stop_acknowledged", stop_reason=str(stop.reason), by=by,
                    text=f"stop acknowledged by the {by}: {stop.detail}")  # fmt: skip
    return True


def _note(session: Session, text: str) -> None:
    session.journal("note", kind="robot_reconnect", text=text)


def _limit(n: int, hooks: SessionHooks) -> None:
    ran = [0]

    def count(trial: object, result: AttemptResult) -> None:
        if result.stop_reason is not StopReason.HOST_STALL:  # the machine, not the trial
            ran[0] += 1

    hooks.before_attempt.append(lambda trial, attempt: Go.GO if ran[0] < n else Go.END)
    hooks.after_attempt.append(count)
