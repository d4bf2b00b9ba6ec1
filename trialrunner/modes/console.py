"""``trialrunner run``: a live session at the operator console, and its resume.

This recipe takes the checked request (``modes/run_request.py``: the three files,
the rig's kind, who takes part), chooses the world for the rig (``modes/worlds.py``)
and builds the console's ``SessionSpec`` around the operator (``console/operator.py``:
the rig check, the go, the keys, the live view), then ``run_spec`` runs it. Order matters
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
from dataclasses import replace
from pathlib import Path
from typing import Any

from rich.console import Console

from trialrunner.console.amendments import apply_amendments
from trialrunner.console.framing import EXIT_INTERRUPTED, EXIT_OK, EXIT_REFUSED, refuse_consent
from trialrunner.console.operator import ConsoleOperator, Prepared
from trialrunner.console.pacing import RehearsalClock
from trialrunner.console.preflight import consent_on_resume, consent_refusal
from trialrunner.console.printouts import print_resuming
from trialrunner.console.unfinished import one_console, start_or_offer_resume, unfinished_sessions
from trialrunner.inputs.rig_kinds import is_robot_in_the_loop
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes import worlds
from trialrunner.modes.run_request import RunRequest, manifest_extra, prepare, prepared_again
from trialrunner.session.assembly import run_spec
from trialrunner.session.resume import Resumable, open_for_resume
from trialrunner.session.spec import SessionSpec

__all__ = [
    "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_REFUSED", "Prepared", "RunRequest", "console_spec",
    "manifest_extra", "prepare", "resume_session", "run_session",
]  # fmt: skip


def run_session(req: RunRequest, console: Console) -> int:
    p = prepare(req)
    if p.from_registry and refuse_consent(console, consent_refusal(p.participant,
                                                                   p.loaded.protocol)):  # fmt: skip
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
    p, registry = prepared_again(r), r.store.manifest.get("participants_dir")
    if p.from_registry and refuse_consent(  # consent as that registry says now
        console, consent_on_resume(p.participant, registry, p.loaded.protocol),
        "The session was not continued; nothing moved.",
    ):  # fmt: skip
        return EXIT_REFUSED
    if r.rig.rig.simulated:
        pace = pace or float(r.store.manifest.get("sim_pace", 1.0))
    print_resuming(console, r.store.dir, r.plan, r.state)
    return _live(p, console, r, pace, live, {}, int(r.last_time_ns) + 1_000_000_000)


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
    """The console's session on one of three rigs (``modes/worlds.py``): real hardware;
    the simulated rig's world on a rehearsal clock paced at ``pace`` (anchored after
    ``anchor_ns``); a real robot with the world following it. The operator's view
    wraps the world's scene."""
    if p.sim is None:
        world = worlds.real_rig()
    elif is_robot_in_the_loop(p.rig.rig):
        assert p.sim_seed is not None
        world = worlds.robot_in_the_loop(p.loaded, p.rig, p.sim, p.sim_seed)
    else:
        assert p.sim_seed is not None
        clock = RehearsalClock(wall_anchor_ns=max(time.time_ns(), anchor_ns), pace=pace or 1.0)
        world = worlds.simulated_rig(clock, p.loaded, p.rig, p.sim, p.sim_seed, pace=clock.pace)
    world = replace(world, scene=operator.scene_for(world.scene))
    return world.spec("console", p.loaded, p.rig, p.participant, p.plan, operator.outcomes,
                      operator.answers, operator=operator, dry_run=False, extra=extra,
                      live=live, reconnect=True)  # fmt: skip
