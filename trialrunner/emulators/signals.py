"""Default value sources for the emulators: plausible synthetic signals, deterministic per seed.

The capacitive signal inverts the paper's sensor model (d = α / (ΔC + β), docs/design.md
"The study") for an arm that comes and goes under the plate; the force signal is a small
contact force on a constant offset (an untared sensor never reads zero).
"""

from __future__ import annotations

import math
import random

from trialrunner.engine.params import SensorModel
from trialrunner.inputs.protocol.model import SensorModelSpec

DEFAULT_MODEL = SensorModel.from_spec(SensorModelSpec())


class SyntheticCapacitance:
    """FDAT counts (falling as the arm nears) for a distance swinging 2–14 cm every 8 s."""

    def __init__(
        self, baseline_counts: int = 700, noise_counts: float = 1.0, seed: int = 0
    ) -> None:
        self.baseline_counts = baseline_counts
        self.noise_counts = noise_counts
        self._rng = random.Random(seed)

    def distance_m(self, t: float) -> float:
        return 0.08 + 0.06 * math.sin(2 * math.pi * t / 8.0)

    def __call__(self, t: float) -> int:
        delta_c = DEFAULT_MODEL.delta_c_at(self.distance_m(t))
        noise = self._rng.gauss(0.0, self.noise_counts)
        return max(0, min(1023, round(self.baseline_counts - delta_c + noise)))


class SyntheticWrench:
    """Force (N) and torque (N·m): an offset plus a slow 0–3 N push along z."""

    def __init__(self, noise_n: float = 0.02, seed: int = 0) -> None:
        self.noise_n = noise_n
        self._rng = random.Random(seed)
        self.offset = (0.4, -0.3, 1.2, 0.01, -0.02, 0.005)

    def __call__(self, t: float) -> tuple[float, float, float, float, float, float]:
        push = 1.5 * (1 - math.cos(2 * math.pi * t / 5.0))
        g = self._rng.gauss
        n = self.noise_n
        ox, oy, oz, otx, oty, otz = self.offset
        return (
            ox + g(0, n),
            oy + g(0, n),
            oz + push + g(0, n),
            otx + g(0, n / 10),
            oty + 0.01 * push + g(0, n / 10),
            otz + g(0, n / 10),
        )
