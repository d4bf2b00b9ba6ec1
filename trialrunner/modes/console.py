"""``trialrunner run``: a live session at the operator console, and its resume.

This recipe checks the three files, chooses the world for the rig and builds the
console's ``SessionSpec`` around the operator (``console/operator.py``: the rig
check, the go, the keys, the live view), then ``run_spec`` runs it. Order matters
for the participant's safety and the data: consent is checked before any device
opens, the rig before the plan is shown, and nothing is written until the operator
confirms the plan; an interrupted session stays resumable.

On a simulated rig (``rig.simulated``) simulated participants ``SIM01`` … run
without a registry entry, on a ``RehearsalClock`` paced at real time (``--pace X``
for rehearsals and tests); the plan and the simulated participant derive from the
seed exactly as in ``dry-run`` (``modes/common.py``), so a rehearsal can be
compared with a dry run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console

from trialrunner.clock import WallClock
from trialrunner.console.amendments import apply_amendments
from trialrunner.console.framing import EXIT_INTERRUPTED, EXIT_OK, EXIT_REFUSED, refuse_consent
from trialrunner.console.operator import ConsoleOperator
from trialrunner.console.pacing import RehearsalClock
from trialrunner.console.preflight import consent_on_resume, consent_refusal
from trialrunner.console.printouts import resumed_text
from trialrunner.console.unfinished import one_console, start_or_offer_resume, unfinished_sessions
from trialrunner.engine.scene import NoScene
from trialrunner.errors import InputError
from trialrunner.inputs.loader import (
    LoadedProtocol,
    LoadedRig,
    check_against_rig,
    load_protocol,
    load_rig,
)
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, session_count
from trialrunner.inputs.rig import all_simulated, is_robot_in_the_loop
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import body_of, sim_number, taking_part
from trialrunner.session.assembly import run_spec
from trialrunner.session.resume import Resumable, open_for_resume
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.devices import SimContext
from trialrunner.sim.loop import loop_world
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world

__all__ = [
    "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_REFUSED", "Prepared", "RunRequest", "console_spec",
    "manifest_extra", "prepare", "resume_session", "run_session",
]  # fmt: skip


@dataclass(frozen=True, slots=True)
class RunRequest:
    protocol: Path
    rig: Path
    participant: str
    participants_dir: Path
    out: Path
    pace: float | None = None
    seed: int | None = None
    live: LiveOptions | None = None  # --foxglove / --lsl
    session: int = 1  # which of the participant's sessions (format /2)
    new_session: str | None = None  # --new-session REASON: despite an unfinished one


@dataclass
class Prepared:
    loaded: LoadedProtocol
    rig: LoadedRig
    participant: Participant
    plan: Plan
    sim: SimParticipant | None  # the simulated body, on a simulated rig
    sim_seed: int | None
    from_registry: bool = True  # False for SIM01 …: no person, no consent
    new_session: dict[str, Any] | None = None  # journaled: why a new one, despite which

    def operator(self, console: Console) -> ConsoleOperator:
        return ConsoleOperator(console, self.loaded, self.rig, self.participant, self.plan,
                               from_registry=self.from_registry,
                               new_session=self.new_session)  # fmt: skip


def prepare(req: RunRequest) -> Prepared:
    """Load and check the three files; raise ``InputError`` for the user's mistakes."""
    if req.pace is not None and req.pace <= 0:
        raise InputError("--pace must be positive")
    if req.new_session is not None and not req.new_session.strip():
        raise InputError("--new-session needs a reason (it is journaled in the new session)")
    loaded = load_protocol(req.protocol)
    sessions = session_count(loaded.protocol)
    if not 1 <= req.session <= sessions:
        raise InputError(f"--session {req.session}: {req.protocol} has {sessions} session(s)")
    rig = load_rig(req.rig)
    _check_rig(req, loaded, rig)
    who = taking_part(loaded, rig.rig, req.participant, req.participants_dir, req.seed,
                      req.session)  # fmt: skip
    return Prepared(loaded, rig, who.participant, who.plan, who.sim, who.sim_seed,
                    who.from_registry)  # fmt: skip


def _check_rig(req: RunRequest, loaded: LoadedProtocol, rig: LoadedRig) -> None:
    """The console runs a real rig, the simulated one, or a robot-in-the-loop rehearsal
    (a real robot with simulated sensors: simulated participants only, in real time)."""
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)
    simulated_person = sim_number(req.participant) is not None
    if is_robot_in_the_loop(rig.rig):
        if not simulated_person:  # nobody sits next to an arm whose sensors are not real
            raise InputError(
                f"--participant {req.participant}: {req.rig} is a robot-in-the-loop REHEARSAL "
                "rig (real robot, simulated sensors): it runs simulated participants "
                "(SIM01 …) only, never a registered participant"
            )
        if req.pace is not None:
            raise InputError(f"--pace: {req.rig} drives a real robot, which moves in real time")
    elif rig.rig.simulated and not all_simulated(rig.rig):
        raise InputError(
            f"{req.rig}: this rig mixes simulated and real devices; the console runs either "
            "a real rig or the fully simulated one (rehearse this one with "
            "`trialrunner emulate session`)"
        )
    if req.pace is not None and not rig.rig.simulated:
        raise InputError(f"--pace only applies to a simulated rig; {req.rig} is real hardware")
    if simulated_person and not rig.rig.simulated:
        raise InputError(
            f"--participant {req.participant}: simulated participants run only on a "
            f"simulated rig, and {req.rig} is real hardware"
        )


def manifest_extra(prepared: Prepared, req: RunRequest) -> dict[str, Any]:
    """What a console session adds to ``session.json``: what resume needs to continue it."""
    registry = str(req.participants_dir.resolve())  # resume re-checks consent there
    extra: dict[str, Any] = {"console": True, "participants_dir": registry}
    if prepared.plan.v2:  # resume re-derives the plan of this session, not the first
        extra["session_number"] = prepared.plan.session
    if prepared.sim_seed is not None:
        extra.update(sim_seed=prepared.sim_seed, sim_pace=req.pace or 1.0)
    if is_robot_in_the_loop(prepared.rig.rig):  # resumed by the console, as live
        extra.update(robot_in_the_loop=True)
    return extra


# ---- the session ---------------------------------------------------------------------------
def run_session(req: RunRequest, console: Console) -> int:
    p = prepare(req)
    if p.from_registry:
        refusal = consent_refusal(p.participant, p.loaded.protocol)
        if refusal is not None:
            refuse_consent(console, refusal)
            return EXIT_REFUSED
    folder = req.out / p.loaded.protocol.study.id / p.participant.id
    command = f"trialrunner run {req.protocol} --participant {req.participant} ..."

    def locked() -> int:  # one console per participant; an unfinished session is offered
        found = unfinished_sessions(folder, p.plan.session)
        if found and req.new_session is not None:
            p.new_session = {"reason": req.new_session,
                             "unfinished": [u.folder.name for u in found]}  # fmt: skip
        return start_or_offer_resume(
            console, found, req.new_session is not None, command,
            start=lambda: _live(p, console, req.out, req.pace, req.live, manifest_extra(p, req)),
            resume=lambda d: _resume(open_for_resume(d), console, req.pace, req.live),
        )  # fmt: skip

    return one_console(console, folder, p.participant.id, locked)


def resume_session(
    r: Resumable, console: Console, pace: float | None = None, live: LiveOptions | None = None
) -> int:
    """Continue an interrupted live session (``trialrunner resume``): consent is checked
    again against the registry the session started with, the rig is checked again,
    and the operator confirms before anything moves (then the resume is journaled)."""
    try:  # one console each
        return one_console(console, r.store.dir.parent, r.participant.id,
                           lambda: _resume(r, console, pace, live), panel=False)  # fmt: skip
    finally:
        r.store.close()  # idempotent: a session that ran has closed it already


def _resume(r: Resumable, console: Console, pace: float | None, live: LiveOptions | None) -> int:
    apply_amendments(r.state)  # changed answers decide what is done, as in the summary
    manifest, participant = r.store.manifest, r.participant
    sim = sim_seed = None
    from_registry = sim_number(participant.id) is None
    if from_registry:
        registry = manifest.get("participants_dir")
        refusal = consent_on_resume(participant, registry, r.loaded.protocol)
        if refusal is not None:
            refuse_consent(console, refusal, "The session was not continued; nothing moved.")
            return EXIT_REFUSED
    if r.rig.rig.simulated:
        sim_seed = int(manifest.get("sim_seed", 0))
        sim = body_of(participant, sim_seed)
        pace = pace or float(manifest.get("sim_pace", 1.0))
    p = Prepared(r.loaded, r.rig, r.participant, r.plan, sim, sim_seed, from_registry)
    console.print(
        f"Resuming {r.store.dir}: {sum(len(v) for v in r.state.attempts.values())} "
        f"attempt(s) already journaled. {resumed_text(r.plan, r.state)}."
    )
    anchor_ns = int(r.last_time_ns) + 1_000_000_000
    return _live(p, console, r, pace, live, {}, anchor_ns)


def _live(
    p: Prepared,
    console: Console,
    target: Path | Resumable,
    pace: float | None,
    live: LiveOptions | None,
    extra: dict[str, Any],
    anchor_ns: int = 0,
) -> int:
    """Open the rig, check it, confirm, then run the session in the live view (and the
    live outputs ``live`` asks for, once the operator has confirmed)."""
    operator = p.operator(console)
    spec = console_spec(p, operator, pace, anchor_ns, live, extra)
    return operator.session(lambda say: run_spec(spec, target, say))


def console_spec(
    p: Prepared,
    operator: ConsoleOperator,
    pace: float | None,
    anchor_ns: int,
    live: LiveOptions | None,
    extra: dict[str, Any],
) -> SessionSpec:
    """The console's session on one of three rigs: real hardware on the wall clock; the
    simulated rig's world on a rehearsal clock; a real robot with the world following
    it (robot in the loop, wall clock)."""
    common: dict[str, Any] = dict(
        operator=operator, dry_run=False, extra=extra, live=live, reconnect=True
    )
    who = (p.loaded, p.rig, p.participant, p.plan)
    answers, outcomes = operator.answers, operator.outcomes
    if p.sim is not None and is_robot_in_the_loop(p.rig.rig):
        assert p.sim_seed is not None
        wall = WallClock()  # a real robot moves in real time
        loop = loop_world(wall, p.loaded, p.rig, p.sim, p.sim_seed)
        scene = operator.scene_for(SimScene(loop.world, p.sim_seed))
        return SessionSpec(
            "console", *who, wall, scene, outcomes, answers, contexts=loop.contexts,
            on_open=lambda rt: loop.arm.attach(rt.robot), **common,
        )  # fmt: skip
    if p.sim is None:
        scene = operator.scene_for(NoScene())
        return SessionSpec("console", *who, WallClock(), scene, outcomes, answers, **common)
    assert p.sim_seed is not None
    rate = pace or 1.0
    clock = RehearsalClock(wall_anchor_ns=max(time.time_ns(), anchor_ns), pace=rate)
    world = sim_world(clock, p.loaded, p.rig.rig.workcell, p.sim, p.sim_seed)
    scene = operator.scene_for(SimScene(world, p.sim_seed))
    return SessionSpec(
        "console", *who, clock, scene, outcomes, answers, context=SimContext(clock, world),
        live_pace=rate, **common,
    )  # fmt: skip
