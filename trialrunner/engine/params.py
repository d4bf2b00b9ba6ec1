"""SI parameter sets the engine runs on, converted once from the protocol's cm fields."""

from __future__ import annotations

from dataclasses import dataclass

from trialrunner.inputs.protocol.model import ControllerSpec, SensorModelSpec
from trialrunner.types import CM


@dataclass(frozen=True, slots=True)
class SensorModel:
    """d(ΔC) = alpha / (max(ΔC, floor) + beta), in metres."""

    alpha_m: float
    beta_counts: float
    floor_counts: float
    contact_distance_m: float
    range_m: float
    baseline_samples: int

    @classmethod
    def from_spec(cls, s: SensorModelSpec) -> SensorModel:
        return cls(
            alpha_m=s.alpha_cm * CM,
            beta_counts=s.beta_counts,
            floor_counts=s.delta_c_floor_counts,
            contact_distance_m=s.contact_distance_cm * CM,
            range_m=s.range_cm * CM,
            baseline_samples=s.baseline_samples,
        )

    def distance_m(self, delta_c: float) -> float:
        floor = self.floor_counts  # max(delta_c, floor), spelt out: every capacitance frame
        return self.alpha_m / ((floor if floor > delta_c else delta_c) + self.beta_counts)

    def delta_c_at(self, distance_m: float) -> float:
        """The inverse model: the ΔC a plate at ``distance_m`` should read."""
        return self.alpha_m / distance_m - self.beta_counts

    @property
    def contact_delta_c(self) -> float:
        return self.delta_c_at(self.contact_distance_m)


@dataclass(frozen=True, slots=True)
class ControllerParams:
    rate_hz: float
    step_x_m: float
    kp: float
    kd: float
    d_desired_m: float
    settling_s: float

    @classmethod
    def from_spec(cls, s: ControllerSpec) -> ControllerParams:
        return cls(
            rate_hz=s.rate_hz,
            step_x_m=s.step_along_arm_cm * CM,
            kp=s.kp,
            kd=s.kd,
            d_desired_m=s.d_desired_cm * CM,
            settling_s=s.settling_s,
        )

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz
