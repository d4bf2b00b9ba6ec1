"""What the operator is asked and when (the worker side), with a scripted operator.

The flow runs against the real safety monitor, the real engine data path
(``Streams``, recording into memory) and a plan of the test protocol; a thread
plays the operator, answering each prompt the bridge shows by its title.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
import yaml

from trialrunner.clock import SimClock
from trialrunner.console.flow import OperatorFlow, SessionStatus
from trialrunner.console.keys import decode
from trialrunner.console.prompts import Bridge
from trialrunner.console.session import Go
from trialrunner.devices.base import RobotAdapter
from trialrunner.engine.streams import Streams
from trialrunner.params import SafetyLimits, SensorModel
from trialrunner.participant import simulated_participant
from trialrunner.protocol.model import Protocol, SafetySpec, SensorModelSpec
from trialrunner.protocol.plan import Plan, plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.types import Pose, StopReason

from .term import TINY, plain

PROTOCOL = Protocol.model_validate(yaml.safe_load(TINY.read_text()))
PARTICIPANT = simulated_participant("SIM01")
PLAN = plan_session(PROTOCOL, "SIM01", 1, seed=3)


class StillRobot(RobotAdapter):
    """Holds still at one pose; counts halts."""

    def __init__(self) -> None:
        super().__init__("robot")
        self.halts = 0

    def _open_device(self) -> None: ...
    def _close_device(self) -> None: ...
    def pose(self) -> Pose:
        return Pose((0.55, -0.5, 1.0))

    def _move_to(self, target: Pose) -> None: ...
    def _halt(self) -> None:
        self.halts += 1


@dataclass
class EngineParts:
    """The parts of the engine the flow reads: clock, monitor, data path."""

    clock: SimClock
    monitor: Any
    streams: Streams
    phase: str = "idle"

    def abort(self, detail: str = "operator halt") -> None:  # as Engine.abort
        self.monitor.trip(StopReason.OPERATOR, self.clock.now(), detail)


@dataclass
class Store:
    dir: Path = Path("/nonexistent")

    def attempt_path(self, index: int, attempt: int) -> Path:
        return self.dir / f"trial-{index:03d}-a{attempt}.mcap"


@dataclass
class SessionSide:
    """What the flow asks of the session: journal, redo, progress."""

    plan: Plan = PLAN
    store: Store = field(default_factory=Store)
    entries: list[dict[str, Any]] = field(default_factory=list)
    redos: list[tuple[int, str]] = field(default_factory=list)
    last_index: int | None = None

    def journal(self, event: str, **fields: Any) -> None:
        self.entries.append({"event": event, **fields})

    def request_redo(self, index: int, reason: str) -> None:
        self.journal("deviation", kind="redo", index=index, reason=reason)
        self.redos.append((index, reason))

    def next_attempt(self, index: int) -> int:
        return 2

    def done_count(self) -> int:
        return 1


class Operator(threading.Thread):
    """Answers prompts in order: (title pattern, keys) pairs; ``on`` runs a side effect."""

    def __init__(self, bridge: Bridge, script: list[tuple[str, bytes]], on: Any = None) -> None:
        super().__init__(daemon=True)
        self.bridge, self.script, self.on = bridge, script, on
        self.seen: list[str] = []
        self.error: str | None = None

    def run(self) -> None:
        for pattern, keys in self.script:
            prompt = self.bridge.next(timeout=5.0)
            if prompt is None or not re.search(pattern, prompt.title):
                self.error = f"expected {pattern!r}, got {prompt and prompt.title!r}"
                self.bridge.close()
                return
            self.seen.append(prompt.title)
            if self.on is not None:
                self.on(prompt.title)
            for key in decode(keys, text_mode=prompt.text_mode):
                prompt.handle(key)

    def finish(self) -> None:
        self.join(5.0)
        assert self.error is None, self.error
        assert not self.is_alive()


@dataclass
class Rig:
    flow: OperatorFlow
    bridge: Bridge
    status: SessionStatus
    engine: EngineParts
    session: SessionSide
    robot: StillRobot
    recorder: MemoryRecorder

    def operator(self, script: list[tuple[str, bytes]], on: Any = None) -> Operator:
        op = Operator(self.bridge, script, on)
        op.start()
        return op


@pytest.fixture
def rig() -> Iterator[Rig]:
    clock = SimClock()
    robot = StillRobot()
    with robot:
        from trialrunner.safety import SafetyMonitor

        monitor = SafetyMonitor(robot, SafetyLimits.from_spec(SafetySpec()), clock,
                                max_speed_m_s=0.25)  # fmt: skip
        model = SensorModel.from_spec(SensorModelSpec())
        streams = Streams(monitor, model, clock.to_ns)
        recorder = MemoryRecorder()
        streams.begin(recorder, model)
        engine = EngineParts(clock, monitor, streams)
        bridge, status = Bridge(), SessionStatus(len(PLAN.trials))
        flow = OperatorFlow(bridge, status, engine, PROTOCOL, PARTICIPANT,  # type: ignore[arg-type]
                            simulated=True)  # fmt: skip
        session = SessionSide()
        flow.attach(session)  # type: ignore[arg-type]
        yield Rig(flow, bridge, status, engine, session, robot, recorder)


TRIAL_1 = PLAN.trial(1)


def test_a_latched_stop_is_acknowledged_before_the_next_go(rig: Rig) -> None:
    rig.engine.monitor.trip(StopReason.FORCE_LIMIT, 1.0, "|F| = 12 N over the 10 N limit")
    op = rig.operator([("Acknowledge the stop", b"a"), ("Ready", b"\r")])
    assert rig.flow.gate(TRIAL_1, 2) is Go.GO
    op.finish()
    assert op.seen == ["Acknowledge the stop", "Ready?"]
    assert rig.engine.monitor.stopped is None


def test_a_halt_while_the_ready_prompt_is_open_needs_acknowledging(rig: Rig) -> None:
    def halt_on_ready(title: str) -> None:
        if title == "Ready?" and rig.engine.monitor.stopped is None and not halted:
            halted.append(1)
            rig.engine.monitor.trip(StopReason.OPERATOR, 0.0, "operator halt")

    halted: list[int] = []
    op = rig.operator([("Ready", b"\r"), ("Acknowledge", b"a"), ("Ready", b"\r")], halt_on_ready)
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
    op = rig.operator([("End the session", b"n"), ("Ready", b"\r")])
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    assert rig.session.entries == []


def test_p_during_a_trial_pauses_before_the_next(rig: Rig) -> None:
    rig.status.pause_requested = True
    op = rig.operator([("Paused", b"n"), ("Note", b"gown re-folded\r"), ("Paused", b"p"),
                       ("Ready", b"\r")])  # fmt: skip
    assert rig.flow.gate(TRIAL_1, 1) is Go.GO
    op.finish()
    (note,) = rig.session.entries
    assert note["event"] == "note" and note["text"] == "gown re-folded"
    assert note["during_trial"] is False


def test_redo_at_the_ready_prompt(rig: Rig) -> None:
    rig.session.last_index = 1
    op = rig.operator([("Ready", b"r"), (r"Redo trial 1 .* as attempt 2: why", b"arm moved\r")])
    assert rig.flow.gate(PLAN.trial(2), 1) is Go.REDO
    op.finish()
    assert rig.session.redos == [(1, "arm moved")]


def test_redo_before_any_trial_ran_is_refused_with_a_message(rig: Rig) -> None:
    op = rig.operator([("Ready", b"r"), ("Ready", b"\r")])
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
    events = [(t, m) for t, m in rig.recorder.topic("/events") if m["name"] == "note"]
    assert events == [(12.5, events[0][1])] and events[0][1]["message"] == "sleeve caught"
    (note,) = rig.session.entries
    assert note["t_ns"] == rig.engine.clock.to_ns(12.5)
    assert (note["index"], note["attempt"], note["file"]) == (1, 1, "trial-001-a1.mcap")


def test_outcome_answer_with_a_suggestion(rig: Rig) -> None:
    op = rig.operator([("Are the arm and shoulder", b"c")])
    answer = rig.flow.ask_outcome(TRIAL_1, 1, "caught", "success")
    op.finish()
    assert (answer.outcome, answer.answered_by) == ("caught", "operator")
    assert "suggested caught" in answer.note


def test_outcome_not_answered_before_an_interrupt_is_interrupted(rig: Rig) -> None:
    threading.Timer(0.2, rig.bridge.close).start()
    answer = rig.flow.ask_outcome(TRIAL_1, 1, None, None)
    assert (answer.outcome, answer.answered_by) == ("interrupted", "engine")


def test_the_pull_runs_from_the_lead_in_to_the_shoulder(rig: Rig) -> None:
    from trialrunner.rig import Workcell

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

    flow = OperatorFlow(rig.bridge, SessionStatus(len(PAPER_PLAN.trials)), rig.engine,  # type: ignore[arg-type]
                        PAPER, PARTICIPANT, simulated=False)  # fmt: skip
    stop = SafetyStop(StopReason.FORCE_LIMIT, 1.0, "|F| = 10.42 N over the 10 N limit", 10.42)
    kinds = set()
    for trial in PAPER_PLAN.trials:
        kinds.add(trial.kind)
        prompt = flow.ready_prompt(trial, 2)
        snap = Snapshot("erickson2018-dressing", "P07", "session-01", total=51, done=50,
                        stop=stop, message="stop acknowledged (FORCE LIMIT)")  # fmt: skip
        lines = plain(prompt_screen(snap, prompt.render())).rstrip("\n").split("\n")
        assert len(lines) <= 24, (trial.index, len(lines))
        assert max(map(len, lines)) <= 80
    assert kinds == {"practice", "trial", "demo", "calibration"}


def test_a_halt_between_go_and_the_attempt_start_is_not_lost(rig: Rig) -> None:
    """Session clears the monitor as the attempt starts; a halt pressed just before
    that must still stop the attempt before anything moves."""
    from trialrunner.console.flow import ConsoleScene
    from trialrunner.engine.scene import NoScene

    scene = ConsoleScene(NoScene(), rig.status)
    scene.flow = rig.flow
    rig.status.halts_at_go = rig.status.halts
    scene.begin_trial(TRIAL_1, 1)
    assert rig.engine.monitor.stopped is None  # no halt: the attempt goes ahead

    rig.status.count_halt()  # the key thread: pressed after "go" ...
    rig.engine.monitor.clear()  # ... and Session cleared the latch as the attempt began
    scene.begin_trial(TRIAL_1, 2)
    stop = rig.engine.monitor.stopped
    assert stop is not None and stop.reason is StopReason.OPERATOR
