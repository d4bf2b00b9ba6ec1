"""``trialrunner resume SESSION_DIR``: continue a session after a crash or power loss."""

from __future__ import annotations

import argparse
from functools import partial
from pathlib import Path
from typing import Any

from rich.console import Console

from trialrunner.cli.output import print_summary
from trialrunner.cli.verdict import session_verdict, terminal_prompt
from trialrunner.errors import InputError
from trialrunner.live.outputs import add_arguments, options_from


def register(sub: Any) -> None:
    p = sub.add_parser(
        "resume",
        help="continue an interrupted session (live or dry run)",
        description="Close the attempt that was in progress as 'interrupted' (its partial "
        "recording is kept), then continue the session with the same plan (dry runs, live "
        "sessions and rehearsals), with its live outputs if --foxglove or --lsl is given again. "
        "Refuses if the protocol or the rig changed (exit 2), or if another process has the "
        "session open (exit 1).",
    )
    p.add_argument("session", type=Path, help="the session folder (with session.json)")
    p.add_argument("--pace", type=float, metavar="X", help="simulated rigs: X × real time")
    p.add_argument("--json", action="store_true", help="print the session's summary as JSON")
    add_arguments(p.add_argument_group("live outputs"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trialrunner.modes.resume import resume, watchable
    from trialrunner.session.resume import open_for_resume

    resumable = open_for_resume(args.session)
    live = options_from(args)
    if live.enabled and watchable(resumable) and args.pace is None:
        resumable.store.close()
        flag = "--foxglove" if live.foxglove is not None else "--lsl"
        raise InputError(f"{flag}: a live dry run runs at a watchable pace; give --pace (e.g. 1)")
    err = Console(stderr=True)
    announce = partial(err.print, markup=False, highlight=False)
    if resumable.interrupted is not None:
        index, attempt = resumable.interrupted
        err.print(f"trial {index} attempt {attempt} was interrupted: its file is kept")
    mode = resumable.mode
    done = resume(resumable, args.pace, live, announce, prompt=terminal_prompt)
    if isinstance(done, int):  # the console: the operator saw the summary on screen
        return done
    if mode in ("emulated_rehearsal", "robot_rehearsal"):
        return _verdict(done, args.json, err)
    print_summary([done], as_json=args.json)
    err.print(f"session complete: {done}")
    return 0


def _verdict(folder: Path, as_json: bool, err: Console) -> int:
    """Exit 0 only when the plan ran; 1 with the reason otherwise (``verdict.py``)."""
    print_summary([folder], as_json=as_json)
    code, verdict = session_verdict(folder)
    err.print(f"rehearsal {'complete' if code == 0 else 'NOT complete'}: {verdict}: {folder}",
              markup=False, highlight=False)  # fmt: skip
    return code
