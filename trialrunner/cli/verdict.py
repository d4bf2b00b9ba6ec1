"""What a session's exit code says, and the terminal prompt of a robot-in-the-loop rehearsal.

Exit 0 only when the plan ran: ``session_end`` is journaled and every trial that was
run has an attempt that did not end in a fault (or an interruption). Otherwise exit
1, with the reason on stderr: the session ended early (a stop nobody acknowledged, a
device that did not recover, ``--attempts``), or a trial ran out of attempts.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

from trialrunner.recording.journal import read_journal

EXIT_PLAN_RAN, EXIT_PLAN_NOT_RUN = 0, 1
NOT_DONE = frozenset({"fault", "interrupted"})


def session_verdict(folder: Path) -> tuple[int, str]:
    """(exit code, one line saying what happened) for the session in ``folder``."""
    entries = read_journal(folder / "journal.jsonl")
    last: dict[int, str] = {}
    for e in entries:
        if e.get("event") == "trial_end":
            last[int(e["index"])] = str(e["outcome"])
    failed = sorted(i for i, outcome in last.items() if outcome in NOT_DONE)
    if not any(e.get("event") == "session_end" for e in entries):
        return EXIT_PLAN_NOT_RUN, f"the session ended early: {_why(entries)}; resume it with " \
            f"`trialrunner resume {folder}`"  # fmt: skip
    if failed:
        listed = ", ".join(str(i) for i in failed)
        return EXIT_PLAN_NOT_RUN, f"trial(s) {listed} ended without a result (every attempt " \
            "faulted or was interrupted)"  # fmt: skip
    return EXIT_PLAN_RAN, f"the plan ran: {len(last)} trials"


def _why(entries: list[dict[str, Any]]) -> str:
    for e in reversed(entries):
        event, kind = e.get("event"), e.get("kind")
        if event == "deviation":
            return str(e.get("reason") or kind)
        if event == "note" and kind in ("resume_declined", "robot_reconnect", "step_ended"):
            return str(e.get("text"))
        if event == "trial_end" and e.get("stop_reason") not in (None, "completed"):
            where = f"trial {e['index']} attempt {e['attempt']}"
            return (f"{where} stopped ({e['stop_reason']}) and the stop was not "
                    "acknowledged, or the attempt limit was reached")  # fmt: skip
    return "stopped before the plan's end (the attempt limit, or the operator)"


def terminal_prompt(question: str) -> str | None:
    """Ask the person at this terminal; None when stdin is not a terminal (nobody to ask)."""
    if not sys.stdin.isatty():
        sys.stderr.write(f"{question}\n(no terminal to answer on: the session pauses, "
                         "resumably)\n")  # fmt: skip
        return None
    sys.stderr.write(question)
    sys.stderr.flush()
    line = sys.stdin.readline()
    return line.rstrip("\n") if line else None
