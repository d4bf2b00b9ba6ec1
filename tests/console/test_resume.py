"""Ctrl-C halts the robot and ends the session cleanly; ``trialrunner resume`` finishes it.

A real process in a pty: Ctrl-C while trial 1 runs must halt the robot and close that
attempt as ``interrupted`` (stop reason ``operator``; no ``trial_start`` without its
``trial_end``; run again on resume, as in every mode), journal the
interruption as a deviation, write no ``session_end`` and exit 130; ``resume``
then runs the console again on the same folder (serving the live view again) and
completes the plan.
"""

from __future__ import annotations

import signal
from pathlib import Path

from .term import Term, journal, run_args, session_dir

PACE = 10.0


def _answer_remaining(t: Term, start: tuple[int, int]) -> None:
    index, attempt = start
    for i, a in [(index, attempt), *[(j, 1) for j in range(index + 1, 4)]]:
        t.expect(rf"Next: trial {i} of 3 · block \w+ \(trial\) · attempt {a}")
        t.send("g")
        t.expect(rf"Trial {i} attempt {a} ran to the end")
        t.send("s")
        t.expect(r"Save this answer")
        t.send("\r")


def test_ctrl_c_then_resume(tmp_path: Path) -> None:
    t = Term(run_args(tmp_path, PACE), cwd=tmp_path)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Next: trial 1 of 3")
    t.send("g")
    t.expect(r"RUNNING along the arm")
    t.send("\x03")  # Ctrl-C through the terminal: SIGINT to the process
    t.expect(r"trialrunner resume")
    assert t.wait_exit() == 130

    folder = session_dir(tmp_path)
    entries = journal(folder)
    starts = [(e["index"], e["attempt"]) for e in entries if e["event"] == "trial_start"]
    ends = [e for e in entries if e["event"] == "trial_end"]
    assert starts == [(e["index"], e["attempt"]) for e in ends] == [(1, 1)]
    assert (ends[0]["outcome"], ends[0]["stop_reason"]) == ("interrupted", "operator")
    assert [e["kind"] for e in entries if e["event"] == "deviation"] == ["interrupted"]
    assert not any(e["event"] == "session_end" for e in entries)
    assert (folder / "trial-001-a1.mcap").is_file()

    # the live view comes back with the session (on a free port)
    r = Term(["resume", str(folder), "--foxglove", "127.0.0.1:0"], cwd=tmp_path)
    r.expect(r"Resuming")
    r.expect(r"Already done: 0 of 3 planned trials")
    r.expect(r"Start the session\?")
    r.send("y")
    r.expect(r"live view: ws://127\.0\.0\.1:\d+")
    r.expect(r"RESUMED at trial 1 · 0 of 3 done before")  # on the live screen itself
    r.expect(r"0/3 done")  # the one done count: the halted trial 1 is not done
    _answer_remaining(r, (1, 2))
    r.expect(r"All 3 planned trials are done")
    r.send("\r")
    assert r.wait_exit() == 0

    entries = journal(folder)
    kinds = [e["event"] for e in entries]
    assert kinds.count("resume") == 1 and kinds[-1] == "session_end"
    ends = [(e["index"], e["attempt"], e["outcome"]) for e in entries if e["event"] == "trial_end"]
    assert ends == [(1, 1, "interrupted"), (1, 2, "success"), (2, 1, "success"),
                    (3, 1, "success")]  # fmt: skip
    assert kinds.count("session_start") == 1


def test_hangup_halts_and_leaves_the_journal_consistent(tmp_path: Path) -> None:
    """SIGHUP (an SSH connection dropping) is handled like Ctrl-C."""
    t = Term(run_args(tmp_path, PACE), cwd=tmp_path)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Next: trial 1 of 3")
    t.send("g")
    t.expect(r"RUNNING along the arm")
    t.child.kill(signal.SIGHUP)
    t.expect(r"trialrunner resume")
    assert t.wait_exit() == 130
    entries = journal(session_dir(tmp_path))
    ends = [e for e in entries if e["event"] == "trial_end"]
    assert [(e["index"], e["attempt"], e["outcome"]) for e in ends] == [(1, 1, "interrupted")]
    assert sum(e["event"] == "trial_start" for e in entries) == 1
    (dev,) = [e for e in entries if e["event"] == "deviation"]
    assert dev["kind"] == "interrupted" and dev["reason"].startswith("SIGHUP")


def test_resume_refuses_when_consent_was_withdrawn(tmp_path: Path) -> None:
    registry = tmp_path / "participants"
    registry.mkdir()
    entry = (
        "format: trialrunner.participant/1\nid: P07\nnumber: 7\narm_length_cm: 70\n"
        "fist_height_cm: 80\nhandedness: right\nconsent: {status: given, form_version: '1'}\n"
    )
    (registry / "P07.yaml").write_text(entry)
    args = run_args(tmp_path / "data", PACE)
    args[args.index("SIM01")] = "P07"
    t = Term([*args, "--participants", str(registry)], cwd=tmp_path)
    t.expect(r"Consent: given on form version 1")
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Next: trial 1 of 3")
    t.send("\x03")  # Ctrl-C at the ready prompt: nothing ran
    assert t.wait_exit() == 130
    folder = session_dir(tmp_path / "data", participant="P07")

    (registry / "P07.yaml").write_text(entry.replace("status: given", "status: withdrawn"))
    before = (folder / "journal.jsonl").read_bytes()
    r = Term(["resume", str(folder)], cwd=tmp_path)
    r.expect(r"consent has been WITHDRAWN")
    r.expect(r"not continued")
    assert r.wait_exit() == 1
    assert not any(e["event"] == "trial_start" for e in journal(folder))
    assert (folder / "journal.jsonl").read_bytes() == before  # not even a `resume` line


def test_pause_then_end_early_with_q(tmp_path: Path) -> None:
    t = Term(run_args(tmp_path, PACE), cwd=tmp_path)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Next: trial 1 of 3")
    t.send("g")
    t.expect(r"RUNNING along the arm")
    t.send("p")
    t.expect(r"PAUSE after this trial")
    t.expect(r"Trial 1 attempt 1 ran to the end")
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"PAUSED between trials")
    t.send("p")
    t.expect(r"Next: trial 2 of 3")
    t.send("q")
    t.expect(r"End the session now\? 2 planned trial\(s\) have not run")
    t.send("y")
    t.expect(r"Why end early\?")
    t.send("participant needed a break\r")
    t.expect(r"The session is not finished")
    assert t.wait_exit() == 1  # ended early: not a success
    entries = journal(session_dir(tmp_path))
    assert [e["event"] for e in entries] == [
        "session_start",
        "trial_start",
        "trial_end",
        "note",
        "note",
        "deviation",
    ]
    assert [e["kind"] for e in entries[3:5]] == ["pause", "pause_end"]  # pauses are journaled
    dev = entries[-1]
    assert (dev["kind"], dev["reason"], dev["remaining"]) == (
        "end_early",
        "participant needed a break",
        2,
    )


def test_ctrl_c_at_the_outcome_question_then_resume_asks_it_again(tmp_path: Path) -> None:
    t = Term(run_args(tmp_path, 25.0), cwd=tmp_path)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"Trial 1 attempt 1 ran to the end")
    t.send("\x03")  # the trial ran; only its answer is missing
    assert t.wait_exit() == 130
    folder = session_dir(tmp_path)
    (end,) = [e for e in journal(folder) if e["event"] == "trial_end"]
    assert (end["outcome"], end["stop_reason"]) == ("interrupted", "completed")

    r = Term(["resume", str(folder)], cwd=tmp_path)
    r.expect(r"Start the session\?")
    r.send("y")
    r.expect(r"Trial 1 attempt 1 ran to the end, but the session was interrupted")
    r.expect(r"Are the arm and shoulder both in the sleeve\? \(trial 1\)")
    r.send("c")
    # answered: trial 1 is done, not run again with the participant
    r.expect(r"Next: trial 2 of 3 · block \w+ \(trial\) · attempt 1")
    r.expect(r"1/3 done")
    r.send("\x03")
    assert r.wait_exit() == 130
    entries = journal(folder)
    starts = [(e["index"], e["attempt"]) for e in entries if e["event"] == "trial_start"]
    assert starts == [(1, 1)]
    (amend,) = [e for e in entries if e.get("kind") == "amendment"]
    assert (amend["index"], amend["attempt"], amend["original"], amend["amended"]) == (
        1, 1, "interrupted", "caught"
    )  # fmt: skip
