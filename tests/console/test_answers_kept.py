"""Every answer a participant gives is kept (issue 25), driven in a real pty.

One session of a format /2 protocol (instructions, two trials each with a rating, a
break, a questionnaire), the operator making every mistake the issue lists: ``q``
at the instructions, Esc and an arrow key in a rating and an entry, a mistyped
rating undone, a refused number retyped, ``r`` twice, a pause, a break ended
early, a Ctrl-C in the last questionnaire. Then ``run`` again (it offers resume),
then ``resume``, which asks only what was not answered.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from .term import REPO, SIM_RIG, Term, journal

ANSWERS = REPO / "tests/console/data/answers.yaml"
STUDY = "console-answers"
CTRL_C, ESC, LEFT = "\x03", "\x1b", "\x1b[D"


def run_args(out: Path, *extra: str) -> list[str]:
    return ["run", str(ANSWERS), "--participant", "SIM01", "--rig", str(SIM_RIG),
            "--out", str(out), "--pace", "10", *extra]  # fmt: skip


def folders(out: Path) -> list[Path]:
    return sorted((out / STUDY / "SIM01").glob("session-*"))


def measures(events: list[dict[str, Any]]) -> list[tuple[Any, ...]]:
    return [(e["step"], e["index"], e["measure"],
             e["number"] if e["value_kind"] == "number" else e["text"])
            for e in events if e["event"] == "measure"]  # fmt: skip


def answer_trial(t: Term, rating: str) -> None:
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"ran to the end")
    t.expect(r"\[s\]")
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"How comfortable was it\?")
    t.send(rating)
    t.expect(r"Save these answers")
    t.send("\r")


@pytest.fixture(scope="module")
def mistakes(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    out = tmp_path_factory.mktemp("answers")
    t = Term(run_args(out), cwd=out, timeout=30)
    t.expect(r"Steps besides trials")  # the plan printout lists them, with when
    t.expect(r"before trial 1\s+│\s+Welcome\s+│\s+instructions")
    t.expect(r"after the last trial\s+│\s+rest\s+│\s+break, 3 s")
    t.expect(r"After each attempt of the rated blocks: comfort")
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"read out: continue")
    t.send("q")  # q at the instructions: asks, never ends at once
    t.expect(r"End the session\?")
    t.send("n")
    t.expect(r"read out: continue")
    t.send("\r")
    t.expect(r"\d\d:\d\d:\d\d · session 0:00:\d\d")  # the wall clock, this run's time
    t.expect(r"Ready\?")
    t.expect(r"Space or Esc: halt · Ctrl-C")
    t.send("g")
    t.expect(r"ran to the end")
    t.expect(r"\[s\]")
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"How comfortable was it\?")
    t.expect(r"Space: halt · Esc: halt, back out of this answer")
    t.send(ESC)  # Esc in a rating cancels the field only
    t.expect(r"the entry was cancelled; nothing is lost")
    t.send("\r")
    t.expect(r"How comfortable was it\?")
    t.send("4")
    t.expect(r"comfort: comfort: 4")
    t.expect(r"Save these answers")
    t.send("u")  # mistyped: back to it inside the undo window
    t.expect(r"answered before: 4; answer again")
    t.send("5")
    t.expect(r"Save these answers")
    t.send("\r")
    t.expect(r"about \d+ min left at this pace")
    t.expect(r"Ready\?")
    t.send("r")
    t.expect(r"Redo trial \d+ .* as attempt 2: why\?")
    t.expect(r"Esc: halt and cancel the entry \(Space types\)")
    t.send("arm moved\r")
    t.expect(r"REPEAT")
    t.expect(r"Ready\?")
    t.send("r")  # r again: one redo stays scheduled; here it is cancelled
    t.expect(r"Redo already scheduled")
    t.send("x")
    t.expect(r"Why cancel the redo")
    t.send("mistake\r")
    t.expect(r"redo of trial \d+ cancelled")
    t.expect(r"Ready\?")
    t.send("p")
    t.expect(r"Paused for 0:0[01]")
    t.expect(r"Paused for 0:02", timeout=10)
    t.send("p")
    answer_trial(t, "3")
    t.expect(r"Trials done")
    t.expect(r"Still to do before the session is complete: rest, After the trials")
    t.send("\r")
    t.expect(r"BREAK: 0:0[23] left")
    t.send("\r")  # ended early: the journal says how long it lasted
    t.expect(r"Where did you feel it first\?")
    t.send("h")
    t.expect(r"Save these answers")
    t.send("\r")
    t.expect(r"How much effort was it\?")
    t.send("15\r")
    t.expect(r"15 is not a number from 0 to 10")
    t.send("5\r")  # the refused text was cleared: this is 5, not 155
    t.expect(r"effort: effort: 5")
    t.send("\r")
    t.expect(r"How mentally demanding")
    t.send("50\r")
    t.expect(r"How physically demanding")
    t.send("55\r")
    t.expect(r"How hurried")
    t.send(ESC)  # back inside the NASA-TLX
    t.expect(r"\[b\] back to the previous item")
    t.send("b")
    t.expect(r"answered before: 55; answer again")
    t.send("60\r")
    t.expect(r"How hurried")
    for n in (3, 4, 5):  # temporal demand, performance, effort
        t.expect(rf"workload \({n} of 6\)")
        t.expect(r"Enter saves")
        t.send("40\r")
    t.expect(r"workload \(6 of 6\)")
    t.expect(r"Enter saves")
    t.send(ESC)
    t.expect(r"\[d\] the participant declines")
    t.send("d")
    t.expect(r"Why is workload 'frustration' missing\?")
    t.send("\r")  # Enter alone: declined by the participant
    t.expect(r"frustration:\s+missing\s+\(declined\s+by\s+the\s+participant\)")
    t.send("\r")
    t.expect(r"Anything else\?")
    t.send("ok")
    t.send(LEFT)  # an arrow key keeps what was typed
    t.expect(r"arrow keys do nothing here")
    t.expect(r"> ok")
    t.send(CTRL_C)  # in the last questionnaire: resumable, not complete
    code = t.wait_exit()
    return out, code, t.text


def test_nothing_pressed_by_mistake_cost_an_answer(mistakes: tuple[Path, int, str]) -> None:
    out, code, screen = mistakes
    assert code == 130, screen[-2000:]
    (folder,) = folders(out)
    events = journal(folder)
    kinds = [e["event"] for e in events]
    assert "session_end" not in kinds  # Ctrl-C in the last questionnaire: not complete
    assert not [e for e in events if e.get("kind") == "end_early"]  # q was declined
    (cut,) = [e for e in events if e.get("kind") == "interrupted"]  # where it came, said
    assert cut["reason"].startswith("SIGINT")
    got = measures(events)
    tlx = [(e["item"], e["number"]) for e in events if e.get("measure") == "workload"
           and e["event"] == "measure"]  # fmt: skip
    assert tlx == [("mental_demand", 50.0), ("physical_demand", 60.0), ("temporal_demand", 40.0),
                   ("performance", 40.0), ("effort", 40.0)]  # fmt: skip
    (declined,) = [e for e in events if e["event"] == "measure_missing"]
    assert (declined["item"], declined["reason"]) == ("frustration", "declined by the participant")
    got = [m for m in got if m[2] != "workload"]
    assert [m[2:] for m in got] == [("comfort", 5.0), ("comfort", 3.0), ("felt", "hand"),
                                    ("effort", 5.0)]  # fmt: skip
    assert {m[1] for m in got[:2]} == {1, 2}  # one rating per trial, the corrected one
    redo = [(e["kind"], e["reason"]) for e in events if e.get("kind", "").startswith("redo")]
    assert redo == [("redo", "arm moved"), ("redo_cancelled", "mistake")]
    assert kinds.count("trial_start") == 2  # the cancelled redo did not run
    (pause,) = [e for e in events if e.get("kind") == "pause_end"]
    assert pause["paused_s"] >= 2.0  # the wall time it lasted, not the rehearsal clock's
    rest = next(e for e in events if e["event"] == "step" and e["step"] == "rest")
    assert rest["ended_early"] and rest["planned_s"] == 3 and rest["duration_s"] < 3
    assert rest["duration_s"] > 0


def test_run_again_offers_resume_and_starts_nothing(mistakes: tuple[Path, int, str]) -> None:
    out, _, _ = mistakes
    (folder,) = folders(out)
    before = (folder / "journal.jsonl").read_bytes()
    t = Term(run_args(out), cwd=out)
    t.expect(r"UNFINISHED SESSION")
    t.expect(r"--new-session")
    t.expect(r"\[r\] resume it now")
    t.send("q")
    assert t.wait_exit() == 0
    assert folders(out) == [folder]  # no second session from trial 1
    assert (folder / "journal.jsonl").read_bytes() == before


def test_resume_asks_only_what_was_not_answered(mistakes: tuple[Path, int, str]) -> None:
    out, _, _ = mistakes
    (folder,) = folders(out)
    t = Term(["resume", str(folder), "--pace", "10"], cwd=out, timeout=30)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Trials done")
    t.send("c")  # what was answered before the interruption can still be changed
    t.expect(r"Change which answer\?")
    t.expect(r"\[o\] the outcome of trial \d attempt 1")
    t.expect(r"\[m\] the answers to workload")
    t.send("\r")  # nothing: go back
    t.expect(r"Trials done")
    t.send("\r")
    t.expect(r"Anything else\?")  # felt, effort, the TLX were saved: not asked again
    t.send("fine\r")
    t.expect(r"Save these answers")
    t.send("\r")
    t.expect(r"Participant measures")
    assert t.wait_exit() == 0, t.text[-2000:]
    events = journal(folder)
    got = [m[2:] for m in measures(events) if m[2] != "workload"]
    assert got[2:] == [("felt", "hand"), ("effort", 5.0), ("remarks", "fine")]
    assert events[-1]["event"] == "session_end"
    operator = t.text[t.text.index("What the operator did") :]
    assert "(resum" in operator, operator  # "interrupted (resumed)", folded at 80 columns
    screen = t.text[t.text.index("Participant measures") :]
    assert re.search(r"workload\s*│\s*5\s*│\s*1\s*│\s*after, frustration: declined by", screen), (
        screen
    )


@pytest.fixture(scope="module")
def cut_rating(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int, str]:
    """Ctrl-C at the first rating; then a halt during trial 2."""
    out = tmp_path_factory.mktemp("cut-rating")
    t = Term(run_args(out), cwd=out, timeout=30)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"read out: continue")
    t.send("\r")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"\[s\]")
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"How comfortable was it\?")
    t.send(CTRL_C)
    code = t.wait_exit()
    return out, code, t.text


def test_ctrl_c_at_a_rating_is_asked_on_resume(cut_rating: tuple[Path, int, str]) -> None:
    out, code, screen = cut_rating
    assert code == 130, screen[-2000:]
    (folder,) = folders(out)
    assert measures(journal(folder)) == []
    shown = subprocess.run([sys.executable, "-m", "trialrunner", "summarize", str(folder)],
                           capture_output=True, text=True, env={**os.environ, "COLUMNS": "120"},
                           check=True).stdout  # fmt: skip
    assert re.search(r"comfort\s*│\s*0\s*│\s*1\s*│\s*trial \d+ a1: not answered", shown), shown
    assert "not complete (resumable)" in shown
    # a second console for the participant is refused while one runs
    first = Term(run_args(out), cwd=out)
    first.expect(r"UNFINISHED SESSION")
    second = Term(run_args(out), cwd=out)
    second.expect(r"already has a console running")
    assert second.wait_exit() == 1
    first.send("r")  # resume it from run
    first.expect(r"Start the session\?")
    first.send("y")
    first.expect(r"Asked now: the session was interrupted before this was answered")
    first.expect(r"after trial \d+ attempt 1")
    first.send("4")
    first.expect(r"Save these answers")
    first.send("\r")
    first.expect(r"Ready\?")
    first.send("g")
    first.expect(r"RUNNING along the arm|descending|moving to the start")
    first.send(" ")  # halt: the stop is acknowledged before the rating is asked
    first.expect(r"Acknowledge the stop")
    first.expect(r"acknowledge when all is safe")  # not a stale "checking the devices"
    first.send("a")
    first.expect(r"How comfortable was it\?")
    first.send("2")
    first.expect(r"Save these answers")
    first.send("\r")
    first.expect(r"Ready\?")
    first.send("q")
    first.expect(r"End the session\?")
    first.send("y")
    first.expect(r"Why end early")
    first.send("participant tired\r")
    assert first.wait_exit() == 1, first.text[-2000:]  # ended early
    events = journal(folder)
    got = measures(events)
    assert [m[3] for m in got] == [4.0, 2.0]
    kinds = [(e["event"], e.get("kind")) for e in events]
    ack = kinds.index(("note", "stop_acknowledged"))
    second_rating = [i for i, e in enumerate(events) if e["event"] == "measure"][1]
    assert ack < second_rating
    (end,) = [e for e in events if e.get("kind") == "end_early"]
    assert end["reason"] == "participant tired"
    assert "session_end" not in [e["event"] for e in events]


def test_a_new_session_needs_a_reason_and_is_journaled(
    cut_rating: tuple[Path, int, str],
) -> None:
    out, _, _ = cut_rating
    t = Term(run_args(out, "--new-session", "the first was run with the wrong garment"),
             cwd=out)  # fmt: skip
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"read out: continue")
    t.send(CTRL_C)
    assert t.wait_exit() == 130
    old, new = folders(out)
    events = journal(new)
    assert events[0]["event"] == "session_start"
    dev = events[1]
    assert (dev["event"], dev["kind"]) == ("deviation", "new_session")
    assert dev["reason"] == "the first was run with the wrong garment"
    assert dev["unfinished"] == [old.name]


def test_corrections_notes_and_the_undo_window(tmp_path: Path) -> None:
    """``c`` changes the last rating (an amendment); an arrow key keeps a note's text;
    a Ctrl-C inside the outcome's undo window saves nothing: resume asks it."""
    from trialrunner.analysis.by_factor import measure_answers

    t = Term(run_args(tmp_path), cwd=tmp_path, timeout=30)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"read out: continue")
    t.send("\r")
    answer_trial(t, "2")
    t.expect(r"Ready\?")
    t.send("n")
    t.expect(r"Note \(journaled with the time\)")
    t.send("sleeve ok")
    t.send(LEFT)
    t.expect(r"arrow keys do nothing here")
    t.send("\r")
    t.expect(r"note saved")
    t.expect(r"Ready\?")
    t.send("c")
    t.expect(r"Change which answer\?")
    t.send("m")
    t.expect(r"answered before: 2; answer again")
    t.send("4")
    t.expect(r"Save these answers")
    t.send("\r")
    t.expect(r"Why change the answers to comfort\?")
    t.send("participant misheard the scale\r")
    t.expect(r"comfort: 1 answer\(s\) changed")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"\[s\]")
    t.send("s")
    t.expect(r"Save this answer")
    t.send(CTRL_C)  # inside the undo window: not saved
    assert t.wait_exit() == 130
    (folder,) = folders(tmp_path)
    events = journal(folder)
    notes = [e["text"] for e in events if e["event"] == "note" and "kind" not in e]
    assert notes == ["sleeve ok"]  # the arrow key kept the typed text
    (amend,) = [e for e in events if e.get("kind") == "measure_amendment"]
    assert (amend["original"], amend["amended"]) == (2.0, 4.0)
    assert amend["reason"] == "participant misheard the scale"
    assert [a["value"] for a in measure_answers([folder])] == [4.0]  # the summary's value
    ends = [e for e in events if e["event"] == "trial_end"]
    assert [e["outcome"] for e in ends] == ["success", "interrupted"]
    # resume: the rating and the outcome the Ctrl-C cut off are asked, nothing else
    r = Term(["resume", str(folder), "--pace", "10"], cwd=tmp_path, timeout=30)
    r.expect(r"Start the session\?")
    r.send("y")
    r.expect(r"RESUMED at trial 2 · 1 of 2 done before")
    r.expect(r"1/2 done")  # the progress agrees with the banner
    r.expect(r"Asked now: the session was interrupted")
    r.send("3")
    r.expect(r"Save these answers")
    r.send("\r")
    r.expect(r"interrupted before its\s+outcome was answered")
    r.send("s")
    r.expect(r"Trials done")
    r.send(CTRL_C)
    assert r.wait_exit() == 130
    events = journal(folder)
    late = [e for e in events if e.get("kind") == "amendment"]
    assert [(e["amended"], e["original"]) for e in late] == [("success", "interrupted")]
    assert [m["value"] for m in measure_answers([folder])] == [4.0, 3.0]
    assert [e["event"] for e in events].count("trial_start") == 2  # nothing repeated


def test_a_new_session_without_a_reason_is_refused(tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "trialrunner", *run_args(tmp_path, "--new-session", " ")]
    done = subprocess.run(argv, capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert "--new-session needs a reason" in done.stdout + done.stderr
    assert "Traceback" not in done.stderr and not (tmp_path / STUDY).exists()
