"""What the console prints around a session: the header, a consent refusal, the end."""

from __future__ import annotations

from pathlib import Path

from rich.console import Console
from rich.panel import Panel
from rich.text import Text

from trialrunner.console.printouts import print_attempts, print_summary
from trialrunner.errors import SessionError
from trialrunner.inputs.loader import LoadedRig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.model import StudyInfo
from trialrunner.session.session import Session

EXIT_OK, EXIT_REFUSED, EXIT_INTERRUPTED = 0, 1, 130


def refuse_consent(
    console: Console, refusal: str | None, outcome: str = "Nothing was opened or written."
) -> bool:
    """Say why the participant may not take part (``refusal``, ``console/preflight.py``),
    and ``outcome``; True if refused (False, printing nothing, if ``refusal`` is None)."""
    if refusal is None:
        return False
    console.print(
        Panel(Text(refusal, style="bold"), title="SESSION REFUSED: CONSENT", border_style="bold")
    )
    console.print(outcome)
    return True


def finish(
    console: Console,
    folder: Path,
    session: Session,
    error: BaseException | None,
    interrupted: bool,
) -> int:
    console.print()
    if error is not None:
        console.print(
            Panel(
                Text(
                    # a SessionError says what happened and what to do; anything else is a bug
                    str(error)
                    if isinstance(error, SessionError)
                    else f"The session stopped on an internal error: {error!r}\nThe robot "
                    "was halted. The journal is resumable.",
                    style="bold",
                ),
                title="SESSION ERROR",
                border_style="bold",
            )
        )
    print_attempts(console, session)
    print_summary(console, folder)
    console.print(f"Files: {folder}/ (journal.jsonl, session.json, one .mcap per attempt)")
    if session.ended_early or error is not None:
        console.print(
            Text(
                f"The session is not finished. Continue it with:  trialrunner resume {folder}",
                style="bold",
            )
        )
    if error is not None:
        return EXIT_REFUSED
    if interrupted:
        return EXIT_INTERRUPTED
    # 0 only when the plan ran: a session ended early (with its reason, said above and
    # journaled) is not a success to a script that runs the console
    return EXIT_REFUSED if session.ended_early else EXIT_OK


def print_header(
    console: Console, study: StudyInfo, who: Participant, rig: LoadedRig, *, simulated: bool,
    in_the_loop: bool, from_registry: bool,
) -> None:  # fmt: skip
    console.print(Text.assemble(("trialrunner run", "bold"), f" · {study.id} v{study.version}"))
    console.print(
        f"Participant {who.id} (#{who.number}) · arm {who.arm_length_cm:g} cm · "
        f"fist height {who.fist_height_cm:g} cm · rig {rig.rig.id}"
        + (" [SIMULATED]" if simulated else "")
    )
    if in_the_loop:
        console.print(
            Text(
                "REHEARSAL: robot in the loop. The real robot moves; the participant and "
                "sensors are simulated. Keep a hand on the emergency stop.",
                style="bold",
            )
        )
    if not from_registry:
        console.print("Simulated participant: no consent needed (no person takes part).")
    else:
        console.print(
            f"Consent: given on form version {who.consent.form_version} (required "
            f"{study.consent_form_version}): OK"
        )
