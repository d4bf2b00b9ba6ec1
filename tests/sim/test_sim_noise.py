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


def _eager_stream(rng: random.Random, draws: list[int]) -> list[float]:
    """What a stream over the whole table, computed up front, reads (the reference)."""
    table = standard_normals(rng, 4096)
    out: list[float] = []
    i = stride = left = 0
    for k in draws:
        if left < k:
            i, stride, left = rng.randrange(4096), 2 * rng.randrange(2048) + 1, 4096
        left -= k
        for _ in range(k):
            i = (i + stride) & 4095
            out.append(table[i])
    return out


@pytest.mark.parametrize("lazy", [False, True])
@pytest.mark.parametrize("pending", [False, True])
def test_the_lazily_filled_table_reads_what_the_whole_table_gives(
    pending: bool, lazy: bool
) -> None:
    """Entries computed on first read are the table's; the generator is left where the
    whole table would leave it (a device draws more from it after the stream)."""
    draws = [1, 6, 3, 6, 1] * 900 + [6] * 1500  # a partly read pass, then more passes
    for seed in range(5):
        a, b = random.Random(seed), random.Random(seed)
        if pending:  # half a pair left by gauss(): the table starts with it
            a.gauss(0.0, 1.0), b.gauss(0.0, 1.0)
        s = GaussianStream(b, lazy=lazy)
        got: list[float] = []
        for i, k in enumerate(draws):
            got.extend([s.next()] if k == 1 else s.next3() if k == 3 else s.next6())
            if i == 10:  # what the device draws next comes from where the table left it
                expected_state = _state_after_table(seed, pending)
                assert b.getstate() == expected_state
        assert got == _eager_stream(a, draws)
        assert b.getstate() == a.getstate()


def _state_after_table(seed: int, pending: bool) -> object:
    r = random.Random(seed)
    if pending:
        r.gauss(0.0, 1.0)
    standard_normals(r, 4096)
    r.randrange(4096), r.randrange(2048)  # the first pass
    return r.getstate()
