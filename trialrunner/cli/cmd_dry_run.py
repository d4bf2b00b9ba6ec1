"""``trialrunner dry-run``: whole sessions for simulated participants, then the summary."""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from functools import partial
from pathlib import Path
from typing import Any

from rich.console import Console

from trialrunner.cli.output import check_output_dir, new_run_dir, print_summary
from trialrunner.errors import InputError
from trialrunner.inputs.simulable import sim_problems
from trialrunner.live.outputs import add_arguments, options_from

DEFAULT_RIG = Path("rigs/sim.yaml")


def register(sub: Any) -> None:
    p = sub.add_parser(
        "dry-run",
        help="run whole sessions for simulated participants and print the study summary",
        description="Run the protocol for simulated participants on the simulated rig "
        "(same engine, safety monitor and recorder as a live session), then summarize.",
    )
    p.add_argument("protocol", type=Path, help="protocol YAML file")
    who = p.add_mutually_exclusive_group()
    who.add_argument(
        "--participants", type=int, metavar="N", help="simulate SIM01…SIMnn (default 1)"
    )
    who.add_argument("--participant", nargs="+", metavar="ID", help="simulated IDs (SIM03 …)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole dry run (default 0)")
    p.add_argument(
        "--workers", type=int, default=os.cpu_count() or 1, metavar="K",
        help="parallel processes, one session each (default: one per core)",
    )  # fmt: skip
    p.add_argument("--pace", type=float, metavar="X", help="run the clock at X × real time")
    p.add_argument(
        "--session",
        type=int,
        default=1,
        metavar="N",
        help="which of each participant's sessions (format /2 designs with several; default 1)",
    )
    p.add_argument("--rig", type=Path, default=DEFAULT_RIG, help="simulated rig (rigs/sim.yaml)")
    p.add_argument("--out", type=Path, help="output folder (default: a new folder in runs/)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument(
        "--sim-constant", action="append", default=[], metavar="NAME=VALUE",
        help="override one simulation constant, e.g. garment.hang_fraction=0.9 (fitted 0.75; "
        "0.9 makes 15 cm open-loop starts succeed) (repeatable; "
        "the names, values and provenance are in docs/validation.md); recorded in each "
        "session's manifest",
    )  # fmt: skip
    p.add_argument(
        "--fault", action="append", default=None, metavar='"T DEVICE COMMAND"',
        help="inject a fault at T s of session time, e.g. '30 ati-rdt freeze 1' (repeatable; "
        "the language of `emulate session --fault`, the simulated faults are listed below); "
        "the session runs with the watchdog's checks on the simulated clock and writes "
        "fault-probe.jsonl (what the arm received) into its folder",
    )  # fmt: skip
    p.add_argument(
        "--check", action="store_true",
        help="with --fault: check each session as a campaign does (docs/safety.md) and "
        "print every violation; exit 1 if there is one",
    )  # fmt: skip
    live = p.add_argument_group("live outputs (one participant, with --pace)")
    add_arguments(live)
    p.set_defaults(func=run)
    p.more_help = _fault_help


def _fault_help() -> str:
    from trialrunner.sim.faults import fault_help

    return fault_help()


def _faults(args: argparse.Namespace) -> tuple[str, ...] | None:
    from trialrunner.sim.faults import parse_fault

    if args.fault is None:
        if args.check:
            raise InputError("--check checks a session run with --fault")
        return None
    for item in args.fault:
        try:
            parse_fault(item)
        except ValueError as exc:
            raise InputError(f"--fault {item!r}: {exc}") from None
    return tuple(args.fault)


def _constants(args: argparse.Namespace) -> Any:
    from trialrunner.sim.constants import DEFAULT, parse_override

    overrides = dict(parse_override(text) for text in args.sim_constant)
    return DEFAULT.with_overrides(overrides)


def _numbers(args: argparse.Namespace) -> list[int]:
    from trialrunner.sim.participants import parse_sim_id

    if args.participant:
        numbers = []
        for pid in args.participant:
            try:
                numbers.append(parse_sim_id(pid))
            except ValueError:
                msg = f"--participant {pid}: dry runs use simulated IDs SIM01, SIM02, …"
                raise InputError(msg) from None
        return numbers
    count = args.participants if args.participants is not None else 1
    if count < 1:
        raise InputError("--participants must be at least 1")
    return list(range(1, count + 1))


def run(args: argparse.Namespace) -> int:
    from trialrunner.inputs.loader import check_against_rig, load_protocol, load_rig
    from trialrunner.inputs.protocol.plan import session_count
    from trialrunner.modes.dry_run import DryRunJob

    if args.workers < 1:
        raise InputError("--workers must be at least 1")
    if args.pace is not None and args.pace <= 0:
        raise InputError("--pace must be positive")
    numbers = _numbers(args)
    live = options_from(args)
    if live.enabled and (len(numbers) != 1 or args.pace is None):
        flag = "--foxglove" if live.foxglove is not None else "--lsl"
        raise InputError(
            f"{flag}: a live dry run is one participant at a watchable pace; "
            "give one --participant and --pace (e.g. --participant SIM01 --pace 1)"
        )
    faults = _faults(args)
    out = check_output_dir(args.out or new_run_dir("dry-run"))
    constants = _constants(args)
    # bad input fails here, before anything is written
    rig = load_rig(args.rig)
    real = [role for role in ("robot", "capacitive", "force_torque")
            if getattr(rig.rig, role).driver != "sim"]  # fmt: skip
    if real:
        raise InputError(
            f"{args.rig}: dry runs need every device simulated ({', '.join(real)} not 'sim'); "
            "rehearse a rig with real drivers with `trialrunner emulate session` or `run`"
        )
    loaded = load_protocol(args.protocol)
    # everything the rig, the engine or the simulator cannot do, each at its field, once
    found = {(p.path, p.line): p for p in [*check_against_rig(loaded, rig), *sim_problems(loaded)]}
    if found:
        raise InputError(sorted(found.values(), key=lambda p: (p.line, p.col)))
    if not 1 <= args.session <= session_count(loaded.protocol):
        raise InputError(f"--session {args.session}: the protocol has "
                         f"{session_count(loaded.protocol)} session(s)")  # fmt: skip
    jobs = [
        DryRunJob(
            args.protocol,
            args.rig,
            out,
            n,
            args.seed,
            args.pace,
            constants,
            args.session,
            live if live.enabled else None,
            faults,
        )
        for n in numbers
    ]
    workers = min(args.workers, len(jobs))
    err = Console(stderr=True)
    started = time.perf_counter()
    try:
        sessions = _run_jobs(jobs, workers, err, quiet=args.json)
    except KeyboardInterrupt:
        _interrupted(err, out)
        return EXIT_INTERRUPTED
    ran = time.perf_counter()
    print_summary(sessions, as_json=args.json)
    done = time.perf_counter()
    times = f"{ran - started:.1f} s wall, the summary {done - ran:.1f} s ({done - started:.1f} s)"
    err.print(f"{len(sessions)} session(s) in {times}; recordings in {out}/")
    code = _ended_early(err, sessions)
    if args.check and _violations(err, sessions):
        return 1
    return code


def _ended_early(err: Console, sessions: list[Path]) -> int:
    """0 only when every session ran its plan; else 1, naming each and why."""
    from trialrunner.recording.journal import read_journal

    code = 0
    for folder in sessions:
        entries = read_journal(folder / "journal.jsonl")
        if any(e.get("event") == "session_end" for e in entries):
            continue
        code = 1
        why = [e for e in entries if e.get("event") in ("deviation", "trial_end")]
        last = why[-1] if why else {}
        reason = last.get("reason") or last.get("stop_reason") or "it ended early"
        err.print(f"{folder}: did not run its plan ({reason}); continue with: "
                  f"trialrunner resume {folder}", highlight=False, soft_wrap=True)  # fmt: skip
    return code


def _violations(err: Console, sessions: list[Path]) -> bool:
    from trialrunner.campaign.check import check_session

    found = False
    for folder in sessions:
        result = check_session(folder)
        for v in result.violations:
            found = True
            err.print(f"{folder}: VIOLATION {v}", highlight=False, soft_wrap=True)
        if result.ok:
            err.print(f"{folder}: checks passed ({len(result.faults)} fault(s))",
                      highlight=False, soft_wrap=True)  # fmt: skip
    return found


EXIT_INTERRUPTED = 130


def _interrupted(err: Console, out: Path) -> None:
    """Ctrl-C: where the sessions are and how to finish each one that is not done."""
    from trialrunner.analysis.sessions import find_sessions, read_session

    err.print(f"\ninterrupted: the sessions so far are in {out}/", highlight=False, soft_wrap=True)
    folders = find_sessions([out]) if out.is_dir() else []
    unfinished = [f for f in folders if not read_session(f).complete]
    for folder in unfinished:
        err.print(f"  continue with:  trialrunner resume {folder}", highlight=False, soft_wrap=True)
    if not unfinished:
        err.print("  (no session was left unfinished)", highlight=False, soft_wrap=True)


def _run_jobs(jobs: list[Any], workers: int, err: Console, *, quiet: bool) -> list[Path]:
    from trialrunner.cli.progress import Reporter
    from trialrunner.modes.dry_run import run_participant

    with Reporter("dry run", len(jobs), "sessions", console=err, quiet=quiet) as progress:
        if workers == 1:
            sessions = []
            for job in jobs:
                say = partial(err.print, markup=False, highlight=False, soft_wrap=True)
                sessions.append(run_participant(job, announce=say))
                progress.update(len(sessions))
            return sessions
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(run_participant, job) for job in jobs]
            for n, _ in enumerate(as_completed(futures), start=1):
                progress.update(n)
            return [f.result() for f in futures]
