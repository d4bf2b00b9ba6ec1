"""What the operator is asked and when (the worker side), with a scripted operator
(see ``parts.py``: the real safety monitor and engine data path)."""

from __future__ import annotations

import threading

import pytest
import yaml

from trialrunner.console.flow import OperatorFlow
from trialrunner.console.session import Go
from trialrunner.console.status import SessionStatus
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.recording.topics import event_kind
from trialrunner.types import StopReason

from .parts import PARTICIPANT, PLAN, Rig
from .term import TINY, plain

TRIAL_1 = PLAN.trial(1)


def test_a_latched_stop_is_acknowledged_before_the_next_go(rig: Rig) -> None:
    rig.engine.monitor.trip(StopReason.FORCE_LIMIT, 1.0, "|F| = 12 N over the 10 N limit")
    op = rig.operator([("Acknowledge the stop", b"a"), ("Ready", b"g")])
    assert rig.flow.gate(TRIAL_1, 2) is Go.GO
    op.finish()
    assert op.seen == ["Acknowledge the stop", "Ready?"]
    assert rig.engine.monitor.stopped is None
    (ack,) = rig.session.entries
    assert (ack["event"], ack["kind"], ack["stop_reason"]) == (
        "note",
        "stop_acknowledged",
        "force_limit",
    )


def test_a_halt_while_the_ready_prompt_is_open_needs_acknowledging(rig: Rig) -> None:
    def halt_on_ready(title: str) -> None:
        if title == "Ready?" and rig.engine.monitor.stopped is None and not halted:
            halted.append(1)
            rig.engine.monitor.trip(StopReason.OPERATOR, 0.0, "operator halt")

    halted: list[int] = []
    op = rig.operator([("Ready", b"g"), ("Acknowledge", b"a"), ("Ready", b"g")], halt_on_ready)
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    assert rig.robot.halts >= 1


def test_q_during_a_trial_asks_to_confirm_then_journals_the_early_end(rig: Rig) -> None:
    rig.status.quit_requested = True
    op = rig.operator([("End the session", b"y"), ("Why end early", b"participant tired\r")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.END
    op.finish()
    (dev,) = [e for e in rig.session.entries if e["event"] == "deviation"]
    assert dev["kind"] == "end_early" and dev["reason"] == "participant tired"


def test_declining_to_end_goes_on(rig: Rig) -> None:
    rig.status.quit_requested = True
    op = rig.operator([("End the session", b"n"), ("Ready", b"g")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    assert rig.session.entries == []


def test_p_during_a_trial_pauses_before_the_next(rig: Rig) -> None:
    rig.status.pause_requested = True
    op = rig.operator(
        [("Paused", b"n"), ("Note", b"gown re-folded\r"), ("Paused", b"p"), ("Ready", b"g")]
    )
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    (note,) = [e for e in rig.session.entries if "kind" not in e]
    assert note["event"] == "note" and note["text"] == "gown re-folded"
    assert note["during_trial"] is False


def test_redo_at_the_ready_prompt(rig: Rig) -> None:
    rig.session.last_index = 1
    op = rig.operator([("Ready", b"r"), (r"Redo trial 1 .* as attempt 2: why", b"arm moved\r")])
    assert rig.flow.gate(PLAN.trial(2), 1) is Go.REDO
    op.finish()
    assert rig.session.redos == [(1, "arm moved")]


def test_redo_before_any_trial_ran_is_refused_with_a_message(rig: Rig) -> None:
    op = rig.operator([("Ready", b"r"), ("Ready", b"g")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    assert "nothing to redo" in rig.status.message and rig.session.redos == []


def test_an_interrupt_ends_at_once_and_is_journaled_once(rig: Rig) -> None:
    rig.status.interrupted = True
    rig.bridge.close()
    assert rig.flow.gate(TRIAL_1, 1) is Go.END
    assert rig.flow.gate(TRIAL_1, 1) is Go.END
    devs = [e for e in rig.session.entries if e["event"] == "deviation"]
    assert [d["kind"] for d in devs] == ["interrupted"]


def test_notes_marked_in_a_trial_are_recorded_at_their_mark(rig: Rig) -> None:
    rig.status.trial, rig.status.attempt, rig.status.started_t = TRIAL_1, 1, 10.0
    rig.status.mark_note(12.5)
    rig.engine.clock.sleep_until(20.0)  # the text is typed later
    op = rig.operator([(r"Note 1 of 1, marked 2\.5 s into the attempt", b"sleeve caught\r")])
    rig.flow.after_motion()
    op.finish()
    events = [(t, m) for t, m in rig.recorder.topic("/events") if event_kind(m) == "note"]
    assert events == [(12.5, events[0][1])] and events[0][1]["message"] == "note: sleeve caught"
    (note,) = rig.session.entries
    assert note["t_ns"] == rig.engine.clock.to_ns(12.5)
    assert (note["index"], note["attempt"], note["file"]) == (1, 1, "trial-001-a1.mcap")


def test_outcome_answer_with_a_suggestion(rig: Rig) -> None:
    op = rig.operator([("Are the arm and shoulder", b"c"), ("Save this answer", b"\r")])
    answer = rig.flow.ask_outcome(TRIAL_1, 1, "caught", "success")
    op.finish()
    assert (answer.outcome, answer.answered_by) == ("caught", "operator")
    assert "suggested caught" in answer.note


def test_an_answer_can_be_undone_before_it_is_saved(rig: Rig) -> None:
    op = rig.operator(
        [
            ("Are the arm and shoulder", b"s"),
            ("Save this answer", b"u"),
            ("Are the arm and shoulder", b"c"),
            ("Save this answer", b"\r"),
        ]
    )
    answer = rig.flow.ask_outcome(TRIAL_1, 1, None, None)
    op.finish()
    assert (answer.outcome, answer.answered_by) == ("caught", "operator")


def test_changing_the_last_answer_is_an_amendment_keeping_the_original(rig: Rig) -> None:
    from types import SimpleNamespace

    rig.flow.attempt_ended(
        TRIAL_1, SimpleNamespace(attempt=1, outcome="success", answered_by="operator")
    )
    op = rig.operator(
        [
            ("Ready", b"c"),
            ("Change the answer to", b"m"),
            ("Why change 'success' to 'missed'", b"sleeve was on the forearm only\r"),
            ("Ready", b"g"),
        ]
    )
    assert rig.flow.gate(PLAN.trial(2), 1) is Go.GO
    op.finish()
    (dev,) = rig.session.entries
    assert dev["event"] == "deviation" and dev["kind"] == "amendment"
    assert (dev["index"], dev["attempt"], dev["original"], dev["amended"]) == (
        1, 1, "success", "missed"
    )  # fmt: skip
    assert dev["reason"] == "sleeve was on the forearm only"


def test_enter_does_not_start_a_trial(rig: Rig) -> None:
    prompt = rig.flow.ready_prompt(TRIAL_1, 1)
    from trialrunner.console.keys import decode

    for key in decode(b"\r", text_mode=False):
        prompt.handle(key)
    assert not prompt.done and "press g" in prompt.error
    for key in decode(b"g", text_mode=False):
        prompt.handle(key)
    assert prompt.result == "go"


def test_esc_at_why_end_early_cancels_the_end(rig: Rig) -> None:
    rig.status.quit_requested = True
    op = rig.operator([("End the session", b"y"), ("Why end early", b"\x1b"), ("Ready", b"g")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    assert rig.session.entries == []
    assert "end of session cancelled" in rig.status.message


def test_a_pause_is_journaled_with_its_length(rig: Rig) -> None:
    rig.status.pause_requested = True
    op = rig.operator([("Paused", b"p"), ("Ready", b"g")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    kinds = [(e["event"], e["kind"]) for e in rig.session.entries]
    assert kinds == [("note", "pause"), ("note", "pause_end")]
    assert rig.session.entries[1]["paused_s"] >= 0


def test_outcome_not_answered_before_an_interrupt_is_interrupted(rig: Rig) -> None:
    threading.Timer(0.2, rig.bridge.close).start()
    answer = rig.flow.ask_outcome(TRIAL_1, 1, None, None)
    assert (answer.outcome, answer.answered_by) == ("interrupted", "engine")


def test_the_pull_runs_from_the_lead_in_to_the_shoulder(rig: Rig) -> None:
    from trialrunner.inputs.rig import Workcell

    rig.flow.workcell = Workcell(fist_x_cm=60, lead_in_cm=5)
    start, length = rig.flow.along(TRIAL_1) or (0.0, 0.0)
    assert start == pytest.approx(0.55)
    assert length == pytest.approx(0.05 + PARTICIPANT.arm_length_cm / 100)


def test_instructions_name_the_fist_height_garment_and_method(rig: Rig) -> None:
    text = plain(rig.flow.instructions(TRIAL_1, 1))
    assert f"show the fist at {PARTICIPANT.fist_height_cm:g} cm" in text
    assert "gown: hospital gown, short wide sleeve" in text
    assert "5 cm above the fist" in text and "Next: trial 1 of 3" in text


PAPER = Protocol.model_validate(
    yaml.safe_load((TINY.parents[3] / "protocols/erickson2018-dressing.yaml").read_text())
)
PAPER_PLAN = plan_session(PAPER, "SIM02", 2, seed=1)


def test_every_ready_screen_of_the_paper_study_fits_80x24(rig: Rig) -> None:
    from trialrunner.console.view import Snapshot, prompt_screen
    from trialrunner.types import SafetyStop

    flow = OperatorFlow(
        rig.bridge,
        SessionStatus(len(PAPER_PLAN.trials)),
        rig.engine,  # type: ignore[arg-type]
        PAPER,
        PARTICIPANT,
        simulated=False,
    )
    stop = SafetyStop(StopReason.FORCE_LIMIT, 1.0, "|F| = 10.42 N over the 10 N limit", 10.42)
    kinds = set()
    for trial in PAPER_PLAN.trials:
        kinds.add(trial.kind)
        prompt = flow.ready_prompt(trial, 2)
        snap = Snapshot(
            "erickson2018-dressing",
            "P07",
            "session-01",
            total=51,
            done=50,
            stop=stop,
            message="stop acknowledged (FORCE LIMIT)",
        )
        lines = plain(prompt_screen(snap, prompt.render())).rstrip("\n").split("\n")
        assert len(lines) <= 24, (trial.index, len(lines))
        assert max(map(len, lines)) <= 80
    assert kinds == {"practice", "trial", "demo", "calibration"}


def test_a_halt_between_go_and_the_attempt_start_stays_latched(rig: Rig) -> None:
    """Only an acknowledgement clears a stop: a halt pressed after "go" is still
    latched when the attempt starts (Session no longer clears it), so nothing moves."""
    from trialrunner.console.flow import ConsoleScene
    from trialrunner.engine.scene import NoScene

    scene = ConsoleScene(NoScene(), rig.status)
    scene.flow = rig.flow
    scene.begin_trial(TRIAL_1, 1)
    assert rig.engine.monitor.stopped is None  # no halt: the attempt goes ahead

    rig.engine.abort("the operator pressed the halt key")  # the key thread, after "go"
    scene.begin_trial(TRIAL_1, 2)
    stop = rig.engine.monitor.stopped
    assert stop is not None and stop.reason is StopReason.OPERATOR
    assert rig.engine.monitor.command(rig.robot.pose().moved(dz=0.01)).sent is None


def test_the_last_allowed_attempt_says_so(rig: Rig) -> None:
    from types import SimpleNamespace

    trial = PLAN.trial(1)
    rig.flow.attempt_ended(
        trial, SimpleNamespace(attempt=1, outcome="aborted", answered_by="engine")
    )
    assert rig.status.message == "trial 1 attempt 1: aborted"
    last = trial.repeat.max_attempts
    rig.flow.attempt_ended(
        trial, SimpleNamespace(attempt=last, outcome="aborted", answered_by="engine")
    )
    assert "no attempts left" in rig.status.message and not rig.status.running
