"""``trialrunner run``, start to end: check, confirm, run every trial live, summarize.

Order matters for the participant's safety and the data: consent is checked before
any device opens; the rig is checked (rates, tare, baseline) before the plan is
shown; nothing is written until the operator confirms the plan; from then on every
attempt, note and deviation is journaled, and an interrupted session stays
resumable. The screens, keys and prompts are ``trialrunner.console`` (UI only);
this module chooses the world and hands the session to the assembly.

On a simulated rig (``rig.simulated``) simulated participants ``SIM01`` … run
without a registry entry, on a ``SimClock`` paced at real time (``--pace X`` for
rehearsals and tests); the plan and the simulated participant derive from the seed
exactly as in ``dry-run`` (``modes/common.py``), so a rehearsal can be compared
with a dry run.
"""

from __future__ import annotations

import re
import secrets
import time
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.panel import Panel
from rich.text import Text

from trialrunner.clock import WallClock
from trialrunner.console.amendments import apply_amendments
from trialrunner.console.app import Labels, LiveUI
from trialrunner.console.flow import ConsoleOutcomes, ConsoleScene, OperatorFlow
from trialrunner.console.framing import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_REFUSED,
    finish,
    print_header,
    refuse_consent,
)
from trialrunner.console.keys import KeyReader
from trialrunner.console.pacing import RehearsalClock
from trialrunner.console.preflight import check_rig, consent_refusal
from trialrunner.console.printouts import confirm_start, print_plan, print_report, resumed_text
from trialrunner.console.prompts import Bridge
from trialrunner.console.session import operator_hooks
from trialrunner.console.status import SessionStatus
from trialrunner.console.steps import ConsoleAnswers
from trialrunner.console.unfinished import (
    ConsoleBusyError,
    ParticipantLock,
    offer_resume,
    unfinished_sessions,
)
from trialrunner.devices.base import DeviceError
from trialrunner.engine import Scene
from trialrunner.engine.scene import NoScene
from trialrunner.errors import InputError
from trialrunner.inputs.loader import (
    LoadedProtocol,
    LoadedRig,
    check_against_rig,
    load_protocol,
    load_registry,
    load_rig,
)
from trialrunner.inputs.participant import SIM_ID_PATTERN, Participant
from trialrunner.inputs.protocol.plan import Plan, plan_session, session_count
from trialrunner.inputs.rig import Rig
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import body_of, simulated
from trialrunner.modes.robot_rehearsal import is_robot_in_the_loop
from trialrunner.recording.base import RecordTap
from trialrunner.recording.journal import SessionState
from trialrunner.session.assembly import Runtime, run_spec
from trialrunner.session.conductor import Conductor
from trialrunner.session.person import earlier_stop_cleared, hardware_stop_first
from trialrunner.session.resume import Resumable, open_for_resume
from trialrunner.session.session import Acknowledge, Session, SessionHooks
from trialrunner.session.spec import Operator, SessionSpec
from trialrunner.sim.devices import SimContext
from trialrunner.sim.loop import loop_world
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.types import SafetyStop, StopReason

__all__ = [
    "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_REFUSED", "Prepared", "RunRequest", "manifest_extra",
    "prepare", "resume_session", "run_session",
]  # fmt: skip
HALT_DETAIL = "the operator pressed the halt key"
OPERATOR = "operator"  # who acknowledges at the console (the journal's ``by``)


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
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)
    if is_robot_in_the_loop(rig.rig):
        _require_rehearsal(req)
    elif rig.rig.simulated and not _all_sim(rig.rig):
        raise InputError(
            f"{req.rig}: this rig mixes simulated and real devices; the console runs either "
            "a real rig or the fully simulated one (rehearse this one with "
            "`trialrunner emulate session`)"
        )
    if req.pace is not None and not rig.rig.simulated:
        raise InputError(f"--pace only applies to a simulated rig; {req.rig} is real hardware")
    number = _sim_number(req.participant)
    if number is not None:
        if not rig.rig.simulated:
            raise InputError(
                f"--participant {req.participant}: simulated participants run only on a "
                f"simulated rig, and {req.rig} is real hardware"
            )
        seed = 0 if req.seed is None else req.seed
        sim, plan = simulated(loaded, seed, number, req.session)
        return Prepared(loaded, rig, sim.entry, plan, sim, seed, from_registry=False)
    participant = _from_registry(req)
    seed = secrets.randbelow(2**31) if req.seed is None else req.seed
    plan = plan_session(loaded.protocol, participant.id, participant.number, seed, req.session,
                        measurements=participant.values())  # fmt: skip
    if rig.rig.simulated:
        return Prepared(loaded, rig, participant, plan, body_of(participant, seed), seed)
    return Prepared(loaded, rig, participant, plan, None, None)


def _require_rehearsal(req: RunRequest) -> None:
    """A real robot with simulated sensors rehearses with a simulated participant only,
    in real time: nobody sits next to an arm whose sensors are not real."""
    if _sim_number(req.participant) is None:
        raise InputError(
            f"--participant {req.participant}: {req.rig} is a robot-in-the-loop REHEARSAL rig "
            "(real robot, simulated sensors): it runs simulated participants (SIM01 …) only, "
            "never a registered participant"
        )
    if req.pace is not None:
        raise InputError(f"--pace: {req.rig} drives a real robot, which moves in real time")


def _all_sim(rig: Rig) -> bool:
    return all(spec.driver == "sim" for spec in (rig.robot, rig.capacitive, rig.force_torque))


def _sim_number(pid: str) -> int | None:
    return int(pid[3:]) if re.fullmatch(SIM_ID_PATTERN, pid) else None


def _from_registry(req: RunRequest) -> Participant:
    registry = load_registry(req.participants_dir)
    if req.participant not in registry:
        known = ", ".join(sorted(registry)) or "none"
        raise InputError(
            f"--participant {req.participant}: not in the registry {req.participants_dir} "
            f"(registered: {known})"
        )
    participant: Participant = registry[req.participant]
    return participant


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
    prepared = prepare(req)
    if prepared.from_registry:
        refusal = consent_refusal(prepared.participant, prepared.loaded.protocol)
        if refusal is not None:
            refuse_consent(console, refusal)
            return EXIT_REFUSED
    folder = req.out / prepared.loaded.protocol.study.id / prepared.participant.id
    try:
        with ParticipantLock(folder, prepared.participant.id):  # one console per participant
            found = unfinished_sessions(folder, prepared.plan.session)
            if found and req.new_session is None:
                command = f"trialrunner run {req.protocol} --participant {req.participant} ..."
                keys = KeyReader(on_halt=lambda: None)
                return offer_resume(console, keys, found, command, lambda d: _resume(
                    open_for_resume(d), console, req.pace, req.live))  # fmt: skip
            if found:
                prepared.new_session = {"reason": req.new_session,
                                        "unfinished": [u.folder.name for u in found]}  # fmt: skip
            extra = manifest_extra(prepared, req)
            return _live(prepared, console, req.out, req.pace, req.live, extra)
    except ConsoleBusyError as exc:
        console.print(Panel(Text(str(exc), style="bold"), title="SESSION REFUSED"))
        return EXIT_REFUSED


def resume_session(
    r: Resumable, console: Console, pace: float | None = None, live: LiveOptions | None = None
) -> int:
    """Continue an interrupted live session (``trialrunner resume``): consent is checked
    again against the registry the session started with, the rig is checked again,
    and the operator confirms before anything moves (then the resume is journaled)."""
    try:
        with ParticipantLock(r.store.dir.parent, r.participant.id):  # one console each
            return _resume(r, console, pace, live)
    except ConsoleBusyError as exc:
        console.print(Text(str(exc), style="bold"))
        return EXIT_REFUSED
    finally:
        r.store.close()  # idempotent: a session that ran has closed it already


def _resume(r: Resumable, console: Console, pace: float | None, live: LiveOptions | None) -> int:
    apply_amendments(r.state)  # changed answers decide what is done, as in the summary
    manifest = r.store.manifest
    participant = r.participant
    sim = sim_seed = None
    from_registry = not re.fullmatch(SIM_ID_PATTERN, participant.id)
    if from_registry:
        refusal = _consent_on_resume(participant, manifest.get("participants_dir"), r.loaded)
        if refusal is not None:
            refuse_consent(console, refusal, "The session was not continued; nothing moved.")
            return EXIT_REFUSED
    if r.rig.rig.simulated:
        sim_seed = int(manifest.get("sim_seed", 0))
        sim = body_of(participant, sim_seed)
        pace = pace or float(manifest.get("sim_pace", 1.0))
    prepared = Prepared(r.loaded, r.rig, r.participant, r.plan, sim, sim_seed, from_registry)
    console.print(
        f"Resuming {r.store.dir}: {sum(len(v) for v in r.state.attempts.values())} "
        f"attempt(s) already journaled. {resumed_text(r.plan, r.state)}."
    )
    anchor_ns = int(r.last_time_ns) + 1_000_000_000
    return _live(prepared, console, r, pace, live, {}, anchor_ns)


def _consent_on_resume(
    participant: Participant, registry: str | None, loaded: LoadedProtocol
) -> str | None:
    """Consent as the registry says *now* (it may have been withdrawn since)."""
    if registry is None or not Path(registry).is_dir():
        return consent_refusal(participant, loaded.protocol)
    current = load_registry(Path(registry)).get(participant.id)
    if current is None:
        return f"Participant {participant.id} is no longer in the registry {registry}."
    if current.number != participant.number:
        return (
            f"The registry entry of {participant.id} now has enrollment number "
            f"{current.number}, the session was planned for {participant.number}."
        )
    return consent_refusal(current, loaded.protocol)


def _live(
    p: Prepared,
    console: Console,
    target: Path | Resumable,
    pace: float | None,
    options: LiveOptions | None,
    extra: dict[str, Any],
    anchor_ns: int = 0,
) -> int:
    """Open the rig, check it, confirm, then run the session in the live view (and the
    live outputs ``options`` asks for, once the operator has confirmed)."""
    operator = ConsoleOperator(p, console)
    spec = console_spec(p, operator, pace, anchor_ns, options, extra)
    in_the_loop = is_robot_in_the_loop(p.rig.rig)
    print_header(console, p.loaded.protocol.study, p.participant, p.rig,
                 simulated=operator.simulated, in_the_loop=in_the_loop,
                 from_registry=p.from_registry)  # fmt: skip
    say = partial(console.print, markup=False, highlight=False)
    with operator.keys:
        try:
            ran = run_spec(spec, target, say)
        except (DeviceError, OSError) as exc:
            if operator.rig_open:
                raise
            console.print(Text(f"RIG NOT READY: a device could not be opened: {exc}\n"
                               "Nothing was written.", style="bold"))  # fmt: skip
            return EXIT_REFUSED
    if ran.folder is None or ran.session is None:
        return operator.code
    try:
        return finish(console, ran.folder, ran.session, operator.error, operator.interrupted)
    except OSError:  # the terminal is gone (SSH dropped): the files are complete anyway
        return EXIT_INTERRUPTED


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
    answers = ConsoleAnswers(operator.bridge, operator.confirm_end)
    outcomes = operator.outcomes
    if p.sim is not None and is_robot_in_the_loop(p.rig.rig):
        assert p.sim_seed is not None
        wall = WallClock()  # a real robot moves in real time
        loop = loop_world(wall, p.loaded, p.rig, p.sim, p.sim_seed)
        scene = operator.scene_for(SimScene(loop.world, p.sim_seed))
        return SessionSpec(
            "console", p.loaded, p.rig, p.participant, p.plan, wall, scene, outcomes, answers,
            contexts=loop.contexts, on_open=lambda rt: loop.arm.attach(rt.robot), **common,
        )  # fmt: skip
    if p.sim is None:
        scene = operator.scene_for(NoScene())
        return SessionSpec("console", p.loaded, p.rig, p.participant, p.plan, WallClock(),
                           scene, outcomes, answers, **common)  # fmt: skip
    assert p.sim_seed is not None
    rate = pace or 1.0
    clock = RehearsalClock(wall_anchor_ns=max(time.time_ns(), anchor_ns), pace=rate)
    world = sim_world(clock, p.loaded, p.rig.rig.workcell, p.sim, p.sim_seed)
    scene = operator.scene_for(SimScene(world, p.sim_seed))
    return SessionSpec(
        "console", p.loaded, p.rig, p.participant, p.plan, clock, scene, outcomes, answers,
        context=SimContext(clock, world), live_pace=rate, **common,
    )  # fmt: skip


class ConsoleOperator(Operator):
    """The operator at the console: the rig check and the go, the halt keys, the
    outcome question and every acknowledgement, the live view around the run."""

    def __init__(self, p: Prepared, console: Console) -> None:
        self.p = p
        self.console = console
        self.status = SessionStatus(len(p.plan.trials))
        self.bridge = Bridge()
        self.outcomes = ConsoleOutcomes()
        self.keys = KeyReader(on_halt=lambda: None)  # nothing to halt until the rig is open
        self.simulated = bool(p.rig.rig.simulated)
        self.scene: ConsoleScene | None = None
        self.flow: OperatorFlow | None = None
        self.rig_open = False
        self.code = EXIT_OK
        self.error: BaseException | None = None
        # a real arm: halt_failed takes the typed hardware-stop confirmation (session/person.py)
        self.real_robot = p.rig.rig.robot.driver != "sim"
        self._acknowledge: Acknowledge | None = None

    @property
    def interrupted(self) -> bool:
        return self.status.interrupted

    def scene_for(self, inner: Scene) -> ConsoleScene:
        self.scene = ConsoleScene(inner, self.status)
        return self.scene

    def opened(self, rt: Runtime) -> None:
        self.rig_open = True
        engine, status = rt.engine, self.status

        def halt() -> None:  # space and Esc, from the key thread: halt first, count after
            engine.abort(HALT_DETAIL)
            status.count_halt()

        self.keys.on_halt = halt
        self.keys.on_hold = rt.monitor.halt
        p = self.p
        self.flow = OperatorFlow(self.bridge, self.status, rt.engine, p.loaded.protocol,
                                 p.participant, simulated=self.simulated,
                                 workcell=p.rig.rig.workcell)  # fmt: skip

    def ready(self, rt: Runtime, state: SessionState | None) -> bool:
        """Rig check, plan, the operator's go; False (and ``code``) if not starting."""
        self.console.print("Rig check (about 1 s) ...")
        report = check_rig(rt, self.p.loaded.protocol.safety.force_limit_n)
        print_report(self.console, report)
        if not report.ok:
            self.console.print(Text("RIG CHECK FAILED: the session will not start. Nothing "
                                    "was written.", style="bold"))  # fmt: skip
            self.code = EXIT_REFUSED
            return False
        print_plan(self.console, self.p.plan, state)
        if not confirm_start(self.console, self.keys):
            self.console.print("Not started. Nothing was written.")
            return False
        return True

    def _flow(self) -> OperatorFlow:
        assert self.flow is not None, "the flow exists once the rig is open"
        return self.flow

    def acknowledge(self, stop: SafetyStop) -> str | None:
        assert self._acknowledge is not None, "a stop is acknowledged inside a session"
        by = self._acknowledge(stop)
        if by is not None and stop.reason is StopReason.HALT_FAILED:
            self.status.message = "hardware stop confirmed: checking the robot's link and state"
        return by

    def hooks(self) -> SessionHooks:
        return operator_hooks(self._flow())

    def taps(self) -> Sequence[RecordTap]:
        return [self._flow().tap]

    def attach(self, session: Session) -> None:
        flow = self._flow()
        flow.attach(session)
        self._acknowledge = flow.acknowledge
        if self.real_robot:
            self._acknowledge = hardware_stop_first(
                flow.typed_answer, session.journal, flow.acknowledge, by=OPERATOR
            )
        assert self.scene is not None
        self.scene.flow = flow
        self.outcomes.flow = flow

    def conducted(self, conductor: Conductor | None) -> None:
        self._flow().measures = conductor  # format /2: the last rating can be changed

    def confirm_end(self) -> bool:
        """Ending the session from a step: confirmed, with the reason (journaled)."""
        return self._flow().confirm_end()

    def run(self, session: Session, state: SessionState | None) -> None:
        p, flow = self.p, self._flow()
        if state is None and p.new_session is not None:  # despite an unfinished session
            session.journal("deviation", kind="new_session", **p.new_session)
        elif state is not None:
            flow.resumed(state)
        labels = Labels(p.loaded.protocol.study.id, p.participant.id, session.store.dir.name,
                        self.simulated,
                        resumed="" if state is None else resumed_text(p.plan, state))  # fmt: skip
        ui = LiveUI(self.console, self.keys, self.bridge, self.status, session.engine, flow.tap,
                    labels)  # fmt: skip
        self.error = ui.run(lambda: self._run(session, state))

    def _run(self, session: Session, state: SessionState | None) -> None:
        """A real arm's session resumed: the stop its earlier run ended on is put to
        the operator (after halt_failed, the typed confirmation) before anything moves."""
        cleared = state is None or not self.real_robot
        if not cleared and not earlier_stop_cleared(session, self.acknowledge):
            session.end_early()  # nothing moved: the stop was not cleared
            return
        session.run(state)
