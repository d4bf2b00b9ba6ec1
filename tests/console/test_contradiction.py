"""An answer that contradicts the data is questioned (issue 25 item 9): on the real
safety monitor with a scripted operator, and end to end in a pty, where a 2 N force
limit makes the simulated rig stop the trial for real."""

from __future__ import annotations

from pathlib import Path

from trialrunner.types import StopReason

from .parts import PLAN, Rig
from .term import SIM_RIG, Term, journal, session_dir

LOW_LIMIT = Path(__file__).resolve().parent / "data" / "low-limit.yaml"

TRIAL_1 = PLAN.trial(1)


def force_stop(rig: Rig) -> None:
    rig.engine.monitor.trip(StopReason.FORCE_LIMIT, 1.0, "|F| over the limit", 10.2)


def test_success_after_a_force_stop_needs_a_reason(rig: Rig) -> None:
    force_stop(rig)
    op = rig.operator([
        ("Are the arm and shoulder", b"s"),
        ("The answer contradicts the data", b"y"),
        (r"Why 'success' although the robot STOPPED: \|F\| reached 10.2 N", b"shoulder in\r"),
        ("Save this answer", b"\r"),
    ])  # fmt: skip
    answer = rig.flow.ask_outcome(TRIAL_1, 1, "caught", None)
    op.finish()
    assert answer.outcome == "success"
    assert "although the robot STOPPED: |F| reached 10.2 N" in answer.note
    assert answer.note.endswith("shoulder in")


def test_a_contradicting_answer_can_be_taken_back(rig: Rig) -> None:
    force_stop(rig)
    op = rig.operator([
        ("Are the arm and shoulder", b"s"),
        ("The answer contradicts the data", b"\r"),  # no: answer again
        ("Are the arm and shoulder", b"c"),
        ("Save this answer", b"\r"),
    ])  # fmt: skip
    answer = rig.flow.ask_outcome(TRIAL_1, 1, "caught", None)
    op.finish()
    assert answer.outcome == "caught"


def test_without_a_stop_success_is_not_questioned(rig: Rig) -> None:
    op = rig.operator([("Are the arm and shoulder", b"s"), ("Save this answer", b"\r")])
    answer = rig.flow.ask_outcome(TRIAL_1, 1, None, None)
    op.finish()
    assert answer.outcome == "success" and answer.note == ""


def test_in_a_terminal_success_after_a_real_force_stop_asks_and_journals_why(
    tmp_path: Path,
) -> None:
    """The whole path in a pty: a 2 N protocol on the simulated rig ends its trial in a
    real force stop at the end of the pull (nothing injected), the operator answers
    "success", is asked, gives the reason, and the journal keeps both."""
    t = Term(["run", str(LOW_LIMIT), "--participant", "SIM01", "--rig", str(SIM_RIG),
              "--out", str(tmp_path), "--pace", "10"], cwd=tmp_path)  # fmt: skip
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(r"ROBOT STOPPED: FORCE LIMIT")
    t.expect(r"Are the arm and shoulder both in the sleeve\?")
    t.send("s")
    t.expect(r"The answer contradicts the data")
    t.send("y")
    t.expect(r"Why 'success' although the robot STOPPED: \|F\| reached [0-9.]+ N")
    t.send("shoulder was in\r")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"Acknowledge the stop")
    t.send("a")
    t.expect(r"All 1 planned trials are done")
    t.send("\r")
    assert t.wait_exit() == 0, t.text[-2000:]
    folder = session_dir(tmp_path, study="console-low-limit")
    (end,) = [e for e in journal(folder) if e["event"] == "trial_end"]
    assert end["outcome"] == "success" and end["stop_reason"] == "force_limit"
    assert "although the robot STOPPED" in end["note"] and end["note"].endswith("shoulder was in")
