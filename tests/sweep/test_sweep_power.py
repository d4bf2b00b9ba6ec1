"""Power by simulation: replicates, one analysis per simulated study with
participant-clustered intervals, and the power curve a sweep writes (tiny design)."""

from __future__ import annotations

import csv
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from trialrunner.errors import InputError
from trialrunner.sweep.model import Power, load_sweep
from trialrunner.sweep.power import analyse, curve, eligible, studies
from trialrunner.sweep.runner import prepare, replicate_seed
from trialrunner.sweep.table import Row

from .conftest import KP_AXIS, run_local, sweep_text, write


def _rows(values: dict[str, tuple[list[int], list[int]]], replicate: int = 1) -> list[Row]:
    """Rows of one study: per participant, success at open_loop and at capacitive."""
    out: list[Row] = []
    for who, (ol, cap) in values.items():
        for method, outcomes in (("open_loop", ol), ("capacitive", cap)):
            out += [{"point": 1, "replicate": replicate, "participant": who, "final": True,
                     "recorded": True, "kind": "trial", "method": method,
                     "success": bool(s)} for s in outcomes]  # fmt: skip
    return out


SPEC = Power(between="method", levels=("open_loop", "capacitive"), participants=[2, 4],
             where={"kind": "trial"})  # fmt: skip


@pytest.mark.parametrize("test", ["gee", "bootstrap"])
def test_a_clear_effect_is_detected_and_no_effect_is_not(test: str) -> None:
    spec = SPEC.model_copy(update={"test": test})
    clear = _rows({f"SIM0{i}": ([0, 0, 1, 0], [1, 1, 1, 1]) for i in range(1, 7)})
    est, lo, hi, n = analyse(eligible(clear, spec), spec, seed=1)
    assert est == pytest.approx(0.75) and n == 6
    assert lo is not None and lo > 0
    # half the participants do better with one method, half with the other
    mixed = {f"SIM0{i}": ([i % 2, i % 2], [1 - i % 2, 1 - i % 2]) for i in range(1, 7)}
    est, lo, hi, _ = analyse(eligible(_rows(mixed), spec), spec, seed=1)
    assert est == pytest.approx(0.0)
    assert lo is not None and hi is not None and lo < 0 < hi
    same = {f"SIM0{i}": ([i % 2, 1 - i % 2], [1 - i % 2, i % 2]) for i in range(1, 7)}
    results = studies(_rows(same), spec.model_copy(update={"participants": [6]}), seed=1)
    assert [s.detected for s in results] == [False]  # a zero effect, zero spread


def test_the_interval_is_clustered_by_participant() -> None:
    """The same 48 attempts: from 12 participants of 4 each (who differ among themselves)
    the clustered interval is wider than if every attempt were its own person."""
    people = {f"SIM{i:02d}": ([i % 3 == 0] * 2, [i % 2 == 0] * 2) for i in range(1, 13)}
    clustered = _rows({k: ([int(x) for x in a], [int(x) for x in b])
                       for k, (a, b) in people.items()})  # fmt: skip
    alone = [dict(r, participant=f"SIM{k + 1:02d}") for k, r in enumerate(clustered)]
    spec = SPEC.model_copy(update={"participants": [12, 48]})
    _, lo_c, hi_c, _ = analyse(eligible(clustered, spec), spec, seed=1)
    _, lo_a, hi_a, _ = analyse(eligible(alone, spec), spec, seed=1)
    assert lo_c is not None and hi_c is not None and lo_a is not None and hi_a is not None
    assert hi_c - lo_c > 1.2 * (hi_a - lo_a)


def test_a_study_is_its_first_n_participants_and_power_counts_studies() -> None:
    table: list[Row] = []
    for rep in (1, 2, 3):  # in replicate 3, SIM03 and SIM04 carry the effect alone
        big = rep < 3
        table += _rows({"SIM01": ([0, 0], [1, 1] if big else [0, 0]),
                        "SIM02": ([0, 1], [1, 1] if big else [0, 1]),
                        "SIM03": ([0, 0], [1, 1]), "SIM04": ([0, 0], [1, 1])}, rep)  # fmt: skip
    results = studies(table, SPEC, seed=0)
    assert {(s.replicate, s.participants): s.attempts for s in results}[(3, 2)] == 8
    est = {(s.replicate, s.participants): s.estimate for s in results}
    assert est[(3, 2)] == pytest.approx(0.0) and est[(3, 4)] == pytest.approx(0.5)
    by = {(s.replicate, s.participants): s.detected for s in results}
    assert by[(1, 4)] and by[(2, 4)] and not by[(3, 2)]
    rows = {r.participants: r for r in curve(results)}
    assert (rows[2].studies, rows[4].studies) == (3, 3)
    assert rows[2].detected == sum(by[(r, 2)] for r in (1, 2, 3)) < 3
    assert rows[4].detected == 2 and rows[4].power_low < 2 / 3 < rows[4].power_high


def test_power_needs_replicates_and_enough_participants(tmp_path: Path) -> None:
    block = ("power: {between: method, levels: [open_loop, capacitive], "
             "participants: [2, 3]}\n")  # fmt: skip
    sweep = write(tmp_path / "p.yaml", sweep_text(KP_AXIS, extra=block))
    with pytest.raises(InputError) as exc:
        load_sweep(sweep)
    text = str(exc.value)
    assert "power needs replicates" in text and "a study of 3 needs participants ≥ 3" in text


def test_replicate_one_is_the_sweeps_seed_and_the_others_differ() -> None:
    assert replicate_seed(3, 1) == 3
    assert len({replicate_seed(3, r) for r in range(1, 20)}) == 19


def test_a_replicated_sweep_writes_the_power_curve(tmp_path: Path) -> None:
    """2 replicates × 2 participants of the tiny protocol: every row carries its
    replicate and seed, and the power files agree with the rows."""
    block = (
        "replicates: 2\npower: {between: method, levels: [open_loop, capacitive], "
        "where: {kind: trial}, participants: [2], test: bootstrap, resamples: 200}\n"
    )
    axis = "{protocol: controller.kp, values: [0.3]}"
    sweep = write(tmp_path / "p.yaml", sweep_text(axis, extra=block))
    outcome = run_local(sweep, tmp_path / "out")
    assert not outcome.failed
    rows = pq.read_table(tmp_path / "out/table.parquet").to_pylist()
    seeds = {r["replicate"]: r["seed"] for r in rows}
    assert seeds == {1: 3, 2: replicate_seed(3, 2)}
    assert {(r["replicate"], r["participant"]) for r in rows} == {
        (rep, p) for rep in (1, 2) for p in ("SIM01", "SIM02")
    }
    with open(tmp_path / "out/studies.csv", newline="") as f:
        found = list(csv.DictReader(f))
    assert [(s["replicate"], s["participants"]) for s in found] == [("1", "2"), ("2", "2")]
    with open(tmp_path / "out/power.csv", newline="") as f:
        (row,) = list(csv.DictReader(f))
    detected = sum(s["detected"] == "True" for s in found)
    assert int(row["detected"]) == detected and int(row["studies"]) == 2
    summary = (tmp_path / "out/summary.md").read_text()
    assert "## Power" in summary and (tmp_path / "out/figures/power.png").stat().st_size > 0
    assert len(prepare(load_sweep(sweep)).points) == 1
    assert [r["studies"] for r in outcome.power] == [2]  # and in the result
