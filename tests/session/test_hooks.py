"""Session's public hooks, the one way a stop is cleared, and record taps, on a real
session of the simulated rig (the dry run's assembly, real MCAP files on disk)."""

from __future__ import annotations

import json
import logging
from collections import Counter
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pytest

from trialrunner.engine import AttemptResult
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.recording.reader import read_messages
from trialrunner.session.session import Go, SessionHooks, simulated_operator
from trialrunner.types import SafetyStop, StopReason

from .simsession import sim_session


def journal(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]


def test_hooks_are_called_in_order_and_the_session_ends(tmp_path: Path) -> None:
    calls: list[tuple[Any, ...]] = []

    def before(trial: PlannedTrial, attempt: int) -> Go:
        calls.append(("before", trial.index, attempt))
        return Go.GO

    def after(trial: PlannedTrial, result: AttemptResult) -> None:
        calls.append(("after", trial.index, result.attempt))

    def at_end() -> Go:
        calls.append(("at_end",))
        return Go.END

    hooks = SessionHooks([before], [after], at_end=[at_end], on_end=[lambda c: calls.append(c)])
    with sim_session(tmp_path, hooks=hooks, acknowledge=simulated_operator) as s:
        s.session.run()
    assert calls == [
        ("before", 1, 1), ("after", 1, 1), ("before", 2, 1), ("after", 2, 1), ("at_end",), True,
    ]  # fmt: skip
    assert journal(s.folder)[-1]["event"] == "session_end"


class CommandCounter:
    """A record tap counting motion commands sent to the robot."""

    def __init__(self) -> None:
        self.commands = 0
        self.sources: list[str] = []

    def __call__(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if topic == "/command":
            self.commands += 1
            self.sources.append(str(message["source"]))


def test_a_stop_is_cleared_only_by_an_acknowledgement_and_nothing_moves_before_it(
    tmp_path: Path,
) -> None:
    counter = CommandCounter()
    seen: dict[str, Any] = {}

    def stop_mid_attempt(topic: str, t: float, message: Mapping[str, Any]) -> None:
        if topic == "/controller" and "stop" not in seen:  # the first controller step
            rt = s.runtime
            rt.monitor.trip(StopReason.OPERATOR, t, "the operator pressed the halt key")
            seen["stop"] = (counter.commands, rt.robot.pose())

    def ack(stop: SafetyStop) -> str | None:
        assert s.runtime.monitor.stopped is stop  # still latched: nobody else cleared it
        seen["ack"] = (counter.commands, s.runtime.robot.pose(), len(counter.sources))
        return "operator"

    with sim_session(tmp_path, acknowledge=ack, taps=[counter, stop_mid_attempt]) as s:
        s.session.run()
    commands_at_stop, pose_at_stop = seen["stop"]
    commands_at_ack, pose_at_ack, n = seen["ack"]
    assert commands_at_ack == commands_at_stop  # no retreat, no transit before the ack
    assert pose_at_ack.position == pytest.approx(pose_at_stop.position, abs=1e-4)
    assert counter.sources[n] == "transit"  # after the ack, the retreat comes first
    entries = journal(s.folder)
    (acked,) = [e for e in entries if e.get("kind") == "stop_acknowledged"]
    assert (acked["by"], acked["stop_reason"]) == ("operator", "operator")
    ends = [e for e in entries if e["event"] == "trial_end"]
    assert [(e["index"], e["attempt"], e["outcome"]) for e in ends][:2] == [
        (1, 1, "aborted"), (1, 2, "success"),
    ]  # fmt: skip
    # the acknowledgement is journaled between the stopped attempt and the next start
    order = [e.get("kind") or e["event"] for e in entries]
    i = order.index("stop_acknowledged")
    assert order[i - 1] == "trial_end" and order[i + 1] == "trial_start"


def test_without_an_acknowledgement_the_session_ends_resumably(tmp_path: Path) -> None:
    def stop_in_first_attempt(topic: str, t: float, message: Mapping[str, Any]) -> None:
        if topic == "/controller" and s.runtime.monitor.stopped is None and not s.session.results:
            s.runtime.monitor.trip(StopReason.FORCE_LIMIT, t, "|F| = 12 N over the 10 N limit")

    with sim_session(tmp_path, taps=[stop_in_first_attempt]) as s:  # nobody acknowledges
        s.session.run()
        assert s.runtime.monitor.stopped is not None  # still latched as the session ends
    events = [e["event"] for e in journal(s.folder)]
    assert events.count("trial_start") == 1 and "session_end" not in events
    assert s.session.ended_early


def test_a_redo_asked_for_before_an_attempt_runs_first(tmp_path: Path) -> None:
    redos: list[tuple[int, int, str]] = []

    def before(trial: PlannedTrial, attempt: int) -> Go:
        if trial.index == 2 and not redos:
            s.session.request_redo(1, "sleeve twisted")
            return Go.REDO
        return Go.GO

    hooks = SessionHooks([before], on_redo=[lambda t, a, r: redos.append((t.index, a, r))])
    with sim_session(tmp_path, hooks=hooks, acknowledge=simulated_operator) as s:
        s.session.run()
    assert redos == [(1, 2, "sleeve twisted")]
    starts = [(e["index"], e["attempt"]) for e in journal(s.folder) if e["event"] == "trial_start"]
    assert starts == [(1, 1), (1, 2), (2, 1)]


def test_taps_see_every_recorded_message_and_a_raising_tap_is_dropped(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    seen: Counter[str] = Counter()
    raised: list[str] = []

    def good(topic: str, t: float, message: Mapping[str, Any]) -> None:
        seen[topic] += 1

    def bad(topic: str, t: float, message: Mapping[str, Any]) -> None:
        raised.append(topic)
        raise RuntimeError("a broken live sink")

    with caplog.at_level(logging.ERROR), sim_session(tmp_path, taps=[bad, good]) as s:
        s.session.run()
    recorded: Counter[str] = Counter()
    files = sorted(s.folder.glob("trial-*.mcap")) + sorted(s.folder.glob("session-run*.mcap"))
    assert len(files) == 3  # two attempts and the session-level recording
    for f in files:
        recorded.update(topic for topic, _, _ in read_messages(f))
    assert seen == recorded and recorded["/ft"] > 100
    assert len(raised) == 1  # dropped after it raised once
    assert "record tap" in caplog.text and "dropped" in caplog.text
    ends = [e for e in journal(s.folder) if e["event"] == "trial_end"]
    assert all(e["stop_reason"] == "completed" for e in ends)  # safety never saw the tap
