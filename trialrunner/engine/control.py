"""The seed paper's control laws and the capacitive distance estimate.

Per control step (10 Hz in the paper) the end effector moves ``step_x`` along the
arm and, for the capacitive method, changes height by the discrete PD law

    e_k  = d_desired − d(ΔC_k)
    dz_k = Kp·e_k + Kd·(e_k − e_{k−1})

(Kp = 0.3, Kd = 0.2, d_desired = 5 cm). The gains are per step, as in the paper,
so the law is only defined at its own rate: it runs once per control tick, never
per recorded sample. With the sensor's lag-free distance the closed loop
z_{k+1} = z_k + dz_k has poles ≈ 0.76 and −0.26 (time constant ≈ 0.37 s).
The open-loop method keeps z fixed.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

from trialrunner.engine.params import ControllerParams


class Baseline:
    """The host's capacitive baseline: the mean raw reading with nothing near.

    The chip's own baseline (BVAL) tracks slow changes and would erase a
    sustained proximity, so the host keeps its own, taken before each trial.
    """

    def __init__(self, samples_needed: int) -> None:
        self.samples_needed = samples_needed
        self._sum = 0.0
        self._n = 0
        self.value: float | None = None

    def add(self, raw_counts: float) -> bool:
        """Add one frame; True once the baseline is complete."""
        if self.value is None:
            self._sum += raw_counts
            self._n += 1
            if self._n >= self.samples_needed:
                self.value = self._sum / self._n
        return self.value is not None

    def delta_c(self, raw_counts: float) -> float:
        """ΔC = baseline − raw (FDAT falls as capacitance rises)."""
        if self.value is None:
            raise RuntimeError("baseline not taken yet")
        return self.value - raw_counts


@dataclass(slots=True)
class ControlStep:
    d_measured_m: float | None
    error_m: float | None
    dx_m: float
    dz_m: float


class ControlLaw(ABC):
    """Base: one step per control tick given the latest distance estimate."""

    def __init__(self, params: ControllerParams) -> None:
        self.params = params

    @abstractmethod
    def step(self, d_measured_m: float | None) -> ControlStep: ...


class FixedHeight(ControlLaw):
    """Open loop: a straight line along the arm, z unchanged."""

    def step(self, d_measured_m: float | None) -> ControlStep:
        error = None if d_measured_m is None else self.params.d_desired_m - d_measured_m
        return ControlStep(d_measured_m, error, self.params.step_x_m, 0.0)


class CapacitivePD(ControlLaw):
    """The paper's PD law on the capacitive distance estimate."""

    def __init__(self, params: ControllerParams) -> None:
        super().__init__(params)
        self._prev_error: float | None = None

    def step(self, d_measured_m: float | None) -> ControlStep:
        if d_measured_m is None:  # no estimate yet: hold height, keep no derivative state
            return ControlStep(None, None, self.params.step_x_m, 0.0)
        p = self.params
        error = p.d_desired_m - d_measured_m
        prev = error if self._prev_error is None else self._prev_error
        self._prev_error = error
        dz = p.kp * error + p.kd * (error - prev)
        return ControlStep(d_measured_m, error, p.step_x_m, dz)


LAWS: dict[str, type[ControlLaw]] = {"fixed_height": FixedHeight, "capacitive_pd": CapacitivePD}


def make_law(name: str, params: ControllerParams) -> ControlLaw:
    return LAWS[name](params)
