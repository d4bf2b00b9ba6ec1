"""Operator mistakes a real session must survive, driven through a pty (issue 13).

One session of the three-trial protocol, typed as a hurried operator would: an
answer followed at once by Enters (typeahead), Enter at a ready prompt, an answer
undone inside its window and one changed later (an amendment), Esc at "Why end
early?". The screens and then the journal are checked.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from .term import Term, journal, run_args, session_dir

PACE = 25.0


@pytest.fixture(scope="module")
def hurried(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    out = tmp_path_factory.mktemp("console-mistakes")
    t = Term(run_args(out, PACE), cwd=out)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Next: trial 1 of 3")
    t.expect(r"Ready\?")
    t.send("\r")  # Enter never starts a trial
    t.expect(r"Enter does not start a trial: press g")
    t.send("g")
    t.expect(r"taking the sensor baseline|descending to the start height")
    t.expect(r"RUNNING along the arm")
    t.expect(r"Trial 1 attempt 1 ran to the end")
    # an answer and, at once, two Enters: typed before the next screens appeared
    t.send("c\r\r")
    t.expect(r"Save this answer\?")
    t.send("u")  # undone inside the window: asked again
    t.expect(r"answer undone: answer again")
    t.expect(r"Are the arm and shoulder both in the sleeve\?")
    t.send("s")
    t.expect(r"Save this answer\?\s+\(saved in \d s\)")
    # nobody presses anything: saved when the window passes, then the next ready screen
    t.expect(r"Next: trial 2 of 3", timeout=15)
    t.expect(r"Ready\?")
    time.sleep(0.3)
    t.send("c")  # change the last answer: an amendment
    t.expect(r"Change the answer to")
    t.send("m")
    t.expect(r"Why change 'success' to 'missed'\?")
    t.send("sleeve stopped at the elbow\r")
    t.expect(r"answer changed to missed")
    t.expect(r"Ready\?")
    t.send("q")
    t.expect(r"End the session now\?")
    t.send("y")
    t.expect(r"Why end early\?")
    t.send("\x1b")  # Esc cancels the end (it also holds the robot)
    t.expect(r"end of session cancelled")
    t.expect(r"Ready\?")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"RUNNING along the arm")
    running2 = t.pos
    t.expect(r"Trial 2 attempt 1 ran to the end")
    trial2 = t.text[running2 : t.pos]
    t.send("s\r")
    t.expect(r"Next: trial 3 of 3")
    t.send("g")
    t.expect(r"Trial 3 attempt 1 ran to the end")
    t.send("s\r")
    t.expect(r"All 3 planned trials are done")
    t.send("\r")
    code = t.wait_exit()
    return session_dir(out), code, t.text + "\n=====TRIAL2=====\n" + trial2


def test_typeahead_and_enter_never_start_a_trial(hurried: tuple[Path, int, str]) -> None:
    folder, code, screen = hurried
    assert code == 0, screen[-2000:]
    entries = journal(folder)
    starts = [(e["index"], e["attempt"]) for e in entries if e["event"] == "trial_start"]
    assert starts == [(1, 1), (2, 1), (3, 1)]  # no extra attempt from a stray Enter
    assert "a key typed before this screen appeared was ignored" in screen


def test_an_undone_answer_is_replaced_and_a_changed_one_amended(
    hurried: tuple[Path, int, str],
) -> None:
    folder, _, _ = hurried
    entries = journal(folder)
    ends = {e["index"]: e for e in entries if e["event"] == "trial_end"}
    assert ends[1]["outcome"] == "success"  # the original answer stays as it was saved
    (amend,) = [e for e in entries if e.get("kind") == "amendment"]
    assert (amend["index"], amend["attempt"], amend["original"], amend["amended"]) == (
        1, 1, "success", "missed"
    )  # fmt: skip
    assert amend["reason"] == "sleeve stopped at the elbow"
    _, _, screen = hurried
    table = screen[screen.index("Attempts this run") :]
    assert re.search(r"\n1\s+1\s+trials\s+open_loop\s+5\s+missed \(was", table), table


def test_esc_at_why_end_early_does_not_end(hurried: tuple[Path, int, str]) -> None:
    folder, _, _ = hurried
    entries = journal(folder)
    assert not [e for e in entries if e.get("kind") == "end_early"]
    assert entries[-1]["event"] == "session_end"


def test_the_live_view_while_moving_and_running(hurried: tuple[Path, int, str]) -> None:
    _, _, screen = hurried
    # along the arm reads 0 until the pull begins
    moving = re.findall(
        r"(?:taking the sensor baseline|descending to the start height)"
        r".*?Along the arm\s+\[[^\]]*\]\s+([0-9.]+) of",
        screen,
        re.S,
    )
    assert moving and {float(v) for v in moving} == {0.0}
    assert re.search(r"\|F\| last 5 s\s+[ ▁▂▃▄▅▆▇█]+ max\s+[0-9.]+ N", screen)
    # the previous trial's message is gone once the next trial runs
    trial2 = screen.split("=====TRIAL2=====")[1]
    assert "RUNNING along the arm" in trial2 and "answer changed" not in trial2
