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
from itertools import repeat, starmap
from typing import Any

TABLE_SIZE = 4096
_TWOPI = 2.0 * math.pi


def _draws_like_gauss(rng: random.Random) -> bool:
    """Whether ``rng.gauss`` is the stdlib's (so its arithmetic can be spelt out)."""
    return type(rng).gauss is random.Random.gauss and hasattr(rng, "gauss_next")


def standard_normals(rng: random.Random, n: int) -> list[float]:
    """``[rng.gauss(0.0, 1.0) for _ in range(n)]``, the same numbers and the same
    generator state after, ~4x faster: ``Random.gauss``'s Box-Muller pairs unrolled
    (a table per device and attempt was ~5 % of a campaign session's CPU). Pinned
    to the stdlib's by ``tests/sim/test_sim_noise.py``."""
    if not _draws_like_gauss(rng):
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
    """Standard normals from the table ``standard_normals(rng, size)`` draws, read in
    passes (see the module's docstring).

    ``lazy``: the same numbers, each Box-Muller pair computed when ``next()`` first
    reads it, from the uniforms the table takes (drawn at construction, in the
    table's order: ``rng`` is left where the table leaves it). For a stream read one
    draw at a time that often reads a fraction of its table (capacitance noise, one
    draw a frame: an attempt's stream reads ~40 % of it); the tables were ~5 % of a
    campaign session's instructions. Three or six draws at a time compute the rest.
    """

    def __init__(self, rng: random.Random, size: int = TABLE_SIZE, *, lazy: bool = False) -> None:
        if size & (size - 1):
            raise ValueError("size must be a power of two")
        self._rng = rng
        self._table: list[Any]  # float, or None while not computed
        self._uniforms: list[float] | None = None  # the table's draws, while not computed
        if lazy and _draws_like_gauss(rng) and getattr(rng, "gauss_next") is None and size > 1:  # noqa: B009
            # two uniforms a pair, no half pair left (size is even), as the table draws
            self._uniforms = list(starmap(rng.random, repeat((), size)))
            self._table = [None] * size
        else:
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

    def _pair(self, i: int) -> float:
        """Entry ``i``, with the other of its pair, as ``standard_normals`` computes them."""
        u = self._uniforms
        assert u is not None
        p = i & ~1
        x2pi = u[p] * _TWOPI
        g2rad = math.sqrt(-2.0 * math.log(1.0 - u[p + 1]))
        tab = self._table
        tab[p] = 0.0 + math.cos(x2pi) * g2rad
        tab[p + 1] = 0.0 + math.sin(x2pi) * g2rad
        value: float = tab[i]
        return value

    def _fill(self) -> None:
        """Every entry not computed yet."""
        tab, pair = self._table, self._pair
        for p in range(0, len(tab), 2):
            if tab[p] is None:
                pair(p)
        self._uniforms = None

    def next(self) -> float:
        if self._left == 0:
            self._new_pass()
        self._left -= 1
        i = self._i = (self._i + self._stride) & self._mask
        v: float | None = self._table[i]
        return self._pair(i) if v is None else v

    def next3(self) -> tuple[float, float, float]:
        """Three draws at once (one call per force or torque vector)."""
        if self._left < 3:
            self._new_pass()
        self._left -= 3
        if self._uniforms is not None:
            self._fill()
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
        if self._uniforms is not None:
            self._fill()
        st, m, tab = self._stride, self._mask, self._table
        j1 = self._i + st  # i + k·stride by additions (fewer operations than products)
        j2 = j1 + st
        j3 = j2 + st
        j4 = j3 + st
        j5 = j4 + st
        j6 = self._i = (j5 + st) & m
        return tab[j1 & m], tab[j2 & m], tab[j3 & m], tab[j4 & m], tab[j5 & m], tab[j6]


class Ar1Noise:
    """Correlated gaussian noise n_k = a·n_{k−1} + √(1−a²)·σ·g_k at a fixed rate."""

    def __init__(self, sigma: float, tau_s: float, rate_hz: float) -> None:
        self.a = math.exp(-1.0 / (tau_s * rate_hz)) if tau_s > 0 else 0.0
        self.b = math.sqrt(1.0 - self.a * self.a) * sigma
        self.value = 0.0

    def next(self, g: float) -> float:
        self.value = self.a * self.value + self.b * g
        return self.value
