"""The robot-in-the-loop world: a virtual participant around a real robot's measured pose.

``MeasuredArm`` stands in for the simulated manipulator: the world reads the end
effector from the real robot instead of integrating commands, so the simulated
capacitance and force follow the arm's own lags and errors. The simulated F/T leaves
out the tool's inertia (a measured pose differentiated twice is noise, not force).
"""

from __future__ import annotations

import collections
from dataclasses import dataclass

from trialrunner.clock import Clock
from trialrunner.devices.base import RobotAdapter
from trialrunner.devices.registry import Role
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig
from trialrunner.inputs.simulable import require_simulable
from trialrunner.sim.devices import SimContext
from trialrunner.sim.manipulator import Manipulator
from trialrunner.sim.participants import SimParticipant
from trialrunner.sim.seeds import derive_seed
from trialrunner.sim.world import SimWorld
from trialrunner.types import Pose, Vec3

VELOCITY_WINDOW_S = 0.03  # measured poses at least this far apart give the velocity
CM = 0.01


class MeasuredArm(Manipulator):
    """The world's end effector, read from a real robot's measured pose.

    Commands never reach it (they go to the robot through the gate); ``advance``
    samples the robot's pose for a finite-difference velocity. Until ``attach`` it
    stands at ``home``; a pose the robot cannot give (stale, lost) leaves the last
    one in place: the safety monitor, not the world, deals with that. The world is
    in the robot's command frame (the fist at ``workcell.fist_top_m``), as the pose is.
    """

    def __init__(self, home: Vec3) -> None:
        super().__init__(home)
        self._robot: RobotAdapter | None = None
        self._pos: Vec3 = home
        self._vel: Vec3 = (0.0, 0.0, 0.0)
        self._history: collections.deque[tuple[float, Vec3]] = collections.deque(maxlen=32)

    def attach(self, robot: RobotAdapter) -> None:
        self._robot = robot

    def _read(self) -> None:
        if self._robot is None:
            return
        try:
            pose: Pose = self._robot.pose()
        except Exception:  # stale or lost: the monitor trips on it; keep the last pose
            return
        self._pos = pose.position
        hist = self._history
        hist.append((self.t, self._pos))
        for t0, p0 in reversed(hist):
            if self.t - t0 >= VELOCITY_WINDOW_S:
                dt = self.t - t0
                self._vel = (
                    (self._pos[0] - p0[0]) / dt,
                    (self._pos[1] - p0[1]) / dt,
                    (self._pos[2] - p0[2]) / dt,
                )
                break

    def set_target(self, x: float, y: float, z: float) -> None:
        return None  # the real robot takes its targets from the gate

    def halt(self) -> None:
        return None

    def advance(self, dt: float) -> None:
        if dt > 0.0:
            self.t += dt
            self._read()

    def position(self) -> Vec3:
        return self._pos

    def velocity(self) -> Vec3:
        return self._vel

    def acceleration(self) -> Vec3:
        return (0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class LoopWorld:
    """The virtual participant's world and the per-role device contexts for it."""

    world: SimWorld
    arm: MeasuredArm
    contexts: dict[Role, object]


def loop_world(
    clock: Clock, loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, seed: int
) -> LoopWorld:
    require_simulable(loaded)  # the participant is simulated: a leg or a washcloth is refused
    w = rig.rig.workcell
    home = (
        (w.fist_x_cm - w.lead_in_cm) * CM,
        w.fist_y_cm * CM,
        w.fist_top_m(sim.entry.fist_height_cm) + w.clearance_cm * CM,
    )
    arm = MeasuredArm(home)
    p = loaded.protocol
    world = SimWorld(
        clock, sim, w, derive_seed(seed, "world", sim.entry.number),
        garments=dict(p.garments), clothing=dict(p.clothing), manipulator=arm,
    )  # fmt: skip
    ctx = SimContext(clock, world)
    return LoopWorld(world, arm, {"robot": clock, "capacitive": ctx, "force_torque": ctx})
