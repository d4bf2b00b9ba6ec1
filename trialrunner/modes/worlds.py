"""The world of each kind of rig: the clock, the scene and what the devices are given.

Every mode's session runs on one of four kinds of rig (``inputs/rig_kinds.py``), and
each kind's world is built here and nowhere else, so a dry run, a sweep, the
console's rehearsal and the rehearsals see the same simulated participant in the
same world for a seed:

- ``simulated_rig``: the simulated world on a simulated clock (the mode's: as fast
  as it can, paced, or the console's rehearsal clock); the sim devices read it;
- ``emulated_rig``: the simulated world on the wall clock, read by the Touch Board
  and RDT emulators the rig's real drivers connect to (started first);
- ``robot_in_the_loop``: the world follows the real robot's measured pose (attached
  as soon as the robot opens), on the wall clock;
- ``real_rig``: real devices on the wall clock, no simulated scene.

A ``World`` is the ``SessionSpec``'s world fields; ``World.spec`` completes the spec.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any

from trialrunner.clock import Clock, WallClock
from trialrunner.devices.registry import Role
from trialrunner.emulators.endpoints import emulators_at, endpoints
from trialrunner.emulators.faults import Emulator
from trialrunner.engine import OutcomeSource, Scene
from trialrunner.engine.scene import NoScene
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.session.answers import AnswerSource
from trialrunner.session.runtime import Runtime
from trialrunner.session.spec import Mode, SessionSpec
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.devices import SimContext
from trialrunner.sim.loop import loop_world
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.world import SimWorld

__all__ = ["World", "emulated_rig", "real_rig", "robot_in_the_loop", "simulated_rig"]


@dataclass(frozen=True, slots=True)
class World:
    """A rig kind's world, as the ``SessionSpec`` fields of the same names."""

    clock: Clock
    scene: Scene
    context: object | None = None  # what every device gets
    contexts: Mapping[Role, object] | None = None  # or per role
    on_open: Callable[[Runtime], None] | None = None
    started_first: tuple[AbstractContextManager[Any], ...] = ()
    live_pace: float | None = None  # a paced simulated clock's rate

    def spec(
        self, mode: Mode, loaded: LoadedProtocol, rig: LoadedRig, participant: Participant,
        plan: Plan, outcomes: OutcomeSource, answers: AnswerSource, **more: Any,
    ) -> SessionSpec:  # fmt: skip
        """The session in this world; ``more`` are other spec fields (and may replace
        the world's own, e.g. faults' ``on_open``)."""
        fields: dict[str, Any] = {
            "context": self.context, "contexts": self.contexts, "on_open": self.on_open,
            "started_first": self.started_first, "live_pace": self.live_pace, **more,
        }  # fmt: skip
        return SessionSpec(mode, loaded, rig, participant, plan, self.clock, self.scene,
                           outcomes, answers, **fields)  # fmt: skip


def simulated_rig(
    clock: Clock, loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int,
    constants: SimConstants = DEFAULT, *, pace: float | None = None,
    context: Callable[[SimWorld], SimContext] | None = None,
) -> World:  # fmt: skip
    """``sim`` in the simulated world on ``clock`` (``pace``: its rate, for the live
    outputs); ``context`` makes the devices' context (faults: one with the fault plan)."""
    world = sim_world(clock, loaded, rig.rig.workcell, sim, seed, constants)
    ctx = SimContext(clock, world) if context is None else context(world)
    return World(clock, SimScene(world, seed), context=ctx, live_pace=pace)


def emulated_rig(
    loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int
) -> tuple[World, dict[str, Emulator]]:
    """``sim`` in the simulated world on the wall clock, and the emulators (by device
    name, for staged faults) that serve it where the rig's drivers look."""
    ends = endpoints(rig)  # refused (located) before anything is built
    clock = WallClock()
    ctx = SimContext(clock, sim_world(clock, loaded, rig.rig.workcell, sim, seed))
    emulators = emulators_at(ends, ctx, seed)
    world = World(clock, SimScene(ctx.world, seed), context=ctx,
                  started_first=tuple(emulators.values()))  # fmt: skip
    return world, emulators


def robot_in_the_loop(
    loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int
) -> World:
    """``sim``'s world following the real robot, on the wall clock (a real robot moves
    in real time): attached as soon as the robot opens, so one that cannot be
    reached leaves no folder."""
    clock = WallClock()
    loop = loop_world(clock, loaded, rig, sim, seed)
    return World(clock, SimScene(loop.world, seed), contexts=loop.contexts,
                 on_open=lambda rt: loop.arm.attach(rt.robot))  # fmt: skip


def real_rig() -> World:
    """Real devices on the wall clock; nothing is simulated."""
    return World(WallClock(), NoScene())
