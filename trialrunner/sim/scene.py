"""The simulated scene: the world sets each trial's scene and knows what really happened."""

from __future__ import annotations

from typing import Any

from trialrunner.clock import Clock
from trialrunner.engine import Scene
from trialrunner.inputs.loader import LoadedProtocol
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.simulable import require_simulable
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.seeds import derive_seed
from trialrunner.sim.world import SimWorld


class SimScene(Scene):
    """The simulated world sets each trial's scene and knows what really happened."""

    def __init__(self, world: SimWorld, seed: int) -> None:
        self.world = world
        self.seed = seed

    def begin_trial(self, trial: PlannedTrial, attempt: int) -> None:
        self.world.begin_trial(trial, derive_seed(self.seed, trial.index, attempt))

    def end_trial(self) -> str | None:
        outcome: str = self.world.end_trial().outcome
        return outcome

    def truth(self) -> dict[str, Any] | None:
        return self.world.truth()

    def settle(self) -> None:
        self.world.advance_to(self.world.clock.now())  # what truth() does first


def sim_world(clock: Clock, loaded: LoadedProtocol, workcell: Any, sim: SimParticipant,
              seed: int, constants: SimConstants = DEFAULT) -> SimWorld:  # fmt: skip
    require_simulable(loaded)  # every simulated path: a leg or a washcloth is refused here
    p = loaded.protocol
    return SimWorld(
        clock, sim, workcell, derive_seed(seed, "world", sim.entry.number),
        garments=dict(p.garments), clothing=dict(p.clothing), constants=constants,
    )  # fmt: skip


def manifest_constants(manifest: dict[str, Any]) -> SimConstants:
    """The simulation a dry-run session ran with (its manifest's overrides)."""
    return DEFAULT.with_overrides(manifest.get("sim_constants") or {})
