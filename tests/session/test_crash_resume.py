"""Kill a real dry-run process at random moments; every byte that matters survives.

Each round starts `trialrunner dry-run` at real-time pace in a subprocess, SIGKILLs
it at a random moment, and checks: every finished attempt's MCAP reads with the
stock ``mcap`` reader; the torn attempt reads linearly (``inspect``) and lost at
most the last second; ``trialrunner resume`` then completes the session, and the
journal holds every planned trial finished, with the interrupted attempt kept.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from trialrunner.cli import main
from trialrunner.dryrun import WALL_ANCHOR_NS
from trialrunner.recording.journal import read_journal, replay
from trialrunner.recording.reader import file_info

REPO = Path(__file__).resolve().parents[2]
SMOKE = REPO / "protocols/smoke.yaml"
ROUNDS = 10
# Allowed loss: the recorder flushes at least once a second (of session and of wall
# time); scheduling and the kill itself add a little (wall s) on a loaded machine.
MAX_LOSS_S, SLACK_WALL_S = 1.0, 0.3


def _wait_for_session(out: Path, deadline: float) -> tuple[Path, float]:
    """The session folder and the wall time at which its clock started."""
    while time.monotonic() < deadline:
        for journal in out.glob("*/*/session-*/journal.jsonl"):
            if any(e["event"] == "session_start" for e in read_journal(journal)):
                return journal.parent, time.time()
        time.sleep(0.005)
    raise AssertionError("the dry run never started a session")


def _stock_read(path: Path) -> int:
    with path.open("rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def _one_round(tmp: Path, rng: random.Random, seed: int, pace: float) -> tuple[str, int]:
    out = tmp / f"round-{seed}"
    cmd = [sys.executable, "-m", "trialrunner", "dry-run", str(SMOKE), "--participants", "1",
           "--pace", str(pace), "--seed", str(seed), "--out", str(out), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        session, t0 = _wait_for_session(out, time.monotonic() + 30)
        time.sleep(rng.uniform(0.5, 8.0))
        killed_at = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == -signal.SIGKILL

    state = replay(read_journal(session / "journal.jsonl"))
    for index, attempts in state.attempts.items():
        for a in attempts:
            assert a.file is not None
            assert _stock_read(session / a.file) > 0, (index, a)
    torn = state.in_progress
    if torn is not None:
        assert torn.file is not None
        info = file_info(session / torn.file)
        if info["messages"]:
            last_t = (info["end_ns"] - WALL_ANCHOR_NS) / 1e9
            sim_t_at_kill = (killed_at - t0) * pace  # the paced clock runs with the wall
            assert sim_t_at_kill - last_t <= MAX_LOSS_S + SLACK_WALL_S * pace, (
                sim_t_at_kill,
                last_t,
            )

    assert main(["resume", str(session), "--json"]) == 0
    entries = read_journal(session / "journal.jsonl")
    final = replay(entries)
    manifest = json.loads((session / "session.json").read_text())
    planned = {t["index"] for t in manifest["plan"]}
    assert final.ended and final.in_progress is None
    assert set(final.attempts) == planned  # every planned trial finished …
    for index, attempts in final.attempts.items():
        assert attempts[-1].outcome != "interrupted", (index, attempts)
        assert len([a for a in attempts if a.outcome != "interrupted"]) >= 1
    if torn is not None:  # … and the interrupted attempt is kept, file and all
        kept = final.attempts[torn.index][torn.attempt - 1]
        assert (kept.attempt, kept.outcome, kept.stop_reason) == (
            torn.attempt,
            "interrupted",
            "interrupted",
        )
        assert (session / torn.file).exists()
    assert any(e["event"] == "resume" for e in entries)
    return ("torn" if torn is not None else "between trials"), len(entries)


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(tmp_path: Path) -> None:
    rng = random.Random(20181)
    # half at real time (the loss bound in wall seconds), half at 10× (kills land in
    # later trials too)
    kinds = [
        _one_round(tmp_path, rng, seed, 1.0 if seed % 2 else 10.0)[0] for seed in range(ROUNDS)
    ]
    assert kinds.count("torn") >= ROUNDS // 2  # most kills land inside an attempt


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
