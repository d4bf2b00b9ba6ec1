"""Cheap, deterministic gaussian noise for per-sample use (a few tens of ns a draw).

``random.gauss`` costs ~0.3 µs; a force sample needs six draws. A table of 4096
standard normals drawn once from the device's seeded generator is read with a
random odd stride from a random offset; every pass through the table picks a new
offset and stride, so the sequence does not repeat with a short period and stays
exactly reproducible for a seed.

``Ar1Noise`` shapes white draws into slow, correlated noise (the Touch Board's
filtered readings, ``sensing.py``).
"""

from __future__ import annotations

import math
import random

TABLE_SIZE = 4096
_TWOPI = 2.0 * math.pi


def standard_normals(rng: random.Random, n: int) -> list[float]:
    """``[rng.gauss(0.0, 1.0) for _ in range(n)]``, the same numbers and the same
    generator state after, ~4x faster: ``Random.gauss``'s Box-Muller pairs unrolled
    (a table per device and attempt was ~5 % of a campaign session's CPU). Pinned
    to the stdlib's by ``tests/sim/test_sim_noise.py``."""
    if type(rng).gauss is not random.Random.gauss or not hasattr(rng, "gauss_next"):
        return [rng.gauss(0.0, 1.0) for _ in range(n)]  # not the stdlib's gauss: ask it
    out: list[float] = []
    if n <= 0:
        return out
    z = getattr(rng, "gauss_next")  # noqa: B009 - a pair's second half left by gauss()
    setattr(rng, "gauss_next", None)  # noqa: B010 - (typeshed does not declare it)
    if z is not None:
        out.append(0.0 + z)
    rand, cos, sin, sqrt, log = rng.random, math.cos, math.sin, math.sqrt, math.log
    pairs, odd = divmod(n - len(out), 2)
    for _ in range(pairs):
        x2pi = rand() * _TWOPI
        g2rad = sqrt(-2.0 * log(1.0 - rand()))
        out.append(0.0 + cos(x2pi) * g2rad)
        out.append(0.0 + sin(x2pi) * g2rad)
    if odd:
        x2pi = rand() * _TWOPI
        g2rad = sqrt(-2.0 * log(1.0 - rand()))
        out.append(0.0 + cos(x2pi) * g2rad)
        setattr(rng, "gauss_next", sin(x2pi) * g2rad)  # noqa: B010
    return out


class GaussianStream:
    def __init__(self, rng: random.Random, size: int = TABLE_SIZE) -> None:
        if size & (size - 1):
            raise ValueError("size must be a power of two")
        self._rng = rng
        self._table = standard_normals(rng, size)
        self._mask = size - 1
        self._left = 0
        self._i = 0
        self._stride = 1
        self._new_pass()

    def _new_pass(self) -> None:
        self._i = self._rng.randrange(self._mask + 1)
        self._stride = 2 * self._rng.randrange((self._mask + 1) // 2) + 1
        self._left = self._mask + 1

    def next(self) -> float:
        if self._left == 0:
            self._new_pass()
        self._left -= 1
        self._i = (self._i + self._stride) & self._mask
        return self._table[self._i]

    def next3(self) -> tuple[float, float, float]:
        """Three draws at once (one call per force or torque vector)."""
        if self._left < 3:
            self._new_pass()
        self._left -= 3
        i, st, m, tab = self._i, self._stride, self._mask, self._table
        a = tab[(i + st) & m]
        b = tab[(i + 2 * st) & m]
        i = (i + 3 * st) & m
        self._i = i
        return a, b, tab[i]

    def next6(self) -> tuple[float, float, float, float, float, float]:
        """Six draws at once (one force and one torque vector)."""
        if self._left < 6:
            self._new_pass()
        self._left -= 6
        i, st, m, tab = self._i, self._stride, self._mask, self._table
        self._i = (i + 6 * st) & m
        return (
            tab[(i + st) & m],
            tab[(i + 2 * st) & m],
            tab[(i + 3 * st) & m],
            tab[(i + 4 * st) & m],
            tab[(i + 5 * st) & m],
            tab[self._i],
        )


class Ar1Noise:
    """Correlated gaussian noise n_k = a·n_{k−1} + √(1−a²)·σ·g_k at a fixed rate."""

    def __init__(self, sigma: float, tau_s: float, rate_hz: float) -> None:
        self.a = math.exp(-1.0 / (tau_s * rate_hz)) if tau_s > 0 else 0.0
        self.b = math.sqrt(1.0 - self.a * self.a) * sigma
        self.value = 0.0

    def next(self, g: float) -> float:
        self.value = self.a * self.value + self.b * g
        return self.value
