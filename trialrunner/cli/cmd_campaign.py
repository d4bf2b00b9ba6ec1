"""``trialrunner campaign``: many dry runs under random faults, each checked."""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError

DESCRIPTION = """\
Run a fault campaign: the campaign file's sessions (dry runs of its protocol on its
simulated rig), each under faults drawn at random for it (kind, onset, duration),
on the simulated clock; then check every session from its journal and its fault
probe: the fault halted the arm within the detector's documented window, no command
reached the arm between a latched stop and its acknowledgement, no attempt was lost
or duplicated, the exit code says what happened, and a killed or interrupted session
resumes and completes. Prints a table by fault kind and, for every violation, one
command that reproduces that session exactly. Results are kept in OUT/results.jsonl
as sessions finish: the same command again resumes the campaign.

Exit codes: 0 no violation, 1 violations found, 2 bad input."""


def register(sub: Any) -> None:
    p = sub.add_parser(
        "campaign",
        help="run sessions under random faults and check every one (safety and data)",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("campaign", type=Path, help="campaign file (format trialrunner.campaign/1; "
                   "docs/safety.md, docs/campaign.schema.json)")  # fmt: skip
    p.add_argument("--out", type=Path, required=True,
                   help="output folder (results.jsonl, the sessions); the same --out "
                   "again resumes the campaign")  # fmt: skip
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="N",
                   help="local processes, one session each (default: one per core); with "
                   "--ray local, the CPUs of the local Ray instance")  # fmt: skip
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="run the sessions as Ray tasks: 'local' (the default when given "
                   "without a value) starts a local Ray instance; an address joins that "
                   "cluster (its nodes need trialrunner and a shared --out)")  # fmt: skip
    p.add_argument(
        "--sessions",
        type=int,
        metavar="N",
        help="run only the first N sessions of the file (a smaller campaign)",
    )
    p.add_argument("--json", action="store_true", help="print the table and violations as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from trialrunner.campaign.model import load_campaign
    from trialrunner.campaign.report import markdown, table, violation_lines, violations
    from trialrunner.campaign.runner import run_campaign
    from trialrunner.inputs.files import read_text

    if args.workers < 1:
        raise InputError("--workers must be at least 1")
    campaign = load_campaign(args.campaign)
    if args.sessions is not None:
        if args.sessions < 1:
            raise InputError("--sessions must be at least 1")
        campaign = campaign.model_copy(update={"sessions": min(args.sessions, campaign.sessions)})
    started = time.perf_counter()

    def progress(done: int, total: int) -> None:
        if not args.json:
            sys.stderr.write(f"\r{done}/{total} sessions")
            sys.stderr.flush()

    text = read_text(args.campaign)
    rows = run_campaign(campaign, text, args.out, workers=args.workers, ray=args.ray,
                        progress=progress)  # fmt: skip
    wall = time.perf_counter() - started
    found = violations(rows)
    if args.json:
        listed = [{"session": r["number"], "violation": v, "repro": r.get("repro")}
                  for r, v in found]  # fmt: skip
        print(json.dumps({"sessions": len(rows), "wall_s": round(wall, 1), "table": table(rows),
                          "violations": listed}))  # fmt: skip
    else:
        sys.stderr.write("\n")
        print(markdown(rows))
        print(f"\n{len(rows)} sessions, {len(found)} violation(s); {wall:.1f} s wall this run")
        for line in violation_lines(rows):
            print(line)
    return 1 if found else 0
