"""Resume dispatches on the manifest's mode: each mode continues its own sessions.

A session is continued by the recipe that started it (``Resumable.mode``: the
manifest's ``mode``, inferred for sessions recorded before it was written), so a
resumed session has the same world, operator and outputs as the first run.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from rich.console import Console

from trialrunner.live.outputs import LiveOptions
from trialrunner.session.person import Prompt, nobody
from trialrunner.session.resume import Resumable

Announce = Callable[[str], None]


def resume(
    r: Resumable,
    pace: float | None = None,
    live: LiveOptions | None = None,
    announce: Announce | None = None,
    console: Console | None = None,
    prompt: Prompt = nobody,
) -> Path | int:
    """Continue ``r``: the session folder once it ran, or (the console, where the
    operator decides) the console's exit code."""
    mode = r.mode
    if mode == "console":
        from trialrunner.modes.console import resume_session

        return resume_session(r, console or Console(), pace, live)
    if mode == "robot_rehearsal":
        from trialrunner.modes.robot_rehearsal import resume_robot_rehearsal

        # commits once the robot is back; the person (``prompt``) clears every stop
        return resume_robot_rehearsal(r, live, announce, prompt)
    if mode == "emulated_rehearsal":
        from trialrunner.modes.emulated_rehearsal import resume_rehearsal

        return resume_rehearsal(r, live, announce)  # no operator to confirm
    from trialrunner.modes.dry_run import resume_dry_run  # a dry run, or a sweep's session

    return resume_dry_run(r, pace, live, announce)


def watchable(r: Resumable) -> bool:
    """Whether live outputs need ``--pace``: a simulated clock runs as fast as it can."""
    return r.mode in ("dry_run", "sweep")
