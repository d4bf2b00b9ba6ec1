"""The cheap noise streams: standard normal, reproducible, not periodic, correlated as asked."""

from __future__ import annotations

import random
import statistics

import pytest

from trialrunner.sim.noise import Ar1Noise, GaussianStream, standard_normals


def test_gaussian_stream_is_standard_normal_and_reproducible() -> None:
    a, b = GaussianStream(random.Random(1)), GaussianStream(random.Random(1))
    xs = [a.next() for _ in range(20000)] + [v for _ in range(5000) for v in a.next6()]
    ys = [b.next() for _ in range(20000)] + [v for _ in range(5000) for v in b.next6()]
    assert xs == ys
    assert abs(statistics.mean(xs)) < 0.03 and abs(statistics.pstdev(xs) - 1.0) < 0.03
    # successive passes through the table are different sequences (no 4096-sample period)
    assert xs[:4096] != xs[4096:8192]


def test_ar1_noise_has_the_asked_sd_and_correlation() -> None:
    g = GaussianStream(random.Random(2))
    n = Ar1Noise(sigma=0.5, tau_s=0.05, rate_hz=100.0)
    xs = [n.next(g.next()) for _ in range(40000)][100:]
    assert abs(statistics.pstdev(xs) - 0.5) < 0.05
    lag1 = statistics.correlation(xs[:-1], xs[1:])
    assert abs(lag1 - n.a) < 0.03 and 0.75 < lag1 < 0.9  # exp(-0.01/0.05) = 0.82


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4096, 4097])
@pytest.mark.parametrize("before", [0, 1])
def test_the_table_is_exactly_what_random_gauss_draws(n: int, before: int) -> None:
    """The unrolled table draw gives the stdlib's numbers and leaves the generator
    where ``gauss`` would (also with half a pair pending): a seed's noise is unchanged."""
    for seed in range(20):
        a, b = random.Random(seed), random.Random(seed)
        for _ in range(before):
            a.gauss(0.0, 1.0), b.gauss(0.0, 1.0)
        expected = [a.gauss(0.0, 1.0) for _ in range(n)]
        assert standard_normals(b, n) == expected
        assert b.getstate() == a.getstate()
        assert b.gauss(0.0, 1.0) == a.gauss(0.0, 1.0)
