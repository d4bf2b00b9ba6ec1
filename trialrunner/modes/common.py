"""What the modes share: who takes part, their plan, and the run to the session folder.

Participant SIM<n> of seed S is the same simulated person, with the same plan, in a
dry run, a rehearsal, the console on the simulated rig and a sweep: the body and
the plan seed derive from (S, n) here and nowhere else. A registered participant
(the console) comes from the registry, planned with a fresh seed unless one is given.
An interrupted session's simulated participant is re-derived from its manifest's
``sim_seed`` (``resumed_sim``), and a mode whose operator always starts (the
simulated one, the person at the terminal) runs its spec to the folder with
``run_to_folder``, new or resumed.
"""

from __future__ import annotations

import re
import secrets
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from trialrunner.errors import InputError
from trialrunner.inputs.loader import LoadedProtocol
from trialrunner.inputs.participant import SIM_ID_PATTERN, Participant
from trialrunner.inputs.protocol.plan import Plan, plan_session, session_count
from trialrunner.inputs.registry import registry_entry
from trialrunner.inputs.rig import Rig
from trialrunner.session.assembly import run_spec
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.seeds import derive_seed, sim_participant


def require_session(loaded: LoadedProtocol, session: int) -> None:
    """``--session`` names one of the protocol's sessions."""
    sessions = session_count(loaded.protocol)
    if not 1 <= session <= sessions:
        raise InputError(f"--session {session}: {loaded.path} has {sessions} session(s)")


def simulated(
    loaded: LoadedProtocol,
    seed: int,
    number: int,
    session: int = 1,
    constants: SimConstants = DEFAULT,
    trials: int | None = None,
) -> tuple[SimParticipant, Plan]:
    """Simulated participant ``number`` of ``seed`` and the plan of their ``session``
    (only its first ``trials`` trials when given: a quick rehearsal)."""
    require_session(loaded, session)
    sim = sim_participant(seed, number, constants)
    who = sim.entry
    plan = plan_session(
        loaded.protocol, who.id, who.number, derive_seed(seed, "plan", number), session
    )
    if trials is not None:
        plan = replace(plan, trials=plan.trials[:trials])
    return sim, plan


def body_of(
    participant: Participant, seed: int, constants: SimConstants = DEFAULT
) -> SimParticipant:
    """The simulated body at the rig: SIMnn's own, or (a registered participant on
    the simulated rig) one with that participant's measurements."""
    sim = sim_participant(seed, participant.number, constants)
    return sim if sim.entry.id == participant.id else replace(sim, entry=participant)


def sim_number(pid: str) -> int | None:
    """``SIM03`` → 3; None for any other (a registered participant's) ID."""
    return int(pid[3:]) if re.fullmatch(SIM_ID_PATTERN, pid) else None


@dataclass(frozen=True, slots=True)
class TakingPart:
    """Who takes part in a session, their plan, and (on a simulated rig) their body."""

    participant: Participant
    plan: Plan
    sim: SimParticipant | None  # the simulated body, on a simulated rig
    sim_seed: int | None
    from_registry: bool  # False for SIM01 …: no person, no consent


def taking_part(
    loaded: LoadedProtocol, rig: Rig, pid: str, registry: Path, seed: int | None, session: int
) -> TakingPart:
    """Simulated participant ``pid`` (SIM01 …, seed 0 unless given), or the registry's
    entry ``pid``, planned with ``seed`` (fresh unless given) on its measurements."""
    number = sim_number(pid)
    if number is not None:
        seed = 0 if seed is None else seed
        sim, plan = simulated(loaded, seed, number, session)
        return TakingPart(sim.entry, plan, sim, seed, from_registry=False)
    participant = registry_entry(pid, registry)
    seed = secrets.randbelow(2**31) if seed is None else seed
    plan = plan_session(loaded.protocol, participant.id, participant.number, seed, session,
                        measurements=participant.values())  # fmt: skip
    if rig.simulated:
        return TakingPart(participant, plan, body_of(participant, seed), seed, True)
    return TakingPart(participant, plan, None, None, True)


def taking_part_again(r: Resumable) -> TakingPart:
    """Who takes part in the interrupted session ``r``, as ``taking_part`` decided when
    it started (the body from its manifest's ``sim_seed``, on a simulated rig)."""
    from_registry = sim_number(r.participant.id) is None
    if not r.rig.rig.simulated:
        return TakingPart(r.participant, r.plan, None, None, from_registry)
    seed = int(r.store.manifest.get("sim_seed", 0))
    return TakingPart(r.participant, r.plan, body_of(r.participant, seed), seed, from_registry)


def resumed_sim(r: Resumable, constants: SimConstants = DEFAULT) -> tuple[SimParticipant, int]:
    """The interrupted session's simulated participant and its seed (``sim_seed``)."""
    seed = int(r.store.manifest["sim_seed"])
    return sim_participant(seed, r.participant.number, constants), seed


def run_to_folder(
    spec: SessionSpec, target: Path | Resumable, announce: Callable[[str], None] | None = None
) -> Path:
    """``run_spec`` for an operator who always starts: the session folder (new under
    ``target``, or the resumed session's own)."""
    ran = run_spec(spec, target, announce)
    assert ran.folder is not None  # no operator's gate refused it
    return ran.folder
