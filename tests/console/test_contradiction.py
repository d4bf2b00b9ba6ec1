"""An answer that contradicts the data is questioned (issue 25 item 9), on the real
safety monitor with a scripted operator (a force stop cannot be made to order on
the simulated rig in a pty)."""

from __future__ import annotations

from trialrunner.types import StopReason

from .parts import PLAN, Rig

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
