"""A session described once: what every mode decides, and nothing it may copy.

Six ways run a session (the dry run, the emulated rehearsal, the robot-in-the-loop
rehearsal, the console, resume of any of them, the sweep). Each is a short recipe in
``trialrunner.modes`` that fills in a ``SessionSpec``: who takes part, the plan, the
clock, the world or the devices' contexts, the scene, who decides outcomes and
answers questions, who acknowledges a stop, the live outputs and the mode. One
function (``session.assembly.run_spec``) opens and runs any spec, so a new step
kind, a live output or a journal field is wired in one place.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal, get_args

from trialrunner.clock import Clock
from trialrunner.devices.registry import Role
from trialrunner.engine import OutcomeSource, Scene
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.live.outputs import LiveOptions
from trialrunner.recording.base import RecordTap
from trialrunner.recording.journal import SessionState
from trialrunner.recording.store import SessionStore
from trialrunner.session.answers import AnswerSource
from trialrunner.session.session import SIMULATED_OPERATOR, Session, SessionHooks
from trialrunner.types import SafetyStop

if TYPE_CHECKING:
    from trialrunner.session.conductor import Conductor
    from trialrunner.session.runtime import Runtime

Mode = Literal["dry_run", "emulated_rehearsal", "robot_rehearsal", "console", "sweep"]
MODES: tuple[Mode, ...] = get_args(Mode)


class Operator:
    """Who stands at the rig: the gate before a session starts, the acknowledgement of
    a stop, and how the session is run. This base is the simulated operator of dry
    runs, rehearsals and sweeps: always ready, it acknowledges every stop as the
    simulated operator (the journal says so) and runs the session in this thread.
    The console's operator (``console/operator.py``) overrides every method."""

    def opened(self, rt: Runtime) -> None:
        """The devices are open (keys may now halt the robot)."""

    def ready(self, rt: Runtime, state: SessionState | None) -> bool:
        """Start? (the console: rig check, plan, the operator's go). False: nothing
        is written and nothing moves."""
        return True

    def acknowledge(self, stop: SafetyStop) -> str | None:
        return SIMULATED_OPERATOR

    def hooks(self) -> SessionHooks:
        return SessionHooks()

    def taps(self) -> Sequence[RecordTap]:
        return ()

    def attach(self, session: Session) -> None:
        """The session exists (the console's flow is pointed at it)."""

    def conducted(self, conductor: Conductor | None) -> None:
        """The protocol's conductor on this session (None: a format /1 plan), e.g. for
        the console to change the last answer."""

    def run(self, session: Session, state: SessionState | None) -> None:
        session.run(state)


SIMULATED = Operator()


@dataclass(frozen=True, slots=True)
class SessionSpec:
    """Everything that makes one session, as data. ``run_spec`` opens and runs it:
    ``started_first`` (emulators the drivers connect to, a dry run's fault injector:
    closed after the devices), the devices (``context`` for every role, ``contexts``
    per role), ``on_open``, the operator's gate, the live outputs, the session folder
    (``store_class``, then ``on_store``), the session on its hooks, the protocol's
    steps and measures (``conduct``), ``session_start``, and the run (inside
    ``while_running``)."""

    mode: Mode
    loaded: LoadedProtocol
    rig: LoadedRig
    participant: Participant
    plan: Plan
    clock: Clock
    scene: Scene
    outcomes: OutcomeSource
    answers: AnswerSource
    operator: Operator = SIMULATED
    context: object | None = None  # what every device gets (default: the clock)
    contexts: Mapping[Role, object] | None = None
    dry_run: bool = True  # no real participant
    extra: Mapping[str, Any] = field(default_factory=dict)  # what the mode adds to session.json
    live: LiveOptions | None = None  # --foxglove / --lsl
    live_pace: float | None = None  # a paced simulated clock's rate, for the live outputs
    attempts: int | None = None  # end (resumably) after this many attempts
    reconnect: bool = False  # a robot lost in an attempt reconnects before the next one
    progress: Callable[[int, int], None] | None = None  # (trials done, planned) per attempt
    started_first: tuple[AbstractContextManager[Any], ...] = ()
    on_open: Callable[[Runtime], None] | None = None
    while_running: Callable[[Runtime], AbstractContextManager[Any]] | None = None
    store_class: type[SessionStore] = SessionStore
    on_store: Callable[[SessionStore], None] | None = None

    @property
    def source(self) -> str:
        """The live outputs' source name."""
        return f"{self.loaded.protocol.study.id}.{self.participant.id}"

    def session_start(self) -> dict[str, Any]:
        """The ``session_start`` entry's fields: one shape in every mode."""
        return {
            "participant": self.participant.id,
            "seed": self.plan.seed,
            "dry_run": self.dry_run,
            "mode": self.mode,
            "session": self.plan.session,
        }
