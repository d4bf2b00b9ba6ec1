"""Issue 4's crash test: SIGKILL a paced dry run at random moments, resume, repeat.

A real ``trialrunner dry-run`` process (then ``trialrunner resume`` processes) is
killed at least 10 times at random moments while it records. After every kill:
each finished attempt's MCAP reads with the stock ``mcap`` reader, the torn one
reads with ``inspect`` and its last write is at most about a second old. Finally
``resume`` completes the session, and the journal holds every planned trial
finished, with every interrupted attempt (and its file) kept.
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
from typing import Any

import pytest
from mcap.reader import make_reader

from trialrunner.cli import main
from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.journal import read_journal, replay
from trialrunner.recording.store import JOURNAL, MANIFEST

REPO = Path(__file__).resolve().parents[2]
PROTOCOL = REPO / "protocols" / "smoke.yaml"
RIG = REPO / "rigs" / "sim.yaml"
PACE = 20.0  # × real time: a smoke session takes a few seconds of wall time
KILLS = 10
FLUSH_S = 1.0  # the recorder's flush interval (wall and session time)
SLACK_S = 0.5  # process scheduling on a loaded 2-core machine


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "trialrunner", *args]


def _spawn(args: list[str], cwd: Path) -> subprocess.Popen[bytes]:
    # Its own process group, so the kill reaches any child it may start.
    return subprocess.Popen(
        args, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )


def _session_dir(out: Path) -> Path | None:
    found = sorted(out.glob(f"*/*/session-*/{MANIFEST}"))
    return found[0].parent if found else None


def _journal(out: Path) -> list[dict[str, Any]]:
    session = _session_dir(out)
    if session is None or not (session / JOURNAL).exists():
        return []
    return read_journal(session / JOURNAL)


def _max_attempts(session: Path) -> dict[int, int]:
    manifest = json.loads((session / MANIFEST).read_text())
    participant = manifest["participant"]
    plan = plan_session(
        load_protocol(PROTOCOL).protocol, participant["id"], participant["number"], manifest["seed"]
    )
    return {t.index: t.repeat.max_attempts for t in plan.trials}


def _wait_for_recording(
    proc: subprocess.Popen[bytes], out: Path, after: int, timeout_s: float = 30.0
) -> bool:
    """Wait until this process is recording an attempt it may interrupt: a
    ``trial_start`` beyond the first ``after`` journal entries, and not the trial's
    last allowed attempt (the repeat policy counts interrupted attempts, so killing
    a trial's last one would leave it unfinished by design). False if the process
    finished first."""
    deadline = time.monotonic() + timeout_s
    limits: dict[int, int] | None = None
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return False
        entries = _journal(out)
        current = replay(entries).in_progress
        if current is not None and any(e["event"] == "trial_start" for e in entries[after:]):
            session = _session_dir(out)
            assert session is not None
            limits = limits or _max_attempts(session)
            if current.attempt < limits[current.index]:
                return True
        time.sleep(0.02)
    raise AssertionError("the dry run never started recording")


def _kill(proc: subprocess.Popen[bytes]) -> float:
    os.killpg(proc.pid, signal.SIGKILL)
    killed_at = time.time()
    proc.wait()
    if proc.stderr is not None:
        proc.stderr.close()
    return killed_at


def _check_after_kill(session: Path, killed_at: float) -> int | None:
    """Finished attempts read with the stock reader; the torn one with inspect."""
    state = replay(read_journal(session / JOURNAL))
    for attempts in state.attempts.values():
        for attempt in attempts:
            if attempt.outcome == "interrupted" or attempt.file is None:
                continue
            with open(session / attempt.file, "rb") as f:
                summary = make_reader(f).get_summary()
            assert summary is not None and summary.statistics is not None
            assert summary.statistics.message_count > 0
    if state.in_progress is None or state.in_progress.file is None:
        return None
    torn = session / state.in_progress.file
    if not torn.exists():
        return None  # killed between journaling trial_start and opening the file
    assert main(["inspect", str(torn), "--json"]) == 0
    # The recorder writes at least once a second: what a kill loses is younger.
    assert killed_at - torn.stat().st_mtime <= FLUSH_S + SLACK_S
    return state.in_progress.index


@pytest.mark.slow
def test_sigkill_a_paced_dry_run_ten_times_then_resume_completes_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = random.Random(20180521)
    out = tmp_path / "runs"
    pace = str(PACE)
    first = _cli("dry-run", str(PROTOCOL), "--participant", "SIM01", "--rig", str(RIG),
                 "--pace", pace, "--out", str(out), "--json")  # fmt: skip
    kills, interrupted = 0, 0
    proc, seen = _spawn(first, REPO), 0
    while kills < KILLS:
        if not _wait_for_recording(proc, out, after=seen):
            break  # the session finished before this kill: nothing left to interrupt
        time.sleep(rng.uniform(0.05, 1.2))
        killed_at = _kill(proc)
        kills += 1
        session = _session_dir(out)
        assert session is not None
        if _check_after_kill(session, killed_at) is not None:
            interrupted += 1
        capsys.readouterr()
        seen = len(_journal(out))
        proc = _spawn(_cli("resume", str(session), "--pace", pace, "--json"), REPO)
    assert kills == KILLS, "the session ended before it was killed ten times"

    assert proc.wait(timeout=120) == 0, proc.stderr.read().decode() if proc.stderr else ""
    if proc.stderr is not None:
        proc.stderr.close()
    session = _session_dir(out)
    assert session is not None
    _final_checks(session, interrupted)


def _final_checks(session: Path, interrupted: int) -> None:
    manifest: dict[str, Any] = json.loads((session / MANIFEST).read_text())
    entries = read_journal(session / JOURNAL)
    state = replay(entries)
    assert state.ended and state.in_progress is None
    assert state.resumes == KILLS
    planned = {int(t["index"]) for t in manifest["plan"]}
    assert set(state.attempts) == planned
    kept = 0
    for index in sorted(planned):
        attempts = state.attempts[index]
        assert attempts[-1].outcome != "interrupted", index  # every trial finished
        assert [a.attempt for a in attempts] == list(range(1, len(attempts) + 1))
        for attempt in attempts:
            assert attempt.file is not None
            path = session / attempt.file
            if attempt.outcome == "interrupted":
                kept += path.exists()
                continue
            with open(path, "rb") as f:
                reader = make_reader(f)
                topics = {c.topic for _, c, _ in reader.iter_messages(topics=["/trial"])}
            assert topics == {"/trial"}
    assert kept == interrupted  # every interrupted attempt's partial file is still there
    finished = [e for e in entries if e["event"] == "trial_end" and e["outcome"] != "interrupted"]
    assert {e["index"] for e in finished} == planned
