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

import secrets
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.panel import Panel
from rich.table import Table
from rich.text import Text

from trialrunner.console.app import Labels, LiveUI
from trialrunner.console.flow import ConsoleOutcomes, ConsoleScene, OperatorFlow, SessionStatus
from trialrunner.console.keys import KeyReader, Kind
from trialrunner.console.preflight import RigReport, check_rig, consent_refusal
from trialrunner.console.prompts import Bridge
from trialrunner.console.session import LiveTap, OperatorSession, TapStore
from trialrunner.errors import InputError
from trialrunner.participant import Participant
from trialrunner.protocol.plan import Plan, plan_session

EXIT_OK, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 130


@dataclass(frozen=True, slots=True)
class RunRequest:
    protocol: Path
    rig: Path
    participant: str
    participants_dir: Path
    out: Path
    pace: float | None = None
    seed: int | None = None


@dataclass
class Prepared:
    loaded: Any  # LoadedProtocol
    rig: Any  # LoadedRig
    participant: Participant
    plan: Plan
    sim: Any | None  # SimParticipant on a simulated rig
    sim_seed: int | None
    from_registry: bool = True  # False for SIM01 …: no person, no consent


def prepare(req: RunRequest) -> Prepared:
    """Load and check the three files; raise ``InputError`` for the user's mistakes."""
    from trialrunner.protocol.loader import check_against_rig, load_protocol, load_rig

    if req.pace is not None and req.pace <= 0:
        raise InputError("--pace must be positive")
    loaded = load_protocol(req.protocol)
    rig = load_rig(req.rig)
    problems = check_against_rig(loaded, rig)
    if problems:
        raise InputError(problems)
    if req.pace is not None and not rig.rig.simulated:
        raise InputError(f"--pace only applies to a simulated rig; {req.rig} is real hardware")
    number = _sim_number(req.participant)
    if number is not None:
        if not rig.rig.simulated:
            raise InputError(
                f"--participant {req.participant}: simulated participants run only on a "
                f"simulated rig, and {req.rig} is real hardware"
            )
        from trialrunner.dryrun import derive_seed, sim_participant

        seed = 0 if req.seed is None else req.seed
        sim = sim_participant(seed, number)
        participant = sim.entry
        plan = plan_session(
            loaded.protocol, participant.id, participant.number, derive_seed(seed, "plan", number)
        )
        return Prepared(loaded, rig, participant, plan, sim, seed, from_registry=False)
    participant = _from_registry(req)
    seed = secrets.randbelow(2**31) if req.seed is None else req.seed
    plan = plan_session(loaded.protocol, participant.id, participant.number, seed)
    if rig.rig.simulated:
        sim, sim_seed = _sim_for(participant, seed)
        return Prepared(loaded, rig, participant, plan, sim, sim_seed)
    return Prepared(loaded, rig, participant, plan, None, None)


def _sim_number(pid: str) -> int | None:
    from trialrunner.sim.participants import parse_sim_id

    number: int | None = parse_sim_id(pid)
    return number


def _from_registry(req: RunRequest) -> Participant:
    from trialrunner.protocol.loader import load_registry

    if not req.participants_dir.is_dir():
        raise InputError(f"--participants {req.participants_dir}: no such registry folder")
    registry = load_registry(req.participants_dir)
    if req.participant not in registry:
        known = ", ".join(sorted(registry)) or "none"
        raise InputError(
            f"--participant {req.participant}: not in the registry {req.participants_dir} "
            f"(registered: {known})"
        )
    participant: Participant = registry[req.participant]
    return participant


def _sim_for(participant: Participant, seed: int) -> tuple[Any, int]:
    """A simulated body with a registry participant's measurements (rehearsals)."""
    import dataclasses

    from trialrunner.dryrun import sim_participant

    sim = sim_participant(seed, participant.number)
    return dataclasses.replace(sim, entry=participant), seed


# ---- the session ---------------------------------------------------------------------------
def run_session(req: RunRequest, console: Console) -> int:
    prepared = prepare(req)
    refusal = (
        consent_refusal(prepared.participant, prepared.loaded.protocol)
        if prepared.from_registry
        else None
    )
    if refusal is not None:
        console.print(
            Panel(
                Text(refusal, style="bold"), title="SESSION REFUSED: CONSENT", border_style="bold"
            )
        )
        console.print("Nothing was opened or written.")
        return EXIT_REFUSED
    keys = KeyReader(on_halt=lambda: None)
    with keys:
        return _run(prepared, req, console, keys)


def _run(p: Prepared, req: RunRequest, console: Console, keys: KeyReader) -> int:
    from trialrunner.clock import Clock, SimClock, WallClock
    from trialrunner.engine.scene import NoScene, Scene
    from trialrunner.runtime import build_runtime, create_store, file_metadata

    status = SessionStatus(len(p.plan.trials))
    bridge = Bridge()
    outcomes = ConsoleOutcomes()
    clock: Clock
    context: object | None = None
    inner: Scene
    if p.sim is not None:
        from trialrunner.dryrun import SimScene, sim_world
        from trialrunner.sim.devices import SimContext

        assert p.sim_seed is not None
        sim_clock = SimClock(wall_anchor_ns=time.time_ns(), pace=req.pace or 1.0)
        world = sim_world(sim_clock, p.loaded, p.rig.rig.workcell, p.sim, p.sim_seed)
        inner, context, clock = SimScene(world, p.sim_seed), SimContext(sim_clock, world), sim_clock
    else:
        inner, clock = NoScene(), WallClock()
    scene = ConsoleScene(inner, status)
    simulated = bool(p.rig.rig.simulated)
    _print_header(console, p, simulated)
    with build_runtime(p.loaded, p.rig, clock, scene, outcomes, context) as rt:
        keys.on_halt = rt.engine.abort  # from here on, space and Esc halt the robot
        console.print("Rig check (about 1 s) ...")
        report = check_rig(rt, p.loaded.protocol.safety.force_limit_n)
        _print_report(console, report)
        if not report.ok:
            console.print(
                Text(
                    "RIG CHECK FAILED: the session will not start. Nothing was written.",
                    style="bold",
                )
            )
            return EXIT_REFUSED
        _print_plan(console, p.plan)
        if not _confirm_start(console, keys):
            console.print("Not started. Nothing was written.")
            return EXIT_OK
        extra: dict[str, Any] = {"console": True}
        if p.sim_seed is not None:
            extra["sim_seed"] = p.sim_seed
        store = create_store(
            req.out, p.loaded, p.rig, p.participant, p.plan, dry_run=False, extra=extra
        )
        try:
            tap = LiveTap()
            flow = OperatorFlow(
                bridge, status, rt.engine, p.loaded.protocol, p.participant, simulated=simulated
            )
            meta = file_metadata(p.loaded, p.rig, p.participant, p.plan.seed, dry_run=False)
            session = OperatorSession(
                TapStore(store, tap),
                rt.engine,
                p.plan,
                p.participant,
                meta,
                gate=flow.gate,
                at_end=flow.at_end,
                take_redo=flow.take_redo,
                after_attempt=flow.attempt_ended,
            )
            flow.attach(session)
            scene.flow = flow
            outcomes.flow = flow
            session.journal(
                "session_start",
                participant=p.participant.id,
                seed=p.plan.seed,
                dry_run=False,
                console=True,
                rig=p.rig.rig.id,
            )
            labels = Labels(p.loaded.protocol.study.id, p.participant.id, store.dir.name, simulated)
            ui = LiveUI(console, keys, bridge, status, rt.engine, tap, labels)
            error = ui.run(session.run)
        finally:
            rt.robot.halt()
            close = getattr(store, "close", None)
            if close is not None:
                close()
    return _finish(console, store.dir, session, error, status.interrupted)


def _finish(
    console: Console,
    folder: Path,
    session: OperatorSession,
    error: BaseException | None,
    interrupted: bool,
) -> int:
    console.print()
    if error is not None:
        console.print(
            Panel(
                Text(
                    f"The session stopped on an error: {error!r}\nThe robot was "
                    "halted. The journal is resumable.",
                    style="bold",
                ),
                title="SESSION ERROR",
                border_style="bold",
            )
        )
    _print_attempts(console, session)
    _print_summary(console, folder)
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
    if not p.from_registry:
        console.print("Simulated participant: no consent needed (no person takes part).")
    else:
        console.print(
            f"Consent: given on form version {who.consent.form_version} (required "
            f"{study.consent_form_version}): OK"
        )


def _print_report(console: Console, report: RigReport) -> None:
    table = Table(title="Rig check", title_justify="left", show_edge=False, pad_edge=False)
    for col in ("check", "result", "value", "detail"):
        table.add_column(col, no_wrap=col != "detail")
    for c in report.checks:
        table.add_row(c.name, "PASS" if c.ok else "FAIL", c.value, c.detail)
    console.print(table)


def _print_plan(console: Console, plan: Plan) -> None:
    table = Table(
        title=f"Plan: {len(plan.trials)} trials (seed {plan.seed})",
        title_justify="left",
        show_edge=False,
        pad_edge=False,
    )
    for col in ("block", "kind", "trials", "methods", "start heights (cm)"):
        table.add_column(col)
    blocks: dict[str, list[Any]] = {}
    for t in plan.trials:
        blocks.setdefault(t.block, []).append(t)
    for block, trials in blocks.items():
        methods = Counter(t.method or "sweep" for t in trials)
        heights = sorted({t.start_height_cm for t in trials})
        table.add_row(
            block,
            trials[0].kind,
            str(len(trials)),
            ", ".join(f"{m} ×{n}" for m, n in methods.items()),
            ", ".join(f"{h:g}" for h in heights),
        )
    console.print(table)


def _confirm_start(console: Console, keys: KeyReader) -> bool:
    console.print(
        Text("Start the session?  [y] yes, start   [q] quit (nothing is written)", style="bold")
    )
    while True:
        key = keys.keys.get()
        if key.kind is Kind.EOF:
            return False
        if key.is_char("y"):
            return True
        if key.is_char("q") or key.is_char("n"):
            return False


def _print_attempts(console: Console, session: OperatorSession) -> None:
    table = Table(title="Attempts this run", title_justify="left", show_edge=False, pad_edge=False)
    for col in ("trial", "att.", "block", "method", "start cm", "outcome", "stop", "by"):
        table.add_column(col, no_wrap=True)
    for r in session.results:
        t = session.plan.trial(r.index)
        table.add_row(
            str(r.index),
            str(r.attempt),
            t.block,
            t.method or "sweep",
            f"{t.start_height_cm:g}",
            r.outcome,
            str(r.stop_reason),
            r.answered_by,
        )
    console.print(table)


def _print_summary(console: Console, folder: Path) -> None:
    try:
        from trialrunner.analysis.summary import render_summary, summarize_sessions
    except ImportError:
        console.print("(the study summary is not available in this installation)")
        return
    render_summary(summarize_sessions([folder]), console)
