"""A reader that stops early (``… | head``) ends every command that prints with the
documented exit code 141, quietly: one mechanism in ``cli/output.py`` (issue 27)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from pathlib import Path

import pytest

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
SMOKE = str(REPO / "protocols/smoke.yaml")


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("pipe") / "runs"
    assert main(["dry-run", SMOKE, "--participants", "1", "--out", str(out), "--json"]) == 0
    return out


def _into_closed_pipe(argv: list[str], monkeypatch: pytest.MonkeyPatch) -> int:
    """Run the CLI with stdout a pipe whose reader has already gone (what ``head``
    leaves once it has its lines): the first write fails with EPIPE."""
    read, write = os.pipe()
    os.close(read)
    with open(write, "w", encoding="utf-8") as stdout:
        monkeypatch.setattr(sys, "stdout", stdout)
        code = main(argv)
        monkeypatch.undo()
        with contextlib.suppress(BrokenPipeError):
            stdout.close()
    return code


@pytest.mark.parametrize(
    "argv",
    [
        ["protocol", "plan", SMOKE, "--participant", "SIM01", "--seed", "1"],
        ["protocol", "check", SMOKE],
        ["protocol", "schema"],
        ["summarize", "{runs}"],
        ["summarize", "{runs}", "--json"],
        ["inspect", "{session}"],
        ["inspect", "{session}", "--json"],
        ["inspect", "{session}/trial-001-a1.mcap"],
        ["devices"],
    ],
    ids=lambda a: " ".join(a[:2] + [x for x in a[2:] if x.startswith("--")]),
)
def test_every_printing_command_exits_141_into_a_closed_pipe(
    runs: Path, argv: list[str], monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    session = next(runs.glob("*/*/session-*"))
    args = [a.format(runs=runs, session=session) for a in argv]
    with capsys.disabled():
        code = _into_closed_pipe(args, monkeypatch)
    assert code == 141, args


def test_the_cli_process_exits_141_quietly(runs: Path) -> None:
    """The same, end to end: the installed entry point in its own process."""
    read, write = os.pipe()
    os.close(read)
    try:
        done = subprocess.run(
            [sys.executable, "-c", "import sys; from trialrunner.cli import main; "
             "sys.exit(main(sys.argv[1:]))", "summarize", str(runs)],
            stdout=write, stderr=subprocess.PIPE, text=True, timeout=120, cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )  # fmt: skip
    finally:
        os.close(write)
    assert done.returncode == 141, done.stderr[-2000:]
    # no traceback, no "Exception ignored": only summarize's own progress lines
    assert all(line.startswith("summarize: ") for line in done.stderr.splitlines()), done.stderr
