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

No software acknowledges a stop here: the person at the terminal does (``prompt``,
``session.person.PersonAtTheTerminal``; with no terminal the session pauses,
resumably, at the first stop). The world is ``modes.worlds.robot_in_the_loop``.

The session is a dry run in the record (``dry_run: true``, ``rehearsal`` in the
manifest), the participant is always simulated (``SIMnn``) and outcomes are the
simulator's ground truth: a registered participant is refused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.rig_kinds import require_robot_in_the_loop
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes import worlds
from trialrunner.modes.common import resumed_sim, run_to_folder, simulated
from trialrunner.session.answers import SimulatedAnswers
from trialrunner.session.person import PersonAtTheTerminal, Prompt, nobody
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.participants import SimParticipant

__all__ = [
    "LoopJob", "loop_spec", "resume_robot_rehearsal", "resumed_loop_spec", "run_robot_rehearsal",
]  # fmt: skip

REHEARSAL = "robot-in-the-loop: real robot, simulated participant and sensors, wall clock"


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
    extra = {"sim_seed": seed, "rehearsal": REHEARSAL, "robot_in_the_loop": True,
             "rehearsal_trials": len(plan.trials)}  # fmt: skip
    more.setdefault("operator", PersonAtTheTerminal(nobody))  # never the software
    return worlds.robot_in_the_loop(loaded, rig, sim, seed).spec(
        "robot_rehearsal", loaded, rig, participant, plan, GroundTruthOutcomes(),
        SimulatedAnswers(seed, participant.id), extra=extra, reconnect=True, **more,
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
    return run_to_folder(spec, job.out, announce)  # the person acknowledges later, per stop


def resume_robot_rehearsal(
    r: Resumable,
    live: LiveOptions | None = None,
    announce: Callable[[str], None] | None = None,
    prompt: Prompt = nobody,
) -> Path:
    """Continue an interrupted robot-in-the-loop rehearsal (``trialrunner resume``) on
    ``resumed_loop_spec``."""
    return run_to_folder(resumed_loop_spec(r, live, prompt), r, announce)


def resumed_loop_spec(
    r: Resumable, live: LiveOptions | None = None, prompt: Prompt = nobody
) -> SessionSpec:
    """The interrupted rehearsal ``r`` as a spec for ``run_spec(spec, r)``: the same
    simulated participant, the robot reconnected, the person at ``prompt`` clearing
    every stop, and the live outputs ``live`` asks for. A caller may replace its
    sources (``dataclasses.replace``) before running it, as for ``loop_spec``."""
    sim, seed = resumed_sim(r)
    return loop_spec(r.loaded, r.rig, sim, r.participant, r.plan, seed, live=live,
                     operator=PersonAtTheTerminal(prompt))  # fmt: skip
