"""The F/T's untared offset is no force on anyone, in every mode's first attempt.

The simulated ATI Mini45 reads several newtons at rest (its offset since its last
bias, as a real one does). Before the first tare of a session the monitor used to
check that raw value: a study with a 2 N limit stopped every trial at its first
sample, 0.01 s in, and never moved the arm.
"""

from __future__ import annotations

import json
from pathlib import Path

import yaml

from trialrunner.modes.dry_run import DryRunJob, run_participant

REPO = Path(__file__).resolve().parents[2]


def _low_limit_files(tmp_path: Path) -> tuple[Path, Path]:
    rig = yaml.safe_load((REPO / "rigs" / "sim.yaml").read_text(encoding="utf-8"))
    rig["limits"]["force_limit_n"] = 2
    protocol = yaml.safe_load((REPO / "protocols" / "smoke.yaml").read_text(encoding="utf-8"))
    protocol.setdefault("safety", {})["force_limit_n"] = 2
    rig_path, protocol_path = tmp_path / "rig.yaml", tmp_path / "protocol.yaml"
    rig_path.write_text(yaml.safe_dump(rig), encoding="utf-8")
    protocol_path.write_text(yaml.safe_dump(protocol, sort_keys=False), encoding="utf-8")
    return rig_path, protocol_path


def test_a_2_n_study_runs_its_first_trial_past_the_sensor_offset(tmp_path: Path) -> None:
    rig, protocol = _low_limit_files(tmp_path)
    folder = run_participant(DryRunJob(protocol, rig, tmp_path / "out", 1, 0))
    lines = (folder / "journal.jsonl").read_text(encoding="utf-8").splitlines()
    journal = [json.loads(line) for line in lines]
    start = next(e for e in journal if e["event"] == "trial_start")
    end = next(e for e in journal if e["event"] == "trial_end")
    # the arm was tared, moved and dressed: seconds, not one sample
    assert (end["time_ns"] - start["time_ns"]) / 1e9 > 5.0
    ft = _first_ft(folder / end["file"])
    raw = ft["raw"]
    assert abs(raw["fz"]) + abs(raw["fx"]) + abs(raw["fy"]) > 2.0  # the offset is there…
    assert abs(ft["fz"]) < 0.5  # …and counts as no force


def _first_ft(path: Path) -> dict[str, dict[str, float]]:
    from mcap.reader import make_reader

    with path.open("rb") as f:
        for _schema, _channel, message in make_reader(f).iter_messages(topics=["/ft"]):
            return json.loads(message.data)
    raise AssertionError(f"{path}: no /ft")
