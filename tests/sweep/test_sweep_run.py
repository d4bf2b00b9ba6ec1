"""Running sweeps: the table, resume, record modes, executors giving the same rows."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from trialrunner.analysis.summary import summarize_sessions
from trialrunner.cli import main
from trialrunner.modes.sweep import Task, run_task
from trialrunner.sweep import executors
from trialrunner.sweep.model import load_sweep
from trialrunner.sweep.runner import Outcome, prepare
from trialrunner.sweep.table import ATTEMPT_COLUMNS, TRACKING

from .conftest import KP_AXIS, RIG, run_local, sweep_text, write

ATTEMPTS_PER_SESSION = 3  # tiny.yaml: two trials and one demo, none repeated here


def _csv(out: Path) -> list[str]:
    return (out / "table.csv").read_text().splitlines()


def test_one_row_per_point_participant_attempt(local_run: tuple[Path, Outcome]) -> None:
    _, outcome = local_run
    rows = pq.read_table(outcome.out / "table.parquet").to_pylist()
    assert outcome.points_done == 2 and not outcome.failed
    assert len(rows) == 2 * 2 * ATTEMPTS_PER_SESSION == outcome.rows
    assert list(rows[0]) == ["point", "controller.kp", "replicate", "seed", "participant",
                             "dropped_out_before", *ATTEMPT_COLUMNS]  # fmt: skip
    assert {(r["replicate"], r["seed"]) for r in rows} == {(1, 3)}  # every row has its seed
    assert all(r["tracking_error_mean_cm"] is None for r in rows if r["law"] != "capacitive_pd")
    columns = (outcome.out / "columns.md").read_text()
    assert all(f"| `{c}` |" in columns for c in rows[0])  # the data dictionary
    keys = [(r["point"], r["participant"], r["index"], r["attempt"]) for r in rows]
    assert keys == sorted(keys) and len(set(keys)) == len(keys)
    assert {(r["point"], r["controller.kp"]) for r in rows} == {(1, 0.1), (2, 0.3)}
    # the axis reaches the controller: capacitive tracking differs between the gains
    track = {r["controller.kp"]: r["tracking_error_mean_cm"] for r in rows
             if r["participant"] == "SIM01" and r["block"] == "trials"
             and r["method"] == "capacitive"}  # fmt: skip
    assert track[0.1] != track[0.3]
    # the same simulated people at both points: open loop does not use kp
    open_loop = {(r["participant"], r["point"]): r["peak_force_n"] for r in rows
                 if r["method"] == "open_loop"}  # fmt: skip
    assert open_loop[("SIM01", 1)] == open_loop[("SIM01", 2)]
    assert len(_csv(outcome.out)) == len(rows) + 1
    point = json.loads((outcome.out / "points/point-0001.json").read_text())
    assert set(point["participants"][0]["attempts"][0]) == set(ATTEMPT_COLUMNS)  # none: slim
    summary = (outcome.out / "summary.md").read_text()
    assert "Wilson score 95 % interval" in summary and "| 0.1 | capacitive |" in summary
    assert (outcome.out / "figures/controller.kp.png").stat().st_size > 10_000


def test_rerun_skips_finished_points_and_an_interrupted_point_runs_again(
    local_run: tuple[Path, Outcome], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep, first = local_run
    out = tmp_path / "copy"
    shutil.copytree(first.out, out)
    before = _csv(out)
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "2", "--json"]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert (doc["finished"], doc["skipped"]) == (2, 2)
    assert "sweep: 2/2 points (2 from an earlier run)" in captured.err  # plain progress lines
    # point 2 was in flight: no result file, a partial session folder
    (out / "points/point-0002.json").unlink()
    (out / "sessions/point-0002/tiny").mkdir(parents=True)
    (out / "table.csv").unlink()
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert (doc["finished"], doc["skipped"]) == (2, 1)
    assert not (out / "sessions/point-0002").exists()
    assert _csv(out) == before


def test_a_changed_sweep_is_not_mixed_into_old_results(
    local_run: tuple[Path, Outcome], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    _, first = local_run
    other = write(tmp_path / "other.yaml", sweep_text("{protocol: controller.kp, values: [0.2]}"))
    assert main(["sweep", str(other), "--out", str(first.out)]) == 2
    assert "holds another sweep's results" in capsys.readouterr().err


def test_full_recordings_in_two_processes_give_the_same_table_and_summarize_agrees(
    local_run: tuple[Path, Outcome], tmp_path: Path
) -> None:
    _, none = local_run
    full_sweep = write(tmp_path / "full.yaml", sweep_text(KP_AXIS, record="full"))
    full = run_local(full_sweep, tmp_path / "out", workers=2)
    assert _csv(full.out) == _csv(none.out)  # record mode and process count change nothing
    rows = pq.read_table(full.out / "table.parquet").to_pylist()
    point2 = [r for r in rows if r["point"] == 2]
    doc = summarize_sessions([full.out / "sessions/point-0002"], workers=1)
    trials = sorted(doc["trials"], key=lambda t: (t["participant"], t["index"], t["attempt"]))
    assert len(trials) == len(point2) == 2 * ATTEMPTS_PER_SESSION
    for t, r in zip(trials, point2, strict=True):
        assert t["participant"] == r["participant"]
        for key in ATTEMPT_COLUMNS:
            assert _tabled(t, key) == r[key], key
    point = json.loads((full.out / "points/point-0001.json").read_text())
    assert "contacts" in point["participants"][0]["attempts"][0]  # full entries kept


def _tabled(entry: dict[str, Any], key: str) -> Any:
    """What the table holds for a summary field: no tracking error without a set point."""
    if key in TRACKING and entry["law"] != "capacitive_pd":
        return None
    return entry[key]


def test_a_killed_sweep_loses_only_the_point_in_flight(
    local_run: tuple[Path, Outcome], tmp_path: Path
) -> None:
    sweep, first = local_run
    out = tmp_path / "killed"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1"]
    code = f"import sys; from trialrunner.cli import main; sys.exit(main({argv!r}))"
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out / "points/point-0001.json").exists() and time.monotonic() < deadline:
            assert proc.poll() is None, "the sweep ended before it could be killed"
            time.sleep(0.01)
        proc.send_signal(signal.SIGKILL)  # no clean-up at all: a power cut
    finally:
        proc.wait()
    assert (out / "points/point-0001.json").exists()
    assert not (out / "points/point-0002.json").exists()  # was in flight
    assert not (out / "table.csv").exists()
    again = run_local(sweep, out)
    assert (again.skipped, again.points_done) == (1, 2)
    assert _csv(out) == _csv(first.out)


def test_a_simulation_constant_reaches_the_simulated_world(
    local_run: tuple[Path, Outcome],
) -> None:
    sweep, first = local_run
    point = prepare(load_sweep(sweep)).points[1]  # kp 0.3
    task = Task(point.index, 1, 3, point.protocol.text, str(point.protocol.path),
                RIG.read_text(), str(RIG), sim=(("sensing.noise_counts", 4.0),))  # fmt: skip
    noisy = {(e["index"], e["attempt"]): e for e in run_task(task)["attempts"]}
    rows = [r for r in pq.read_table(first.out / "table.parquet").to_pylist()
            if r["point"] == 2 and r["participant"] == "SIM01"]  # fmt: skip
    assert len(rows) == len(noisy)
    for r in rows:
        e = noisy[(r["index"], r["attempt"])]
        if r["law"] == "capacitive_pd":  # the PD law reads the noisier sensor
            assert e["tracking_error_mean_cm"] != r["tracking_error_mean_cm"]


def test_a_point_participant_is_the_dry_run_of_that_points_protocol(
    local_run: tuple[Path, Outcome], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    sweep, first = local_run
    point = prepare(load_sweep(sweep)).points[1]
    protocol = write(tmp_path / "point2.yaml", point.protocol.text)
    out = str(tmp_path / "dry")
    argv = ["dry-run", str(protocol), "--participant", "SIM02", "--seed", "3",
            "--rig", str(RIG), "--out", out, "--json", "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    trials = json.loads(capsys.readouterr().out)["trials"]
    rows = [r for r in pq.read_table(first.out / "table.parquet").to_pylist()
            if r["point"] == 2 and r["participant"] == "SIM02"]  # fmt: skip
    assert len(trials) == len(rows) == ATTEMPTS_PER_SESSION
    for t, r in zip(sorted(trials, key=lambda t: (t["index"], t["attempt"])), rows, strict=True):
        assert {k: _tabled(t, k) for k in ATTEMPT_COLUMNS} == {k: r[k] for k in ATTEMPT_COLUMNS}


def test_a_failing_point_is_reported_kept_unfinished_and_retried(
    local_run: tuple[Path, Outcome], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sweep, first = local_run
    out = tmp_path / "failing"
    shutil.copytree(first.out, out)
    (out / "points/point-0002.json").unlink()
    real = executors.run_task

    def disk_full_at_point_2(task: Task) -> dict[str, object]:
        if task.point == 2 and task.number == 2:
            raise OSError(28, "No space left on device")
        return real(task)

    monkeypatch.setattr(executors, "run_task", disk_full_at_point_2)
    failed = run_local(sweep, out)
    assert failed.failed == {2: "OSError: [Errno 28] No space left on device"}
    assert not (out / "points/point-0002.json").exists()
    assert {r.split(",")[0] for r in _csv(out)[1:]} == {"1"}  # the table holds what finished
    assert "1 failed: rerun to retry" in (out / "summary.md").read_text()
    monkeypatch.setattr(executors, "run_task", real)
    again = run_local(sweep, out)
    assert not again.failed and _csv(out) == _csv(first.out)
