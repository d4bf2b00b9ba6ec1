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

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import WallClock
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.rig import is_robot_in_the_loop
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import simulated
from trialrunner.recording.journal import SessionState
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.assembly import run_spec
from trialrunner.session.person import (
    Prompt,
    earlier_stop_cleared,
    nobody,
    person_acknowledges,
)
from trialrunner.session.resume import Resumable
from trialrunner.session.session import Session
from trialrunner.session.spec import Operator, SessionSpec
from trialrunner.sim.loop import LoopWorld, MeasuredArm, loop_world
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene
from trialrunner.sim.seeds import sim_participant
from trialrunner.types import SafetyStop

log = logging.getLogger(__name__)
__all__ = [
    "LoopJob", "LoopWorld", "MeasuredArm", "is_robot_in_the_loop", "loop_spec", "loop_world",
    "require_robot_in_the_loop", "resume_robot_rehearsal", "resumed_loop_spec",
    "run_robot_rehearsal",
]  # fmt: skip

REHEARSAL = "robot-in-the-loop: real robot, simulated participant and sensors, wall clock"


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
    session: int = 1  # which of the participant's sessions (format /2)


def loop_spec(
    loaded: LoadedProtocol,
    rig: LoadedRig,
    sim: SimParticipant,
    participant: Participant,
    plan: Plan,
    seed: int,
    **more: Any,
) -> SessionSpec:
    """The rehearsal's session: the world follows the real robot (attached as soon as
    it opens: the robot opens first, so one that cannot be reached leaves no folder);
    a robot lost in an attempt reconnects before the next one."""
    clock = WallClock()
    loop = loop_world(clock, loaded, rig, sim, seed)
    extra = {"sim_seed": seed, "rehearsal": REHEARSAL, "robot_in_the_loop": True,
             "rehearsal_trials": len(plan.trials)}  # fmt: skip
    more.setdefault("operator", PersonAtTheTerminal(nobody))  # never the software
    return SessionSpec(
        "robot_rehearsal", loaded, rig, participant, plan, clock, SimScene(loop.world, seed),
        GroundTruthOutcomes(), SimulatedAnswers(seed, participant.id), contexts=loop.contexts,
        extra=extra, reconnect=True, on_open=lambda rt: loop.arm.attach(rt.robot), **more,
    )  # fmt: skip


def run_robot_rehearsal(
    job: LoopJob, announce: Callable[[str], None] | None = None, prompt: Prompt = nobody
) -> Path:
    """Rehearse the protocol with the rig's real robot and a simulated participant;
    ``announce`` gets the live outputs' lines (where to connect); ``prompt`` asks the
    person at the terminal to acknowledge each stop (``session/person.py``)."""
    loaded = load_protocol(job.protocol)
    rig = load_rig(job.rig)
    require_robot_in_the_loop(rig)
    sim, plan = simulated(loaded, job.seed, job.number, job.session, trials=job.trials)
    spec = loop_spec(loaded, rig, sim, sim.entry, plan, job.seed, live=job.live,
                     attempts=job.attempts, operator=PersonAtTheTerminal(prompt))  # fmt: skip
    ran = run_spec(spec, job.out, announce)
    assert ran.folder is not None  # the person's acknowledgements come later, per stop
    return ran.folder


def resume_robot_rehearsal(
    r: Resumable,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
    prompt: Prompt = nobody,
) -> Path:
    """Continue an interrupted robot-in-the-loop rehearsal (``trialrunner resume``) on
    ``resumed_loop_spec``."""
    run_spec(resumed_loop_spec(r, live, prompt), r, announce)
    return r.store.dir


def resumed_loop_spec(
    r: Resumable, live: LiveOptions | None = None, prompt: Prompt = nobody
) -> SessionSpec:
    """The interrupted rehearsal ``r`` as a spec for ``run_spec(spec, r)``: the same
    simulated participant, the robot reconnected, the person at ``prompt`` clearing
    every stop, and the live outputs ``live`` asks for. A caller may replace its
    sources (``dataclasses.replace``) before running it, as for ``loop_spec``."""
    seed = int(r.store.manifest["sim_seed"])
    sim = sim_participant(seed, r.participant.number)
    return loop_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, live=live,
                     operator=PersonAtTheTerminal(prompt))  # fmt: skip


class PersonAtTheTerminal(Operator):
    """A real arm moves, so the person at the terminal (never the software) clears
    every stop (``session/person.py``); on resume, a stop the earlier run left latched
    is put to them before anything moves."""

    def __init__(self, prompt: Prompt) -> None:
        self.prompt = prompt
        self.session: Session | None = None
        self._acknowledge = person_acknowledges(prompt, self._journal)

    def _journal(self, *args: Any, **fields: Any) -> None:
        assert self.session is not None, "a stop is acknowledged inside a session"
        self.session.journal(*args, **fields)

    def acknowledge(self, stop: SafetyStop) -> str | None:
        return self._acknowledge(stop)

    def attach(self, session: Session) -> None:
        self.session = session

    def run(self, session: Session, state: SessionState | None) -> None:
        if state is not None and not earlier_stop_cleared(session, self.acknowledge):
            session.ended_early = True  # nothing moves: the stop was not cleared
            return
        session.run(state)
