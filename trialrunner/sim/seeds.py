"""Seeds of a simulated session: every random stream derives from (seed, what, number).

Deterministic for a seed, so the same seed gives the same bytes.
"""

from __future__ import annotations

import hashlib

from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.participants import SimParticipant, sample_participant

# A fixed anchor for the simulated clock, so the same seed gives the same bytes.
WALL_ANCHOR_NS = 1_700_000_000_000_000_000


def derive_seed(seed: int, *parts: object) -> int:
    text = ":".join(str(p) for p in (seed, *parts))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big")


def sim_participant(seed: int, number: int, constants: SimConstants = DEFAULT) -> SimParticipant:
    return sample_participant(number, derive_seed(seed, "participant", number), constants)
