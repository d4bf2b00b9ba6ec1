"""The operator at the console, as the session's ``Operator``: the rig check and the
go, the halt keys, the outcome question and every acknowledgement, and the live view
around the run.

``modes/run_request.py`` prepares the session (``Prepared``: the checked files, who
takes part, the plan); ``modes/console.py`` builds the console's ``SessionSpec`` with
this operator in it and hands it to ``run_spec``; everything the operator sees and
presses is here and in the modules it uses (flow, keys, prompts, view).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from rich.console import Console
from rich.text import Text

from trialrunner.console.app import Labels, LiveUI
from trialrunner.console.flow import ConsoleOutcomes, ConsoleScene, OperatorFlow
from trialrunner.console.framing import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_REFUSED,
    finish,
    print_header,
)
from trialrunner.console.keys import KeyReader
from trialrunner.console.preflight import check_rig
from trialrunner.console.printouts import confirm_start, print_plan, print_report, resumed_text
from trialrunner.console.prompts import Bridge
from trialrunner.console.session import operator_hooks
from trialrunner.console.status import SessionStatus
from trialrunner.console.steps import ConsoleAnswers
from trialrunner.devices.base import DeviceError
from trialrunner.engine import Scene
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.rig_kinds import is_robot_in_the_loop
from trialrunner.recording.base import RecordTap
from trialrunner.recording.journal import SessionState
from trialrunner.session.assembly import Ran, Runtime
from trialrunner.session.conductor import Conductor
from trialrunner.session.person import earlier_stop_cleared, hardware_stop_first
from trialrunner.session.session import Acknowledge, Session, SessionHooks
from trialrunner.session.spec import Operator
from trialrunner.sim.participants import SimParticipant
from trialrunner.types import SafetyStop, StopReason

__all__ = ["HALT_DETAIL", "OPERATOR", "ConsoleOperator", "Prepared"]
HALT_DETAIL = "the operator pressed the halt key"
OPERATOR = "operator"  # who acknowledges at the console (the journal's ``by``)


@dataclass
class Prepared:
    """The session the console is about to run: the checked files, who takes part and
    their plan, and (on a simulated rig) their simulated body."""

    loaded: LoadedProtocol
    rig: LoadedRig
    participant: Participant
    plan: Plan
    sim: SimParticipant | None  # the simulated body, on a simulated rig
    sim_seed: int | None
    from_registry: bool = True  # False for SIM01 …: no person, no consent
    new_session: dict[str, Any] | None = None  # journaled: why a new one, despite which

    def operator(self, console: Console) -> ConsoleOperator:
        return ConsoleOperator(console, self.loaded, self.rig, self.participant, self.plan,
                               from_registry=self.from_registry,
                               new_session=self.new_session)  # fmt: skip


class ConsoleOperator(Operator):
    """The operator at the console: the rig check and the go, the halt keys, the
    outcome question and every acknowledgement, the live view around the run.

    ``new_session`` (journaled as a deviation) says why a new session was started
    despite an unfinished one; ``from_registry`` is False for a simulated participant
    (no person, no consent)."""

    def __init__(
        self,
        console: Console,
        loaded: LoadedProtocol,
        rig: LoadedRig,
        participant: Participant,
        plan: Plan,
        *,
        from_registry: bool = True,
        new_session: dict[str, Any] | None = None,
    ) -> None:
        self.console = console
        self.loaded, self.rig, self.participant, self.plan = loaded, rig, participant, plan
        self.from_registry = from_registry
        self.new_session = new_session
        self.status = SessionStatus(len(plan.trials))
        self.bridge = Bridge()
        self.outcomes = ConsoleOutcomes()
        self.answers = ConsoleAnswers(self.bridge, self.confirm_end)
        self.keys = KeyReader(on_halt=lambda: None)  # nothing to halt until the rig is open
        self.simulated = bool(rig.rig.simulated)
        self.scene: ConsoleScene | None = None
        self.flow: OperatorFlow | None = None
        self.rig_open = False
        self.code = EXIT_OK
        self.error: BaseException | None = None
        # a real arm: halt_failed takes the typed hardware-stop confirmation (session/person.py)
        self.real_robot = rig.rig.robot.driver != "sim"
        self._acknowledge: Acknowledge | None = None

    @property
    def interrupted(self) -> bool:
        return self.status.interrupted

    def scene_for(self, inner: Scene) -> ConsoleScene:
        """The world's scene, as the live view sees it (what the operator is told)."""
        self.scene = ConsoleScene(inner, self.status)
        return self.scene

    def session(self, run: Callable[[Callable[[str], None]], Ran]) -> int:
        """The header, then ``run`` (``run_spec`` of the console's spec, given where
        to say the live outputs' lines) with the keys read, then the end of session;
        the exit code."""
        rig = self.rig.rig
        print_header(self.console, self.loaded.protocol.study, self.participant, self.rig,
                     simulated=self.simulated, in_the_loop=is_robot_in_the_loop(rig),
                     from_registry=self.from_registry)  # fmt: skip
        say = partial(self.console.print, markup=False, highlight=False)
        with self.keys:
            try:
                ran = run(say)
            except (DeviceError, OSError) as exc:
                if self.rig_open:
                    raise
                self.console.print(Text(f"RIG NOT READY: a device could not be opened: {exc}\n"
                                        "Nothing was written.", style="bold"))  # fmt: skip
                return EXIT_REFUSED
        if ran.folder is None or ran.session is None:
            return self.code
        try:
            return finish(self.console, ran.folder, ran.session, self.error, self.interrupted)
        except OSError:  # the terminal is gone (SSH dropped): the files are complete anyway
            return EXIT_INTERRUPTED

    # ---- the Operator interface (called by run_spec) ---------------------------------
    def opened(self, rt: Runtime) -> None:
        self.rig_open = True
        engine, status = rt.engine, self.status

        def halt() -> None:  # space and Esc, from the key thread: halt first, count after
            engine.abort(HALT_DETAIL)
            status.count_halt()

        self.keys.on_halt = halt
        self.keys.on_hold = rt.monitor.halt
        self.flow = OperatorFlow(self.bridge, self.status, rt.engine, self.loaded.protocol,
                                 self.participant, simulated=self.simulated,
                                 workcell=self.rig.rig.workcell)  # fmt: skip

    def ready(self, rt: Runtime, state: SessionState | None) -> bool:
        """Rig check, plan, the operator's go; False (and ``code``) if not starting."""
        self.console.print("Rig check (about 1 s) ...")
        report = check_rig(rt, self.loaded.protocol.safety.force_limit_n)
        print_report(self.console, report)
        if not report.ok:
            self.console.print(Text("RIG CHECK FAILED: the session will not start. Nothing "
                                    "was written.", style="bold"))  # fmt: skip
            self.code = EXIT_REFUSED
            return False
        print_plan(self.console, self.plan, state)
        if not confirm_start(self.console, self.keys):
            self.console.print("Not started. Nothing was written.")
            return False
        return True

    def _flow(self) -> OperatorFlow:
        assert self.flow is not None, "the flow exists once the rig is open"
        return self.flow

    def acknowledge(self, stop: SafetyStop) -> str | None:
        assert self._acknowledge is not None, "a stop is acknowledged inside a session"
        by = self._acknowledge(stop)
        if by is not None and stop.reason is StopReason.HALT_FAILED:
            self.status.message = "hardware stop confirmed: checking the robot's link and state"
        return by

    def hooks(self) -> SessionHooks:
        return operator_hooks(self._flow())

    def taps(self) -> Sequence[RecordTap]:
        return [self._flow().tap]

    def attach(self, session: Session) -> None:
        flow = self._flow()
        flow.attach(session)
        self._acknowledge = flow.acknowledge
        if self.real_robot:
            self._acknowledge = hardware_stop_first(
                flow.typed_answer, session.journal, flow.acknowledge, by=OPERATOR
            )
        assert self.scene is not None
        self.scene.flow = flow
        self.outcomes.flow = flow

    def conducted(self, conductor: Conductor | None) -> None:
        self._flow().measures = conductor  # format /2: the last rating can be changed

    def confirm_end(self) -> bool:
        """Ending the session from a step: confirmed, with the reason (journaled)."""
        return self._flow().confirm_end()

    def run(self, session: Session, state: SessionState | None) -> None:
        flow = self._flow()
        if state is None and self.new_session is not None:  # despite an unfinished session
            session.journal("deviation", kind="new_session", **self.new_session)
        elif state is not None:
            flow.resumed(state)
        resumed = "" if state is None else resumed_text(self.plan, state)
        labels = Labels(self.loaded.protocol.study.id, self.participant.id,
                        session.store.dir.name, self.simulated, resumed=resumed)  # fmt: skip
        ui = LiveUI(self.console, self.keys, self.bridge, self.status, session.engine, flow.tap,
                    labels)  # fmt: skip
        self.error = ui.run(lambda: self._run(session, state))

    def _run(self, session: Session, state: SessionState | None) -> None:
        """A real arm's session resumed: the stop its earlier run ended on is put to
        the operator (after halt_failed, the typed confirmation) before anything moves."""
        cleared = state is None or not self.real_robot
        if not cleared and not earlier_stop_cleared(session, self.acknowledge):
            session.end_early()  # nothing moved: the stop was not cleared
            return
        session.run(state)
