"""The dry run reproduces the paper's findings through the real engine.

No outcome is scripted: the simulated world decides what happens to the sleeve from
geometry, sensing and the engine's control, and never reads a trial's height, method
or condition. But not every band here is a prediction: the open-loop split by height
rests on garment constants fitted to it (``garment.hang_fraction`` and friends), and
the start bump and calibration spread are fitted too (``sim/constants.py``,
``docs/validation.md``); capacitive success, the 4–6 cm band and the contacts are
predictions. The bands are the paper's (docs/design.md), checked here for 10
simulated participants at seed 0; ``tests/sim/test_sim_closed_loop.py`` checks the
same bands at seeds 1 and 2.
"""

from __future__ import annotations

import multiprocessing
import os
import statistics
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor

import pytest

from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.types import CM

from .simrig import paper_protocol, sim_bench

PROTOCOL = paper_protocol()
SEEDS = (0,)  # tests/sim/test_sim_closed_loop.py checks the bands at seeds 1 and 2
PARTICIPANTS = range(1, 11)


def _run_participant(number: int, seed: int) -> list[dict[str, object]]:
    plan = plan_session(PROTOCOL, f"SIM{number:02d}", number, seed)
    # 2 of the 5 repetitions per height and method, and the three demos: the
    # bands need every cell, not every repetition (keeps the test short).
    trials = [
        t for t in plan.trials if (t.kind == "trial" and t.repetition <= 2) or t.kind == "demo"
    ]
    rows = []
    with sim_bench(number=number, seed=seed) as bench:
        for trial in trials:
            rec = MemoryRecorder()
            if bench.monitor.stopped is not None:  # the simulated operator acknowledges
                bench.monitor.acknowledge(bench.monitor.stopped)
            result = bench.engine.run_attempt(trial, 1, bench.participant.entry, rec)
            settle_t = result.started_t
            ctrl = [(t, m) for t, m in rec.topic("/controller") if m["d_measured_m"] is not None]
            if ctrl:
                settle_t = ctrl[0][0] + trial.controller.settling_s
            d_after = [m["d_measured_m"] for t, m in ctrl if t >= settle_t]
            rows.append(
                {
                    "kind": trial.kind,
                    "condition": trial.condition,
                    "method": trial.method,
                    "height": trial.start_height_cm,
                    "outcome": result.outcome,
                    "stop": str(result.stop_reason),
                    "peak": result.peak_force_n,
                    "contacts": result.contacts,
                    "in_band": (sum(4 * CM <= d <= 6 * CM for d in d_after) / len(d_after))
                    if d_after and trial.method == "capacitive"
                    else None,
                    "err": result.tracking_error_mean_m,
                }
            )
    return rows


def _job(job: tuple[int, int]) -> list[dict[str, object]]:
    return _run_participant(*job)


@pytest.fixture(scope="module")
def all_rows() -> dict[int, list[dict[str, object]]]:
    """Every seed's 10 participants, run once for the whole module, in parallel
    processes (one per core, at most 2): each test reads the same rows."""
    jobs = [(n, seed) for seed in SEEDS for n in PARTICIPANTS]
    workers = min(2, os.cpu_count() or 1)
    if workers > 1:
        # spawn: a fresh interpreter per worker, never a fork of a process with threads
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            results = list(pool.map(_job, jobs))
    else:
        results = [_job(j) for j in jobs]
    out: dict[int, list[dict[str, object]]] = {seed: [] for seed in SEEDS}
    for (_, seed), r in zip(jobs, results, strict=True):
        out[seed] += r
    return out


@pytest.fixture(params=SEEDS)
def rows(
    request: pytest.FixtureRequest, all_rows: dict[int, list[dict[str, object]]]
) -> list[dict[str, object]]:
    return all_rows[request.param]


def _outcomes(rows, method, height) -> Counter[str]:
    cell = [
        r for r in rows if r["kind"] == "trial" and (r["method"], r["height"]) == (method, height)
    ]
    return Counter(str(r["outcome"]) for r in cell)


def test_open_loop_succeeds_from_5_and_10_cm(rows) -> None:
    for h in (5, 10):
        c = _outcomes(rows, "open_loop", h)
        assert c["success"] / c.total() >= 0.9, (h, c)


def test_open_loop_fails_from_15_mostly_caught_and_20_mostly_missed(rows) -> None:
    c15, c20 = _outcomes(rows, "open_loop", 15), _outcomes(rows, "open_loop", 20)
    assert c15["success"] / c15.total() <= 0.2, c15
    assert c15["caught"] > c15["missed"], c15
    assert c20["success"] / c20.total() <= 0.2, c20
    assert c20["missed"] > c20["caught"], c20


def test_capacitive_succeeds_from_every_height(rows) -> None:
    for h in (5, 10, 15, 20):
        c = _outcomes(rows, "capacitive", h)
        assert c["success"] / c.total() >= 0.9, (h, c)


def test_distance_stays_within_4_to_6_cm_after_settling(rows) -> None:
    static = [r["in_band"] for r in rows if r["kind"] == "trial" and r["in_band"] is not None]
    assert statistics.median(static) >= 0.8  # most of each trial
    assert sum(f >= 0.5 for f in static) / len(static) >= 0.9  # in most trials


def test_tracking_error_under_tilt_is_of_the_papers_order(rows) -> None:
    by_cond: dict[str, list[float]] = defaultdict(list)
    for r in rows:
        if r["kind"] == "demo" and r["err"] is not None:
            by_cond[str(r["condition"])].append(float(r["err"]))  # type: ignore[arg-type]
    for cond in ("tilt", "long-sleeve", "cardigan"):
        mean_cm = statistics.mean(by_cond[cond]) / CM
        assert 0.5 <= mean_cm <= 3.0, (cond, mean_cm)  # the paper: ~1.5 cm


def test_contacts_in_capacitive_trials_are_few_short_and_light(rows) -> None:
    cap = [r for r in rows if r["method"] == "capacitive"]
    contacts = [c for r in cap for c in r["contacts"]]  # type: ignore[attr-defined]
    assert len(contacts) <= 0.2 * len(cap)
    assert all(c.duration_s < 0.4 for c in contacts)
    assert all(c.peak_force_n < 5.0 for c in contacts)
    # force stops under capacitive control are rare (a narrow cardigan sleeve can still
    # catch on a fist now and then); the plate itself never presses hard
    stops = [r for r in cap if r["stop"] == "force_limit"]
    assert len(stops) <= 0.05 * len(cap), [(r["condition"], r["outcome"]) for r in stops]
