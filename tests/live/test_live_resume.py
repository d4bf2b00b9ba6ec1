"""``trialrunner resume`` with ``--foxglove`` and ``--lsl``: an interrupted session's
live view and Lab Streaming Layer markers come back with it.

A two-trial dry run is cut as a crash would leave it (trial 2 started, never ended),
then resumed at pace 10 with both outputs, watched by a Foxglove client and a pylsl
marker inlet. Refusals (no pace for a dry run, a taken port) exit 2 and journal
nothing.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import pylsl
import pytest

from tests.live.conftest import LSL_CONFIG, end_process, read_lines, wait_for_live_port
from tests.live.fgclient import FoxgloveClient
from trialrunner.cli import main
from trialrunner.recording.reader import read_messages

REPO = Path(__file__).resolve().parents[2]
TWO = REPO / "tests/live/data/two-trials.yaml"
SOURCE = "trialrunner.live-two.SIM01"
DEADLINE_S = 90.0


def _interrupted_session(tmp: Path) -> Path:
    """A dry run of two trials, its journal cut after trial 2's start (a crash)."""
    out = tmp / "runs"
    assert main(["dry-run", str(TWO), "--participant", "SIM01", "--out", str(out), "--json"]) == 0
    session = next(out.glob("*/*/session-*"))
    journal = session / "journal.jsonl"
    lines = journal.read_text().splitlines()
    starts = [i for i, line in enumerate(lines) if json.loads(line)["event"] == "trial_start"]
    journal.write_text("\n".join(lines[: starts[1] + 1]) + "\n")
    return session


def _resume(session: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "trialrunner", "resume", str(session), *args]
    return subprocess.Popen(
        cmd,
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO), **(env or {})},
        text=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def test_a_resumed_dry_run_serves_foxglove_and_lsl_again(tmp_path: Path) -> None:
    session = _interrupted_session(tmp_path)
    cfg = tmp_path / "lsl_api.cfg"
    cfg.write_text(LSL_CONFIG)  # the same loopback-only LSL as this process
    proc = _resume(session, "--pace", "10", "--foxglove", "127.0.0.1:0", "--lsl", "--json",
                   env={"LSLAPICFG": str(cfg)})  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=read_lines, args=(proc.stderr, lines), daemon=True)
    reader.start()
    poses: list[dict[str, Any]] = []
    markers: list[dict[str, Any]] = []
    try:
        with FoxgloveClient.connect(wait_for_live_port(lines, proc, DEADLINE_S)) as client:
            assert client.wait_for(lambda: "/ee_pose" in client.topics(), DEADLINE_S)
            client.subscribe("/ee_pose")
            found = pylsl.resolve_bypred(
                f"name='trialrunner.events' and starts-with(source_id,'{SOURCE}')", 1, DEADLINE_S
            )
            assert found, "no LSL marker stream from the resumed session"
            inlet = pylsl.StreamInlet(found[0], max_buflen=360)
            inlet.open_stream(timeout=DEADLINE_S)  # the run waits for this recorder
            deadline = time.monotonic() + DEADLINE_S
            while proc.poll() is None and time.monotonic() < deadline and not client.closed:
                client.pump(0.2)
                while (sample := inlet.pull_sample(timeout=0.0)[0]) is not None:
                    markers.append(json.loads(sample[0]))
            client.pump(0.5)
            while (sample := inlet.pull_sample(timeout=0.0)[0]) is not None:
                markers.append(json.loads(sample[0]))
            poses = [m.json() for m in client.received("/ee_pose")]
        assert proc.wait(timeout=30) == 0, "\n".join(lines)
    finally:
        end_process(proc, reader)
    # trial 2 was run again as attempt 2, and both outputs carried it
    assert (session / "trial-002-a2.mcap").exists()
    trials = [(m["event"], m["index"], m["attempt"]) for m in markers
              if m["event"].startswith("trial_")]  # fmt: skip
    assert trials == [("trial_start", 2, 2), ("trial_end", 2, 2)], markers
    recorded = [m for _, _, m in read_messages(session / "trial-002-a2.mcap", ["/ee_pose"])]
    assert len(poses) >= 0.9 * len(recorded) > 0
    # the resumed attempt's own messages, as recorded
    recorded_text = {json.dumps(m, sort_keys=True) for m in recorded}
    assert all(json.dumps(p, sort_keys=True) in recorded_text for p in poses)


def test_a_dry_run_resumed_live_needs_a_pace_and_journals_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    session = _interrupted_session(tmp_path)
    journal = (session / "journal.jsonl").read_bytes()
    capsys.readouterr()
    assert main(["resume", str(session), "--lsl"]) == 2
    err = capsys.readouterr().err
    assert "--lsl: a live dry run runs at a watchable pace" in err and "Traceback" not in err
    assert (session / "journal.jsonl").read_bytes() == journal
    assert main(["resume", str(session), "--json"]) == 0  # and the session is not locked


def test_a_taken_port_on_resume_exits_2_and_journals_nothing(tmp_path: Path) -> None:
    session = _interrupted_session(tmp_path)
    journal = (session / "journal.jsonl").read_bytes()
    files = sorted(p.name for p in session.iterdir())
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        proc = _resume(session, "--pace", "10", "--foxglove", f"127.0.0.1:{port}")
        _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2, err
    assert re.search(rf"--foxglove 127\.0\.0\.1:{port}: cannot serve", err)
    assert "Traceback" not in err
    assert (session / "journal.jsonl").read_bytes() == journal
    assert sorted(p.name for p in session.iterdir()) == files
