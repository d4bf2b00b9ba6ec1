"""``trialrunner run``, start to end: check, confirm, run every trial live, summarize.

Order matters for the participant's safety and the data: consent is checked before
any device opens; the rig is checked (rates, tare, baseline) before the plan is
shown; nothing is written until the operator confirms the plan; from then on every
attempt, note and deviation is journaled, and an interrupted session stays
resumable.

On a simulated rig (``rig.simulated``) simulated participants ``SIM01`` … run
without a registry entry, on a ``SimClock`` paced at real time (``--pace X`` for
rehearsals and tests); the plan and the simulated participant derive from the seed
exactly as in ``dry-run``, so a rehearsal can be compared with a dry run.
"""

from __future__ import annotations

import dataclasses
import re
import secrets
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.panel import Panel
from rich.text import Text

from trialrunner.clock import Clock, WallClock
from trialrunner.console.amendments import apply_amendments
from trialrunner.console.app import Labels, LiveUI
from trialrunner.console.flow import ConsoleOutcomes, ConsoleScene, OperatorFlow
from trialrunner.console.keys import KeyReader
from trialrunner.console.pacing import RehearsalClock
from trialrunner.console.preflight import check_rig, consent_refusal
from trialrunner.console.printouts import (
    confirm_start,
    print_attempts,
    print_plan,
    print_report,
    print_summary,
    resumed_text,
)
from trialrunner.console.prompts import Bridge
from trialrunner.console.session import operator_hooks
from trialrunner.console.status import SessionStatus
from trialrunner.console.steps import ConsoleAnswers
from trialrunner.devices.base import DeviceError
from trialrunner.engine.scene import NoScene
from trialrunner.errors import InputError, SessionError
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
from trialrunner.live.outputs import LiveOptions, open_live
from trialrunner.modes.robot_rehearsal import LoopWorld, is_robot_in_the_loop, loop_world
from trialrunner.recording.base import RecordTap
from trialrunner.recording.journal import SessionState
from trialrunner.recording.store import SessionStore
from trialrunner.session.assembly import Runtime, build_runtime, create_store, file_metadata
from trialrunner.session.conductor import conduct
from trialrunner.session.reconnect import reconnect_between_attempts
from trialrunner.session.session import Session
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import derive_seed, sim_participant

EXIT_OK, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 130
HALT_DETAIL = "the operator pressed the halt key"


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


@dataclass
class Prepared:
    loaded: LoadedProtocol
    rig: LoadedRig
    participant: Participant
    plan: Plan
    sim: SimParticipant | None  # the simulated body, on a simulated rig
    sim_seed: int | None
    from_registry: bool = True  # False for SIM01 …: no person, no consent


def prepare(req: RunRequest) -> Prepared:
    """Load and check the three files; raise ``InputError`` for the user's mistakes."""
    if req.pace is not None and req.pace <= 0:
        raise InputError("--pace must be positive")
    loaded = load_protocol(req.protocol)
    sessions = session_count(loaded.protocol)
    if not 1 <= req.session <= sessions:
        raise InputError(f"--session {req.session}: {req.protocol} has {sessions} session(s)")
    rig = load_rig(req.rig)
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)
    in_the_loop = is_robot_in_the_loop(rig.rig)
    if in_the_loop:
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
        sim = sim_participant(seed, number)
        participant = sim.entry
        plan_seed = derive_seed(seed, "plan", number)
        plan = plan_session(
            loaded.protocol, participant.id, participant.number, plan_seed, req.session
        )
        return Prepared(loaded, rig, participant, plan, sim, seed, from_registry=False)
    participant = _from_registry(req)
    seed = secrets.randbelow(2**31) if req.seed is None else req.seed
    plan = plan_session(loaded.protocol, participant.id, participant.number, seed, req.session)
    if rig.rig.simulated:
        return Prepared(loaded, rig, participant, plan, _sim_body(participant, seed, True), seed)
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


def _sim_body(participant: Participant, seed: int, from_registry: bool) -> SimParticipant:
    """The simulated body: SIMnn as in dry-run; a registry participant gets a body with
    their own measurements (a rehearsal on the simulated rig)."""
    sim = sim_participant(seed, participant.number)
    return dataclasses.replace(sim, entry=participant) if from_registry else sim


# ---- the session ---------------------------------------------------------------------------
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


def run_session(req: RunRequest, console: Console) -> int:
    prepared = prepare(req)
    if prepared.from_registry:
        refusal = consent_refusal(prepared.participant, prepared.loaded.protocol)
        if refusal is not None:
            _refuse_consent(console, refusal)
            return EXIT_REFUSED
    extra = manifest_extra(prepared, req)

    def new_store() -> SessionStore:
        p = prepared
        return create_store(
            req.out, p.loaded, p.rig, p.participant, p.plan, dry_run=False, extra=extra
        )

    return _live(prepared, console, new_store, None, req.pace, options=req.live)


def resume_session(
    r: Any, console: Console, pace: float | None = None, live: LiveOptions | None = None
) -> int:
    """Continue an interrupted live session (``trialrunner resume``): consent is checked
    again against the registry the session started with, the rig is checked again,
    and the operator confirms before anything moves."""
    try:
        return _resume(r, console, pace, live)
    finally:
        r.store.close()  # idempotent: a session that ran has closed it already


def _resume(r: Any, console: Console, pace: float | None, live: LiveOptions | None) -> int:
    apply_amendments(r.state)  # changed answers decide what is done, as in the summary
    manifest = r.store.manifest
    participant: Participant = r.participant
    sim = sim_seed = None
    from_registry = not re.fullmatch(SIM_ID_PATTERN, participant.id)
    if from_registry:
        refusal = _consent_on_resume(participant, manifest.get("participants_dir"), r.loaded)
        if refusal is not None:
            _refuse_consent(console, refusal, "The session was not continued; nothing moved.")
            return EXIT_REFUSED
    if r.rig.rig.simulated:
        sim_seed = int(manifest.get("sim_seed", 0))
        sim = _sim_body(participant, sim_seed, from_registry)
        pace = pace or float(manifest.get("sim_pace", 1.0))
    prepared = Prepared(r.loaded, r.rig, r.participant, r.plan, sim, sim_seed, from_registry)
    console.print(
        f"Resuming {r.store.dir}: {sum(len(v) for v in r.state.attempts.values())} "
        f"attempt(s) already journaled. {resumed_text(r.plan, r.state)}."
    )
    return _live(
        prepared,
        console,
        r.commit,  # journals the resume only once the operator has confirmed
        r.state,
        pace,
        anchor_ns=int(r.last_time_ns) + 1_000_000_000,
        options=live,
    )


def _consent_on_resume(participant: Participant, registry: str | None, loaded: Any) -> str | None:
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


def _refuse_consent(
    console: Console, refusal: str, outcome: str = "Nothing was opened or written."
) -> None:
    console.print(
        Panel(Text(refusal, style="bold"), title="SESSION REFUSED: CONSENT", border_style="bold")
    )
    console.print(outcome)


def _live(
    p: Prepared,
    console: Console,
    open_store: Callable[[], SessionStore],
    state: SessionState | None,
    pace: float | None,
    anchor_ns: int = 0,
    options: LiveOptions | None = None,
) -> int:
    """Open the rig, check it, confirm, then run the session in the live view (and the
    live outputs ``options`` asks for, once the operator has confirmed)."""
    live = LiveRun(p, console, SessionStatus(len(p.plan.trials)))
    clock, scene, context = live.world(pace, anchor_ns)
    _print_header(console, p, live.simulated)
    with live.keys:
        try:
            contexts = None if live.loop is None else live.loop.contexts
            rt = build_runtime(
                p.loaded, p.rig, clock, scene, live.outcomes, context, contexts=contexts
            )
            if live.loop is not None:
                live.loop.arm.attach(rt.robot)
        except (DeviceError, OSError) as exc:
            console.print(
                Text(
                    f"RIG NOT READY: a device could not be opened: {exc}\nNothing was written.",
                    style="bold",
                )
            )
            return EXIT_REFUSED
        with rt:
            live.arm_keys(rt)
            if not live.preflight(rt, state):
                return live.code
            source = f"{p.loaded.protocol.study.id}.{p.participant.id}"
            rate = (pace or 1.0) if live.simulated else None
            say = partial(console.print, markup=False, highlight=False)
            with open_live(options, rt, source, rate, say) as outputs:
                return live.run(rt, open_store(), state, outputs.taps)


class LiveRun:
    """The pieces of one console run, wired together once the runtime exists."""

    def __init__(self, p: Prepared, console: Console, status: SessionStatus) -> None:
        self.p = p
        self.console = console
        self.status = status
        self.bridge = Bridge()
        self.outcomes = ConsoleOutcomes()
        self.keys = KeyReader(on_halt=lambda: None)  # nothing to halt until the rig is open
        self.simulated = bool(p.rig.rig.simulated)
        self.scene: ConsoleScene | None = None
        self.loop: LoopWorld | None = None  # a robot-in-the-loop rehearsal's world
        self.code = EXIT_OK

    def world(self, pace: float | None, anchor_ns: int) -> tuple[Clock, ConsoleScene, object]:
        """The clock and scene: the simulated world on a rehearsal clock, or the wall
        (a robot-in-the-loop rehearsal: the world follows the real robot, ``loop``)."""
        p = self.p
        if p.sim is not None and is_robot_in_the_loop(p.rig.rig):
            assert p.sim_seed is not None
            wall = WallClock()  # a real robot moves in real time
            self.loop = loop_world(wall, p.loaded, p.rig, p.sim, p.sim_seed)
            self.scene = ConsoleScene(SimScene(self.loop.world, p.sim_seed), self.status)
            return wall, self.scene, wall
        if p.sim is None:
            self.scene = ConsoleScene(NoScene(), self.status)
            return WallClock(), self.scene, None
        assert p.sim_seed is not None
        clock = RehearsalClock(wall_anchor_ns=max(time.time_ns(), anchor_ns), pace=pace or 1.0)
        world = sim_world(clock, p.loaded, p.rig.rig.workcell, p.sim, p.sim_seed)
        self.scene = ConsoleScene(SimScene(world, p.sim_seed), self.status)
        return clock, self.scene, SimContext(clock, world)

    def arm_keys(self, rt: Runtime) -> None:
        engine, status = rt.engine, self.status

        def halt() -> None:  # space and Esc, from the key thread: halt first, count after
            engine.abort(HALT_DETAIL)
            status.count_halt()

        self.keys.on_halt = halt
        self.keys.on_hold = rt.monitor.halt

    def preflight(self, rt: Runtime, state: SessionState | None) -> bool:
        """Rig check, plan, the operator's go; False (and ``code``) if not starting."""
        self.console.print("Rig check (about 1 s) ...")
        report = check_rig(rt, self.p.loaded.protocol.safety.force_limit_n)
        print_report(self.console, report)
        if not report.ok:
            self.console.print(
                Text(
                    "RIG CHECK FAILED: the session will not start. Nothing was written.",
                    style="bold",
                )
            )
            self.code = EXIT_REFUSED
            return False
        print_plan(self.console, self.p.plan, state)
        if not confirm_start(self.console, self.keys):
            self.console.print("Not started. Nothing was written.")
            return False
        return True

    def run(
        self,
        rt: Runtime,
        store: SessionStore,
        state: SessionState | None,
        taps: Sequence[RecordTap] = (),
    ) -> int:
        p = self.p
        assert self.scene is not None
        try:
            flow = OperatorFlow(
                self.bridge,
                self.status,
                rt.engine,
                p.loaded.protocol,
                p.participant,
                simulated=self.simulated,
                workcell=p.rig.rig.workcell,
            )
            meta = file_metadata(p.loaded, p.rig, p.participant, p.plan.seed, dry_run=False)
            hooks = operator_hooks(flow)
            # after the operator's go: a robot lost in the last attempt reconnects here
            hooks.before_attempt.append(reconnect_between_attempts(
                rt.robot, lambda text: session.journal("note", kind="robot_reconnect", text=text),
                rt.monitor, rt.clock, rt.watchdogs,
            ))  # fmt: skip
            session = rt.session(
                store,
                p.plan,
                p.participant,
                meta,
                hooks=hooks,
                acknowledge=flow.acknowledge,
                taps=[flow.tap, *taps],
            )
            flow.attach(session)
            conduct(session, p.loaded.protocol, ConsoleAnswers(self.bridge), meta)  # format /2
            self.scene.flow = flow
            self.outcomes.flow = flow
            if state is None:
                session.journal(
                    "session_start",
                    participant=p.participant.id,
                    seed=p.plan.seed,
                    dry_run=False,
                    console=True,
                    **({"session": p.plan.session} if p.plan.v2 else {}),
                )
            labels = Labels(
                p.loaded.protocol.study.id,
                p.participant.id,
                store.dir.name,
                self.simulated,
                resumed="" if state is None else resumed_text(p.plan, state),
            )
            ui = LiveUI(
                self.console, self.keys, self.bridge, self.status, rt.engine, flow.tap, labels
            )
            error = ui.run(lambda: session.run(state))
        finally:
            rt.robot.halt()
            store.close()
        try:
            return _finish(self.console, store.dir, session, error, self.status.interrupted)
        except OSError:  # the terminal is gone (SSH dropped): the files are complete anyway
            return EXIT_INTERRUPTED


def _finish(
    console: Console,
    folder: Path,
    session: Session,
    error: BaseException | None,
    interrupted: bool,
) -> int:
    console.print()
    if error is not None:
        console.print(
            Panel(
                Text(
                    # a SessionError says what happened and what to do; anything else is a bug
                    str(error)
                    if isinstance(error, SessionError)
                    else f"The session stopped on an internal error: {error!r}\nThe robot "
                    "was halted. The journal is resumable.",
                    style="bold",
                ),
                title="SESSION ERROR",
                border_style="bold",
            )
        )
    print_attempts(console, session)
    print_summary(console, folder)
    console.print(f"Files: {folder}/ (journal.jsonl, session.json, one .mcap per attempt)")
    if session.ended_early or error is not None:
        console.print(
            Text(
                f"The session is not finished. Continue it with:  trialrunner resume {folder}",
                style="bold",
            )
        )
    if error is not None:
        return EXIT_REFUSED
    return EXIT_INTERRUPTED if interrupted else EXIT_OK


# ---- printing (before and after the live view) ----------------------------------------------
def _print_header(console: Console, p: Prepared, simulated: bool) -> None:
    study = p.loaded.protocol.study
    who = p.participant
    console.print(Text.assemble(("trialrunner run", "bold"), f" · {study.id} v{study.version}"))
    console.print(
        f"Participant {who.id} (#{who.number}) · arm {who.arm_length_cm:g} cm · "
        f"fist height {who.fist_height_cm:g} cm · rig {p.rig.rig.id}"
        + (" [SIMULATED]" if simulated else "")
    )
    if is_robot_in_the_loop(p.rig.rig):
        console.print(
            Text(
                "REHEARSAL: robot in the loop. The real robot moves; the participant and "
                "sensors are simulated. Keep a hand on the emergency stop.",
                style="bold",
            )
        )
    if not p.from_registry:
        console.print("Simulated participant: no consent needed (no person takes part).")
    else:
        console.print(
            f"Consent: given on form version {who.consent.form_version} (required "
            f"{study.consent_form_version}): OK"
        )
