"""The console on terminals that are not a full-size xterm (issue 13): ``TERM=dumb``
through a pty, and a small terminal that is then resized, in tmux (whose
``capture-pane`` is the screen exactly as the operator sees it)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from .term import REPO, Term, run_args

DRAGS = 4  # with the size compared per frame only, about every other drag left rows


def test_dumb_terminal_echoes_each_key_in_plain_words(tmp_path: Path) -> None:
    t = Term(run_args(tmp_path, 4.0), cwd=tmp_path, term="dumb")
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"Trial 1/3 \d\d:\d\d\.\d (?:baseline|descending|pulling) \| \|F\| ")
    t.send("p")
    t.expect(r"\* PAUSE after this trial")  # at once, not at the next screen
    t.send("q")
    t.expect(r"\* PAUSE after this trial · END SESSION requested")
    t.send("n")
    t.expect(r"(?s)\* NOTES MARKED: 1 .*?note\s+1 marked")
    t.expect(r"Trial 1/3 \d\d:\d\d\.\d pulling \| \|F\| [0-9.]+ N OK")
    t.send("\x03")
    assert t.wait_exit() == 130
    assert "running |" not in t.text and "transit |" not in t.text  # no internal names


def _tmux(*args: str) -> str:
    done = subprocess.run(["tmux", *args], capture_output=True, text=True, check=True)
    return done.stdout


HEADER = "trialrunner run ·"
PROMPT_LABELS = (HEADER, "Between trials", "Next: trial 1 of 3", "Ready?", "Esc: halt")
LIVE_LABELS = (HEADER, "Trial 1 of 3 ·", "Block ", "Phase ", "Along the arm", "Contact ")


def _not_one_frame(shown: str, labels: tuple[str, ...], size: tuple[int, int]) -> str:
    """Why ``shown`` is not exactly one frame laid out for ``size`` and drawn from the
    top of the screen ("" when it is)."""
    lines = shown.splitlines()
    if not lines or not lines[0].startswith(HEADER):
        return f"the first line is not the header but {lines[:1]}"
    for label in labels:
        if (n := shown.count(label)) != 1:
            return f"{label!r} is shown {n} times"
    w, h = size
    small = w < 80 or h < 24
    if small != (f"terminal {w}×{h}, smaller than 80×24" in shown) or (
        not small and "smaller than 80×24" in shown
    ):
        return f"no frame laid out for {w}×{h} yet"  # the warning names the size
    return ""


class TmuxRun:
    """``trialrunner run`` in a tmux server of its own (never another one), whose
    ``capture-pane`` is the screen exactly as the operator sees it."""

    def __init__(self, tmp_path: Path, size: tuple[int, int]) -> None:
        self.name = f"trialrunner-test-{tmp_path.name}"
        # the size must come from the terminal (pytest's own environment sets COLUMNS)
        argv = ["env", "-u", "COLUMNS", "-u", "LINES", sys.executable, "-m", "trialrunner"]
        command = " ".join([*argv, *run_args(tmp_path, 2.0)])
        self.tmux("new-session", "-d", "-s", self.name, "-x", str(size[0]), "-y", str(size[1]),
                  "-e", "TERM=xterm-256color", "-e", f"PYTHONPATH={REPO}",
                  "-c", str(tmp_path), command)  # fmt: skip

    def tmux(self, *args: str) -> str:
        return _tmux("-L", self.name, *args)

    def close(self) -> None:
        subprocess.run(["tmux", "-L", self.name, "kill-server"], capture_output=True)

    def screen(self) -> str:
        return self.tmux("capture-pane", "-p", "-t", self.name)

    def send(self, key: str) -> None:
        self.tmux("send-keys", "-t", self.name, key)

    def resize(self, w: int, h: int) -> None:
        self.tmux("resize-window", "-t", self.name, "-x", str(w), "-y", str(h))

    def wait_for(self, text: str, timeout: float = 20.0) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            shown = self.screen()
            if text in shown:
                return shown
            time.sleep(0.1)
        raise AssertionError(f"waited for {text!r}; screen:\n{self.screen()}")

    def one_frame(
        self, labels: tuple[str, ...], size: tuple[int, int], timeout: float = 5.0
    ) -> str:
        """The screen once it is one clean frame for ``size``; stale rows of earlier
        frames never go away by themselves, so the timeout only runs out on failure."""
        deadline = time.monotonic() + timeout
        while True:
            shown = self.screen()
            why = _not_one_frame(shown, labels, size)
            if not why:
                return shown
            if time.monotonic() > deadline:
                raise AssertionError(f"after resizing to {size}: {why}; screen:\n{shown}")
            time.sleep(0.05)

    def shrink_then_grow(self, small: tuple[int, int], big: tuple[int, int]) -> None:
        # Lower than the frame: tmux moves the frame's top rows into the history, and
        # once a frame is drawn at that size, growing brings those old rows back above
        # it, where rich Live's redraw (it erases only its own last frame's rows) never
        # reaches them.
        self.resize(*small)
        self.wait_for(f"terminal {small[0]}×{small[1]},")
        self.resize(*big)


@pytest.fixture
def tmux_run(tmp_path: Path) -> Iterator[Callable[[tuple[int, int]], TmuxRun]]:
    if shutil.which("tmux") is None:
        pytest.skip("tmux is not installed")
    runs: list[TmuxRun] = []

    def start(size: tuple[int, int]) -> TmuxRun:
        runs.append(TmuxRun(tmp_path, size))
        return runs[-1]

    yield start
    for run in runs:
        run.close()


def test_small_terminal_keeps_force_and_answers_whole_and_resize_redraws(
    tmux_run: Callable[[tuple[int, int]], TmuxRun],
) -> None:
    t = tmux_run((60, 20))
    t.wait_for("Start the session?")
    t.send("y")
    ready = t.wait_for("Ready?")
    assert "smaller than 80×24" in ready
    assert "[g] the participant is ready: START the trial" in ready
    for option in ("[n] note", "[r] redo last trial", "[p] pause", "[q] end session"):
        assert option in ready, ready
    assert "..." not in ready
    # at a prompt: lower, then larger than before
    t.shrink_then_grow((60, 12), (100, 30))
    t.one_frame(PROMPT_LABELS, (100, 30))
    t.resize(60, 20)
    t.one_frame(PROMPT_LABELS, (60, 20))
    t.send("g")
    live = t.wait_for("RUNNING along the arm")
    (force,) = [line for line in live.splitlines() if line.startswith("|F|   ")]
    assert "N of 10 N" in force and force.rstrip().endswith(("OK", "NEAR LIMIT", "LIMIT"))
    assert len(live.splitlines()) <= 20
    t.resize(100, 30)
    big = t.one_frame(LIVE_LABELS, (100, 30))
    assert "RUNNING along the arm" in big
    # while the trial runs: lower, then back
    t.shrink_then_grow((100, 12), (100, 30))
    t.one_frame(LIVE_LABELS, (100, 30))
    # narrower: tmux rewraps the wide frame's lines (a table's rows are padded with
    # spaces) into more rows than rich Live erases; here the extra rows go to the
    # history, and the new frame must be whole and alone
    t.resize(64, 22)
    t.one_frame(LIVE_LABELS, (64, 22))
    # the stop banner too is laid out for this width (a wider box would wrap and
    # leave rows behind at every redraw)
    t.send("Space")
    stopped = t.wait_for("ROBOT STOPPED")
    assert stopped.count(HEADER) == 1, stopped
    assert all(len(line) <= 64 for line in stopped.splitlines())


def test_a_drag_that_ends_where_it_began_leaves_one_clean_frame(
    tmux_run: Callable[[tuple[int, int]], TmuxRun],
) -> None:
    # tmux resizes the screen at once but tells the program at most every 250 ms, and
    # a resize and back as two sizes 10 ms apart: a size compared at each frame (10 a
    # second) misses those, and rows of a frame drawn for one size into a screen of
    # another (then rewrapped, or brought back from the history) stay above the new
    # frame. A redraw on every SIGWINCH does not miss them.
    t = tmux_run((100, 30))
    t.wait_for("Start the session?")
    t.send("y")
    t.wait_for("Ready?")
    t.send("g")
    t.wait_for("RUNNING along the arm")
    for _ in range(DRAGS):
        for w, h in ((70, 14), (100, 30), (90, 10), (100, 30), (64, 30), (100, 30)):
            t.resize(w, h)
            time.sleep(0.07)
        t.one_frame(LIVE_LABELS, (100, 30))
        time.sleep(0.3)  # the next drag starts after tmux has passed this one on
