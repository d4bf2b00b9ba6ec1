"""A stop acknowledged by the person at the terminal, where a real robot is in the loop.

No software clears a stop of a real arm: in the robot-in-the-loop rehearsal (no
console) the session pauses at every stop and asks the person through ``Prompt``,
a callable the mode is given (the CLI's reads the terminal). Nobody to ask (stdin
not a terminal: ``Prompt`` returns None) or any answer but the one asked for: the
stop stays latched and the session ends, resumably.

After ``halt_failed`` the software could not stop the arm: nothing moves until the
person types that the hardware emergency stop was used and the arm checked
(``HARDWARE_CONFIRMATION``); the confirmation is journaled
(``note kind=hardware_stop_confirmed``) besides the acknowledgement itself. The
console asks the same (``hardware_stop_first``) on any rig whose robot is real, its
prompt a line the operator types, and a resumed session puts a stop its earlier run
left unacknowledged to the same question before anything moves
(``earlier_stop_cleared``). ``PersonAtTheTerminal`` is the rehearsal's ``Operator``
made of these rules.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from trialrunner.recording.journal import SessionState
from trialrunner.session.session import Acknowledge, Session
from trialrunner.session.spec import Operator
from trialrunner.types import SafetyStop, StopReason

# Shows the question, returns what the person typed; None: nobody can answer.
Prompt = Callable[[str], str | None]
Journal = Callable[..., None]  # Session.journal

PERSON = "person at the terminal"
HARDWARE_CONFIRMATION = "hardware stop used"


def nobody(question: str) -> str | None:
    """The prompt of a process with no terminal: every stop ends the session, resumably."""
    return None


def person_acknowledges(prompt: Prompt, journal: Journal) -> Acknowledge:
    """The ``acknowledge`` hook that asks the person (``journal``: the session's)."""

    def ask(stop: SafetyStop) -> str | None:
        answer = prompt(
            f"STOP ({stop.reason}): {stop.detail}\n"
            "The arm is halted. Is it clear of everything, and may the session go on "
            "(it first rises to the clearance height)? [y/N] "
        )
        return PERSON if _said(answer, ("y", "yes")) else None

    return hardware_stop_first(prompt, journal, ask)


def hardware_stop_first(
    prompt: Prompt, journal: Journal, otherwise: Acknowledge, by: str = PERSON
) -> Acknowledge:
    """The ``acknowledge`` hook wherever a real robot is in the loop: ``halt_failed``
    is cleared only by ``by`` typing ``HARDWARE_CONFIRMATION`` at ``prompt``
    (journaled); every other stop is put to ``otherwise`` (the console: the operator's
    acknowledge key). The rehearsal and the console share this one rule."""

    def acknowledge(stop: SafetyStop) -> str | None:
        if stop.reason is StopReason.HALT_FAILED:
            return confirm_hardware_stop(prompt, journal, stop, by)
        return otherwise(stop)

    return acknowledge


def confirm_hardware_stop(
    prompt: Prompt, journal: Journal, stop: SafetyStop, by: str = PERSON
) -> str | None:
    """Ask ``by`` to type that the hardware stop was used and the arm checked; ``by``
    if they did (journaled ``note kind=hardware_stop_confirmed``), else None."""
    answer = prompt(
        f"HALT FAILED: {stop.detail}\n"
        "The software could not stop the arm. Press the hardware emergency stop now if you "
        "have not, check the arm, and re-enable it.\n"
        f"Type '{HARDWARE_CONFIRMATION}' to go on (anything else ends the session, "
        "resumably): "
    )
    if not _said(answer, (HARDWARE_CONFIRMATION,)):
        return None
    fields: dict[str, Any] = {"stop_reason": str(stop.reason), "by": by}
    journal("note", kind="hardware_stop_confirmed", text=f"{by}: {answer}", **fields)
    return by


def _said(answer: str | None, accepted: tuple[str, ...]) -> bool:
    return answer is not None and answer.strip().lower() in accepted


def unacknowledged_stop(entries: list[dict[str, Any]]) -> SafetyStop | None:
    """The stop a previous run of the session ended on without anyone acknowledging
    it (an attempt that ended in a stop, a stop between attempts, an interrupted
    attempt); None if the last stop was acknowledged or there was none."""
    found: SafetyStop | None = None
    for e in entries:
        event, kind = e.get("event"), e.get("kind")
        reason = e.get("stop_reason")
        if event == "trial_end" and reason not in (None, str(StopReason.COMPLETED)):
            where = f"trial {e.get('index')} attempt {e.get('attempt')}"
            found = SafetyStop(StopReason(reason), 0.0, f"{where} ended in {reason} earlier")
        elif event == "note" and kind == "stop_between_attempts" and reason:
            found = SafetyStop(StopReason(reason), 0.0, f"{e.get('text')} (an earlier run)")
        elif event == "note" and kind == "stop_acknowledged":
            found = None
    return found


def earlier_stop_cleared(session: Session, acknowledge: Acknowledge) -> bool:
    """On resume, before anything moves: the stop an earlier run ended on without an
    acknowledgement is put to ``acknowledge``; journaled ``stop_acknowledged`` or
    ``resume_declined``. True if there was none or it was cleared."""
    stop = unacknowledged_stop(session.store.entries())
    if stop is None:
        return True
    by = acknowledge(stop)
    if by is None:
        text = f"the earlier stop was not acknowledged: {stop.detail}"
        session.journal("note", kind="resume_declined", stop_reason=str(stop.reason), text=text)
        return False
    session.journal("note", kind="stop_acknowledged", stop_reason=str(stop.reason), by=by,
                    text=f"stop acknowledged by the {by}: {stop.detail}")  # fmt: skip
    return True


class PersonAtTheTerminal(Operator):
    """A real arm moves, so the person at the terminal (never the software) clears
    every stop; on resume, a stop the earlier run left latched is put to them before
    anything moves."""

    def __init__(self, prompt: Prompt) -> None:
        self.prompt = prompt
        self.session: Session | None = None
        self._acknowledge = person_acknowledges(prompt, self._journal)

    def _journal(self, *args: Any, **fields: Any) -> None:
        assert self.session is not None, "a stop is acknowledged inside a session"
        self.session.journal(*args, **fields)

    def acknowledge(self, stop: SafetyStop) -> str | None:
        return self._acknowledge(stop)

    def attach(self, session: Session) -> None:
        self.session = session

    def run(self, session: Session, state: SessionState | None) -> None:
        if state is not None and not earlier_stop_cleared(session, self.acknowledge):
            session.ended_early = True  # nothing moves: the stop was not cleared
            return
        session.run(state)
