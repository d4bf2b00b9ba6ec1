"""``trialrunner run``: a live session, with a participant in the chair.

The console itself lives in ``trialrunner.console``; this module only parses the
arguments. Exit codes: 0 done (or not started), 1 refused (consent, rig check) or
stopped on an error, 2 bad input, 130 interrupted (the session is resumable).
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path
from typing import Any

from rich.console import Console

from trialrunner.live.outputs import add_arguments, options_from

DEFAULT_REGISTRY = Path("participants")
DEFAULT_OUT = Path("data")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "run",
        help="run a live session for one participant from the operator console",
        description="Run a protocol's session live: consent and rig checks, then each "
        "trial with its instructions, a live view, halt/note/pause/redo keys and the "
        "outcome question. Space or Esc halts the robot at any time.",
    )
    p.add_argument("protocol", type=Path, help="protocol YAML file")
    p.add_argument(
        "--participant",
        required=True,
        metavar="ID",
        help="registry ID (e.g. P07), or SIM01 … on a simulated rig",
    )
    p.add_argument("--rig", required=True, type=Path, help="rig YAML file")
    p.add_argument(
        "--participants",
        type=Path,
        default=DEFAULT_REGISTRY,
        metavar="DIR",
        help=f"participant registry folder (default {DEFAULT_REGISTRY}/)",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=DEFAULT_OUT,
        metavar="DIR",
        help=f"where session folders are written (default {DEFAULT_OUT}/)",
    )
    p.add_argument(
        "--pace",
        type=float,
        metavar="X",
        help="simulated rig only: run the clock at X × real time (default 1)",
    )
    p.add_argument(
        "--seed",
        type=int,
        metavar="S",
        help="plan seed (default: random, recorded); for a simulated participant SIMnn, the "
        "simulation seed (default 0) from which its plan seed derives, as in a dry run",
    )
    p.add_argument(
        "--session",
        type=int,
        default=1,
        metavar="N",
        help="which of the participant's sessions (format /2 designs with several; default 1)",
    )
    p.add_argument(
        "--new-session",
        metavar="REASON",
        help="start a new session although this participant has an unfinished one (which "
        "run otherwise offers to resume); the reason is journaled",
    )
    add_arguments(p.add_argument_group("live outputs"))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trialrunner.cli.output import absolute_input, check_output_dir
    from trialrunner.modes.console import RunRequest, run_session

    check_output_dir(args.out)  # before the rig check opens any device
    request = RunRequest(
        protocol=absolute_input(args.protocol, "protocol"),  # resume may run from elsewhere
        rig=absolute_input(args.rig, "--rig"),
        participant=args.participant,
        participants_dir=args.participants,
        out=args.out,
        pace=args.pace,
        seed=args.seed,
        live=options_from(args),
        session=args.session,
        new_session=args.new_session,
    )
    if isinstance(sys.stdout, io.TextIOWrapper):  # a terminal without UTF-8 shows '?', not a crash
        sys.stdout.reconfigure(errors="replace")
    return run_session(request, Console())
