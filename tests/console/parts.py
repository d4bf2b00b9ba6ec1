"""The console's worker-side parts on the real safety monitor and engine data path.

``rig`` (the fixture in ``conftest.py``) wires an ``OperatorFlow`` to a real
``SafetyMonitor`` over a robot that holds still, the real ``Streams`` recording into
memory, and a plan of the test protocol; ``Operator`` is a thread that plays the
operator, answering each prompt the bridge shows by its title.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from trialrunner.clock import SimClock
from trialrunner.console.flow import OperatorFlow
from trialrunner.console.keys import decode
from trialrunner.console.prompts import Bridge
from trialrunner.console.status import SessionStatus
from trialrunner.devices.base import RobotAdapter
from trialrunner.engine.params import SensorModel
from trialrunner.engine.streams import Streams
from trialrunner.inputs.participant import simulated_participant
from trialrunner.inputs.protocol.model import Protocol, SafetySpec, SensorModelSpec
from trialrunner.inputs.protocol.plan import Plan, plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.recording.journal import SessionState
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import Pose, StopReason

from .term import TINY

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

    def interrupt(self, detail: str) -> None:  # as Engine.interrupt
        self.abort(detail)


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
    monitor: Any = None
    state: SessionState = field(default_factory=SessionState)

    acknowledger: Any = None  # the flow's acknowledge hook, as Session has it

    def resolve_stop(self) -> bool:  # as Session.resolve_stop (no devices to recover)
        stop = self.monitor.stopped
        by = self.acknowledger(stop)
        if by is None or not self.monitor.acknowledge(stop):
            return False
        self.journal("note", kind="stop_acknowledged", stop_reason=str(stop.reason), by=by)
        return True

    def journal(self, event: str, **fields: Any) -> None:
        self.entries.append({"event": event, **fields})

    ended_early: bool = False

    def request_redo(self, index: int, reason: str) -> None:  # as Session.request_redo
        if index in self.pending_redos():
            return
        self.journal("deviation", kind="redo", index=index, reason=reason)
        self.redos.append((index, reason))

    def pending_redos(self) -> list[int]:
        return [index for index, _ in self.redos]

    def cancel_redo(self, index: int, reason: str) -> bool:
        for r in self.redos:
            if r[0] == index:
                self.redos.remove(r)
                self.journal("deviation", kind="redo_cancelled", index=index, reason=reason)
                return True
        return False

    def end_early(self) -> None:
        self.ended_early = True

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


@contextmanager
def make_rig() -> Iterator[Rig]:
    clock = SimClock()
    robot = StillRobot()
    with robot:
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
        session = SessionSide(monitor=monitor)
        session.acknowledger = flow.acknowledge
        flow.attach(session)  # type: ignore[arg-type]
        yield Rig(flow, bridge, status, engine, session, robot, recorder)
