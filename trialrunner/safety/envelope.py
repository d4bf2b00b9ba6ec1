"""Where and how the tool may move: the rig's box, tool orientation and their bounds.

Every setpoint carries the rig's tool orientation (``workcell.tool_orientation_xyzw``)
and the gate refuses one that is tilted from it by more than ``max_tool_tilt_deg``,
that turns faster than ``max_angular_speed_deg_s``, or whose position is outside the
rig's box (``limits.workspace_box``: x, y around the fist, z above the floor).
Following error: the measured position farther than ``max_following_error_cm`` from
the commanded one for longer than ``following_error_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trialrunner.types import Pose

Quat = tuple[float, float, float, float]
IDENTITY: Quat = (0.0, 0.0, 0.0, 1.0)
CM = 0.01


def angle_between(a: Quat, b: Quat) -> float:
    """The rotation angle (rad, 0..π) taking orientation ``a`` to ``b`` (q and -q alike)."""
    ax, ay, az, aw = a  # unpacked, not summed over generators: twice per setpoint
    na = ax * ax + ay * ay + az * az + aw * aw
    if a == b:  # the usual case (every setpoint carries the rig's tool orientation)
        return 0.0 if na > 0 and math.isfinite(na) else math.inf
    bx, by, bz, bw = b
    nb = bx * bx + by * by + bz * bz + bw * bw
    if not (na > 0 and nb > 0) or not (math.isfinite(na) and math.isfinite(nb)):
        return math.inf  # not an orientation at all
    dot = abs(ax * bx + ay * by + az * bz + aw * bw) / math.sqrt(na * nb)
    return 2.0 * math.acos(min(1.0, dot))


@dataclass(frozen=True, slots=True)
class Box:
    """An axis-aligned box in the robot frame (m)."""

    x_min: float
    x_max: float
    y_min: float
    y_max: float
    z_min: float
    z_max: float

    def contains(self, p: Pose) -> bool:
        x, y, z = p.position
        return (
            self.x_min <= x <= self.x_max
            and self.y_min <= y <= self.y_max
            and self.z_min <= z <= self.z_max
        )

    def where(self, p: Pose) -> str:
        x, y, z = p.position
        out = [
            f"{axis}={v:+.3f} m not in [{lo:+.3f}, {hi:+.3f}]"
            for axis, v, lo, hi in (
                ("x", x, self.x_min, self.x_max),
                ("y", y, self.y_min, self.y_max),
                ("z", z, self.z_min, self.z_max),
            )
            if not lo <= v <= hi or math.isnan(v)
        ]
        return "setpoint outside the rig's workspace box: " + "; ".join(out)


@dataclass(frozen=True, slots=True)
class Envelope:
    """The rig's motion bounds, in SI units (see the module docstring)."""

    tool: Quat = IDENTITY
    max_tilt_rad: float = math.radians(5.0)
    max_angular_speed_rad_s: float = math.radians(30.0)
    box: Box | None = None
    max_following_error_m: float = 0.10
    following_error_s: float = 0.5

    @classmethod
    def from_rig(cls, rig: object) -> Envelope:
        """From a ``rig.Rig`` (typed loosely: rig imports nothing from safety)."""
        from trialrunner.inputs.rig import Rig

        assert isinstance(rig, Rig)
        w, lim = rig.workcell, rig.limits
        b = lim.workspace_box
        box = Box(
            x_min=(w.fist_x_cm + b.x_min_cm) * CM,
            x_max=(w.fist_x_cm + b.x_max_cm) * CM,
            y_min=(w.fist_y_cm + b.y_min_cm) * CM,
            y_max=(w.fist_y_cm + b.y_max_cm) * CM,
            z_min=(w.floor_z_cm + b.z_min_cm) * CM,
            z_max=(w.floor_z_cm + b.z_max_cm) * CM,
        )
        return cls(
            tool=w.tool_orientation_xyzw,
            max_tilt_rad=math.radians(lim.max_tool_tilt_deg),
            max_angular_speed_rad_s=math.radians(lim.max_angular_speed_deg_s),
            box=box,
            max_following_error_m=lim.max_following_error_cm * CM,
            following_error_s=lim.following_error_s,
        )
