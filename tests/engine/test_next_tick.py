"""``next_tick`` is ``round(t + dt, 9)``, computed faster: the same float, always."""

from __future__ import annotations

import math
import random

from trialrunner.engine.attempt import next_tick


def test_a_session_of_ticks_is_the_same_floats_as_round_9() -> None:
    t = 0.0
    for _ in range(100_000):  # ~17 min of 10 ms ticks, off the grid nowhere
        expected = round(t + 0.01, 9)
        t = next_tick(t, 0.01)
        assert t == expected


def test_any_time_and_step_give_round_9_s_float() -> None:
    rng = random.Random(24)
    for i in range(100_000):
        t = (rng.uniform(0.0, 2e6), rng.randrange(10**15) / 1e9, rng.uniform(-5.0, 5.0))[i % 3]
        dt = rng.choice((0.01, 0.005, 1 / 300, 0.5e-9, rng.uniform(0.0, 0.1)))
        assert next_tick(t, dt) == round(t + dt, 9), (t, dt)
    for t in (0.0, 1e6, -1e6, 1e12, 0.4999999995, 1.0000000005):
        assert next_tick(t, 0.0) == round(t, 9)
    assert math.isnan(next_tick(math.nan, 0.01))
    assert next_tick(math.inf, 0.01) == math.inf
