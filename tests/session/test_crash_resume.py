"""Resume refuses what it cannot continue safely.

(The SIGKILL-and-resume test of a real process is tests/recording/test_kill_resume.py.)
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import pytest

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"


def test_resume_refuses_a_changed_protocol(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    protocol = tmp_path / "smoke.yaml"
    protocol.write_text(SMOKE.read_text())
    out = tmp_path / "runs"
    # a session that is interrupted right away: journal a start, then stop
    assert main(["dry-run", str(protocol), "--participants", "1", "--out", str(out), "--json"]) == 0
    session = next(out.glob("*/*/session-*"))
    lines = (session / "journal.jsonl").read_text().splitlines()
    (session / "journal.jsonl").write_text("\n".join(lines[:-1]) + "\n")  # drop session_end
    capsys.readouterr()
    protocol.write_text(
        SMOKE.read_text().replace("start_heights_cm: [5, 15]", "start_heights_cm: [5, 10]")
    )
    before = sorted(p.name for p in session.iterdir())
    assert main(["resume", str(session)]) == 2
    err = capsys.readouterr().err
    assert "protocol changed" in err and "Traceback" not in err
    assert sorted(p.name for p in session.iterdir()) == before  # nothing written
    assert os.path.getsize(session / "journal.jsonl") > 0


def test_resume_refuses_a_complete_session_and_a_non_session(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "runs"
    assert main(["dry-run", str(SMOKE), "--participants", "1", "--out", str(out), "--json"]) == 0
    session = next(out.glob("*/*/session-*"))
    journal = (session / "journal.jsonl").read_bytes()
    capsys.readouterr()
    assert main(["resume", str(session)]) == 2
    assert "complete" in capsys.readouterr().err
    assert (session / "journal.jsonl").read_bytes() == journal  # nothing appended
    assert main(["resume", str(tmp_path)]) == 2
    assert "not a session folder" in capsys.readouterr().err


def test_interrupted_attempts_do_not_use_up_the_repeat_policy() -> None:
    from trialrunner.inputs.loader import load_protocol
    from trialrunner.inputs.protocol.plan import plan_session
    from trialrunner.recording.journal import Attempt
    from trialrunner.session.session import needs_attempt

    plan = plan_session(load_protocol(SMOKE).protocol, "SIM01", 1, seed=0)
    trial = plan.trials[0]  # repeat: when [aborted, fault, interrupted], max_attempts 3
    crash = Attempt(1, "interrupted", "interrupted", "f")
    fault = Attempt(1, "fault", "stale_ft", "f")
    ok = Attempt(1, "success", "completed", "f")
    assert needs_attempt(trial, [crash, crash, crash])  # three crashes: still to do
    assert needs_attempt(trial, [fault, crash, fault])  # two counted attempts of three
    assert not needs_attempt(trial, [fault, fault, fault])  # the protocol's limit
    assert not needs_attempt(trial, [crash, ok])
    # an interruption is no result, whatever the protocol's repeat.when lists
    narrow = replace(trial, repeat=trial.repeat.model_copy(update={"when": ["fault"]}))
    cut = Attempt(1, "interrupted", "operator", "f")  # Ctrl-C while moving
    assert needs_attempt(narrow, [cut]) and needs_attempt(narrow, [fault, crash])
    assert not needs_attempt(narrow, [Attempt(1, "aborted", "operator", "f")])
