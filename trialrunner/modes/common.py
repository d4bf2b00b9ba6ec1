"""What the simulated modes share: who the simulated participant is, and their plan.

Participant SIM<n> of seed S is the same simulated person, with the same plan, in a
dry run, a rehearsal, the console on the simulated rig and a sweep: the body and
the plan seed derive from (S, n) here and nowhere else.
"""

from __future__ import annotations

from dataclasses import replace

from trialrunner.errors import InputError
from trialrunner.inputs.loader import LoadedProtocol
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, plan_session, session_count
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.seeds import derive_seed, sim_participant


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
    sessions = session_count(loaded.protocol)
    if not 1 <= session <= sessions:
        raise InputError(f"--session {session}: {loaded.path} has {sessions} session(s)")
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
