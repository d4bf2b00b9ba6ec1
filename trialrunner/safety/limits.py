"""The safety limits the monitor enforces, in SI units, converted once from the protocol's cm."""

from __future__ import annotations

from dataclasses import dataclass

from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.types import CM


@dataclass(frozen=True, slots=True)
class Workspace:
    """Bounds relative to the start pose, metres."""

    x_min: float
    x_max: float
    y_abs_max: float
    z_min: float
    z_max: float


@dataclass(frozen=True, slots=True)
class SafetyLimits:
    force_limit_n: float
    stale_ft_s: float
    stale_capacitance_s: float
    max_z_step_m: float
    workspace: Workspace

    @classmethod
    def from_spec(cls, s: SafetySpec) -> SafetyLimits:
        w = s.workspace
        return cls(
            force_limit_n=s.force_limit_n,
            stale_ft_s=s.stale_ft_s,
            stale_capacitance_s=s.stale_capacitance_s,
            max_z_step_m=s.max_z_step_cm * CM,
            workspace=Workspace(
                x_min=w.x_min_cm * CM,
                x_max=w.x_max_cm * CM,
                y_abs_max=w.y_abs_max_cm * CM,
                z_min=w.z_min_cm * CM,
                z_max=w.z_max_cm * CM,
            ),
        )
