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
    from trialrunner.session.resume import open_for_resume

    resumable = open_for_resume(args.session)
    live = options_from(args)
    manifest = resumable.store.manifest
    rehearsal = bool(manifest.get("robot_in_the_loop")) or "rehearsal" in manifest
    if live.enabled and manifest.get("dry_run") and not rehearsal and args.pace is None:
        resumable.store.close()
        flag = "--foxglove" if live.foxglove is not None else "--lsl"
        raise InputError(f"{flag}: a live dry run runs at a watchable pace; give --pace (e.g. 1)")
    err = Console(stderr=True)
    announce = partial(err.print, markup=False, highlight=False)
    if resumable.interrupted is not None:
        index, attempt = resumable.interrupted
        err.print(f"trial {index} attempt {attempt} was interrupted: its file is kept")
    if manifest.get("robot_in_the_loop") and manifest.get("dry_run"):  # emulate session
        from trialrunner.modes.robot_rehearsal import resume_robot_rehearsal

        # commits once the robot is back; the person acknowledges every stop
        folder = resume_robot_rehearsal(resumable, live, announce, terminal_prompt)
        return _verdict(folder, args.json, err)
    if "rehearsal" in resumable.store.manifest:  # emulated devices: start them again
        from trialrunner.modes.emulated_rehearsal import resume_rehearsal

        folder = resume_rehearsal(resumable, live, announce)  # no operator to confirm
        return _verdict(folder, args.json, err)
    if not resumable.store.manifest.get("dry_run"):
        from trialrunner.console.app import resume_live

        code: int = resume_live(resumable, args.pace, live)
        return code
    from trialrunner.modes.dry_run import resume_dry_run

    session = resume_dry_run(resumable, args.pace, live, announce)  # no operator to confirm
    print_summary([session], as_json=args.json)
    err.print(f"session complete: {session}")
    return 0


def _verdict(folder: Path, as_json: bool, err: Console) -> int:
    """Exit 0 only when the plan ran; 1 with the reason otherwise (``verdict.py``)."""
    print_summary([folder], as_json=as_json)
    code, verdict = session_verdict(folder)
    err.print(f"rehearsal {'complete' if code == 0 else 'NOT complete'}: {verdict}: {folder}",
              markup=False, highlight=False)  # fmt: skip
    return code
