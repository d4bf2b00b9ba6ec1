"""What ``trialrunner run`` is asked, checked: the flags, the three files, who takes part.

``prepare`` turns a ``RunRequest`` into the ``Prepared`` session the console runs
(``console/operator.py``), raising a located ``InputError`` for the user's mistakes
before any device opens: the rig must be a kind the console runs
(``inputs/rig_kinds.require_console_rig``), and who takes part and their plan come
from ``modes/common.py`` (a resumed session's from its manifest). ``manifest_extra``
is what a console session adds to ``session.json`` so that resume can continue it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.console.operator import Prepared
from trialrunner.errors import InputError
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.rig_kinds import is_robot_in_the_loop, require_console_rig
from trialrunner.live.outputs import LiveOptions
from trialrunner.modes.common import (
    TakingPart,
    require_session,
    sim_number,
    taking_part,
    taking_part_again,
)
from trialrunner.session.resume import Resumable

__all__ = ["RunRequest", "manifest_extra", "prepare", "prepared_again"]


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


def prepare(req: RunRequest) -> Prepared:
    """Load and check the three files; raise ``InputError`` for the user's mistakes."""
    if req.pace is not None and req.pace <= 0:
        raise InputError("--pace must be positive")
    if req.new_session is not None and not req.new_session.strip():
        raise InputError("--new-session needs a reason (it is journaled in the new session)")
    loaded = load_protocol(req.protocol)
    require_session(loaded, req.session)
    rig = load_rig(req.rig)
    require_console_rig(loaded, rig, req.participant, paced=req.pace is not None,
                        simulated_person=sim_number(req.participant) is not None)  # fmt: skip
    who = taking_part(loaded, rig.rig, req.participant, req.participants_dir, req.seed,
                      req.session)  # fmt: skip
    return _prepared(loaded, rig, who)


def prepared_again(r: Resumable) -> Prepared:
    """The interrupted console session ``r``, prepared as when it started."""
    return _prepared(r.loaded, r.rig, taking_part_again(r))


def _prepared(loaded: LoadedProtocol, rig: LoadedRig, who: TakingPart) -> Prepared:
    return Prepared(loaded, rig, who.participant, who.plan, who.sim, who.sim_seed,
                    who.from_registry)  # fmt: skip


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
