"""Long commands say how far they are (issue 13): a bar on a terminal, plain lines
otherwise, a summary at the end; a dry run interrupted with Ctrl-C says where its
sessions are and how to finish them."""

from __future__ import annotations

import io
import os
import re
import sys
import time
from pathlib import Path

import pexpect
import pytest
from rich.console import Console

from tests.analysis.sessionfix import Attempt, spec, write_session
from trialrunner.cli import main
from trialrunner.cli.progress import Reporter

REPO = Path(__file__).resolve().parents[2]


def test_off_a_terminal_progress_is_periodic_plain_lines() -> None:
    out = io.StringIO()
    console = Console(file=out, width=100)
    with Reporter("export", 3, "recordings", console=console, period_s=0.0) as r:
        for done in (1, 2, 3):
            r.update(done)
    lines = out.getvalue().splitlines()
    assert lines[0] == "export: 0 of 3 recordings ..."
    assert lines[1].startswith("export: 1 of 3 recordings (33 %), ")
    assert lines[-1].startswith("export: 3 of 3 recordings (100 %)") and "done" in lines[-1]
    assert "\x1b" not in out.getvalue()


def test_off_a_terminal_a_total_learned_late_is_said_at_once() -> None:
    out = io.StringIO()
    console = Console(file=out, width=100)
    with Reporter("export", 0, "recordings", console=console, period_s=3600.0) as r:
        r.update(0, 530)  # the export counts its recordings after the first line
        r.update(1, 530)  # within the period: no line
    lines = out.getvalue().splitlines()
    assert lines[:2] == ["export: 0 recordings ...", lines[1]]
    assert lines[1].startswith("export: 0 of 530 recordings (0 %)")
    assert len(lines) == 3 and "done" in lines[2]


def test_export_reports_progress_and_a_summary(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_session(tmp_path / "s", "P01", [Attempt(spec(1)), Attempt(spec(2, seed=3))])
    assert main(["export", str(folder), "--out", str(tmp_path / "x")]) == 0
    captured = capsys.readouterr()
    assert re.search(r"export: 2 of 2 recordings \(100 %\), \d+ s — done", captured.err)
    assert "Exported to" in captured.out


def test_dry_run_ctrl_c_prints_the_folder_and_the_resume_command(tmp_path: Path) -> None:
    out = tmp_path / "runs"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    child = pexpect.spawn(
        sys.executable,
        ["-m", "trialrunner", "dry-run", "protocols/smoke.yaml", "--participants", "1",
         "--workers", "1", "--pace", "2", "--out", str(out)],
        cwd=str(REPO), env=env, encoding="utf-8", codec_errors="replace", timeout=60,
    )  # fmt: skip
    deadline = time.monotonic() + 30
    while not list(out.rglob("trial-*.mcap")) and time.monotonic() < deadline:
        time.sleep(0.2)  # until the session has started recording
    child.sendintr()
    child.expect(pexpect.EOF)
    child.close()
    text = re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", child.before or "")
    assert child.exitstatus == 130, text
    assert f"the sessions so far are in {out}/" in text
    (session,) = out.glob("smoke/SIM01/session-*")
    assert f"trialrunner resume {session}" in text


def test_off_a_terminal_a_line_comes_on_time_while_nothing_finishes() -> None:
    """Issue 29: a long step (one dry-run session, a slow read) still gets its periodic
    line; nothing finished in between, so the count stays where it was."""
    out = io.StringIO()
    console = Console(file=out, width=100)
    with Reporter("dry run", 2, "sessions", console=console, period_s=0.2):
        deadline = time.monotonic() + 10
        while out.getvalue().count("\n") < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
    lines = out.getvalue().splitlines()
    assert lines[0] == "dry run: 0 of 2 sessions ..."
    assert lines[1].startswith("dry run: 0 of 2 sessions (0 %), ")
    assert lines[2].startswith("dry run: 0 of 2 sessions (0 %), ")
    assert lines[-1].endswith("— done")


def test_summarize_and_report_say_how_far_they_are(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_session(tmp_path / "s", "P01", [Attempt(spec(1)), Attempt(spec(2, seed=3))])
    main(["summarize", str(folder)])
    err = capsys.readouterr().err
    assert "summarize: 0 sessions read ..." in err
    assert re.search(r"summarize: 1 of 1 sessions read \(100 %\), \d+ s — done", err)
    main(["summarize", str(folder), "--json"])
    assert "summarize:" not in capsys.readouterr().err  # --json is for a program
