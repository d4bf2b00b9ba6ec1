"""A sweep rehearses a measure's analysis: the answers asked after each trial are
columns of the table, drawn from the protocol's response model."""

from __future__ import annotations

import csv
from pathlib import Path

from trialrunner.sweep.model import Power
from trialrunner.sweep.power import eligible

from .conftest import DATA, RIG, run_local, write


def test_the_rating_after_each_trial_is_a_column_from_the_response_model(tmp_path: Path) -> None:
    sweep = write(tmp_path / "rated.yaml", (
        f"format: trialrunner.sweep/1\nid: rated\nprotocol: {DATA / 'tiny-rated.yaml'}\n"
        f"rig: {RIG}\nparticipants: 2\nseed: 1\nrecord: none\n"
        "axes:\n  - {protocol: controller.kp, values: [0.3]}\n"
    ))  # fmt: skip
    outcome = run_local(sweep, tmp_path / "out")
    root = next(p.parent for p in outcome.files if p.name == "table.csv")
    with (root / "table.csv").open(encoding="utf-8", newline="") as f:
        rows = list(csv.DictReader(f))
    trials = [r for r in rows if r["kind"] == "trial" and r["final"] == "true"]
    assert len(trials) == 4  # 2 participants × 2 trials
    # comfort = 2 + 0.5 × d_desired_cm, no noise: 4 at 4 cm, 5 at 6 cm
    by_order = sorted((r["participant"], r["index"], float(r["comfort"])) for r in trials)
    assert sorted({c for *_, c in by_order}) == [4.0, 5.0]
    assert all(c in (4.0, 5.0) for *_, c in by_order)
    assert "`comfort`" in (root / "columns.md").read_text(encoding="utf-8")
    # and the power analysis reads it like any other column
    spec = Power(outcome="comfort", between="kind", levels=("trial", "demo"), participants=[2])
    table = [dict(r, final=True, recorded=True, comfort=float(r["comfort"])) for r in trials]
    assert {v for _r, v, _arm in eligible(table, spec)} == {4.0, 5.0}
