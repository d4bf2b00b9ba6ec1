"""A small seeded campaign in CI: zero violations; resumable; a killed session resumes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trialrunner.campaign.draw import SessionSpec
from trialrunner.campaign.runner import RESULTS, read_results
from trialrunner.campaign.session import run_session
from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"
SIM = REPO / "rigs/sim.yaml"


def _campaign(tmp_path: Path, sessions: int, extra: str = "") -> Path:
    path = tmp_path / "ci.yaml"
    path.write_text(
        "format: trialrunner.campaign/1\n"
        f"protocol: {SMOKE}\nrig: {SIM}\nsessions: {sessions}\nseed: 24\n"
        "participants: 5\nat_s: [5, 120]\n" + extra,
        encoding="utf-8",
    )
    return path


def test_a_small_seeded_campaign_has_no_violations_and_resumes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    campaign, out = _campaign(tmp_path, 20), tmp_path / "out"
    # the first 12 sessions, then the campaign again: only the other 8 run
    assert main(["campaign", str(campaign), "--out", str(out), "--sessions", "12",
                 "--workers", "2", "--json"]) == 0  # fmt: skip
    first = read_results(out)
    assert [r["number"] for r in first] == list(range(1, 13))
    assert main(["campaign", str(campaign), "--out", str(out), "--workers", "2", "--json"]) == 0
    rows = read_results(out)
    assert [r["number"] for r in rows] == list(range(1, 21))
    assert rows[:12] == first  # not run again
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["violations"] == [] and report["sessions"] == 20
    assert all(not r["violations"] for r in rows)
    kinds = {t["kind"] for t in report["table"]}
    assert len(kinds) >= 8  # the draw spreads over the kinds
    halted = [f for r in rows for f in r["fault_checks"] if f["halted"] and f["window_s"]]
    assert halted and all(f["delay_s"] <= f["window_s"] + 0.011 for f in halted)
    assert (out / RESULTS).read_text().count("\n") == 20


@pytest.mark.parametrize(("fault", "first_exit"), [("40 session kill", -9),
                                                   ("40 session interrupt", 130)])  # fmt: skip
def test_a_killed_or_interrupted_session_resumes_and_completes(
    tmp_path: Path, fault: str, first_exit: int
) -> None:
    spec = SessionSpec(1, 2, 7, (fault,), SMOKE, SIM, tmp_path)
    row = run_session(spec)
    assert row["exit_codes"] == [first_exit, 0]
    assert row["resumed"] and row["complete"] and row["violations"] == []
    journal = (tmp_path / row["folder"] / "journal.jsonl").read_text()
    assert '"outcome":"interrupted"' in journal.replace(" ", "")  # the torn attempt, closed


def test_a_session_whose_halt_fails_ends_resumably_and_is_not_acknowledged_by_software(
    tmp_path: Path,
) -> None:
    spec = SessionSpec(1, 2, 7, ("40 rosbridge refuse 1", "40.05 ati-rdt spike 40"), SMOKE,
                       SIM, tmp_path)  # fmt: skip
    row = run_session(spec)
    assert row["exit_codes"] == [1, 0]  # ended at halt_failed; a person resumed it
    assert row["violations"] == []
    text = (tmp_path / row["folder"] / "journal.jsonl").read_text()
    entries = [json.loads(line) for line in text.splitlines()]
    assert any(e.get("stop_reason") == "halt_failed" for e in entries)
    acks = [e for e in entries if e.get("kind") == "stop_acknowledged"]
    assert acks and all(e["stop_reason"] != "halt_failed" for e in acks)


def test_a_bad_campaign_file_is_located_and_nothing_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = _campaign(tmp_path, 3, "faults:\n  - kind: ati-rdt melt\n")
    out = tmp_path / "out"
    assert main(["campaign", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:9:" in err and "unknown fault kind 'ati-rdt melt'" in err
    assert not out.exists()


def test_the_shipped_campaign_loads_and_its_schema_is_current(tmp_path: Path) -> None:
    from trialrunner.campaign.model import load_campaign, write_schema

    campaign = load_campaign(REPO / "campaigns/smoke-faults.yaml")
    assert campaign.protocol.samefile(SMOKE)
    assert campaign.sessions == 1000
    write_schema(tmp_path / "schema.json")
    assert (tmp_path / "schema.json").read_text() == (
        REPO / "docs/campaign.schema.json"
    ).read_text()


def test_robot_recovery_waits_for_fresh_state_after_a_silent_state_topic(tmp_path: Path) -> None:
    # found by the first campaign: the recovery returned at once and the next attempt
    # started from a pose 0.52 s old (issue 22, item 4)
    row = run_session(SessionSpec(1, 2, 7, ("40 rosbridge silence 2",), SMOKE, SIM, tmp_path))
    assert row["violations"] == [] and row["complete"]
    text = (tmp_path / row["folder"] / "journal.jsonl").read_text()
    waited = [json.loads(line)["waited_s"] for line in text.splitlines()
              if '"device_recovered"' in line]  # fmt: skip
    assert waited and min(waited) >= 3.0  # the 1.5 s of silence left, then 2 s of fresh state


def test_a_dry_run_that_ends_early_exits_1_and_says_how_to_resume(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "runs"
    code = main(["dry-run", str(SMOKE), "--participant", "SIM02", "--out", str(out), "--json",
                 "--fault", "20 touchboard disconnect 100"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 1
    assert "did not run its plan" in err and "trialrunner resume" in err
