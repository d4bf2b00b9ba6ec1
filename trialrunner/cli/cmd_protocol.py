"""``trialrunner protocol check|plan|schema``: validate protocols, show a session's plan.

The output is a contract scripts rely on (issue 2): ``check`` prints one ``OK`` line
per valid file, and per problem ``FILE:LINE:COL: field.path: message`` on stderr with
exit 2; ``plan --json`` prints exactly ``protocol_sha256``, ``seed``, ``participant``
and ``trials`` (each with the keys of ``PlannedTrial.summary()``); format /2 adds
``session``, ``group``, ``block_order``, ``steps``, ``stopping_rules`` and per trial
``task`` and ``after_trial`` (/2.1: ``vocabulary``, ``pull_end_cm``, and
``design_session`` when sessions are ordered). Notes (not errors) go to stderr.
"""

from __future__ import annotations

import argparse
import json
import secrets
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from rich import box
from rich.console import Console, JustifyMethod
from rich.table import Table

from trialrunner.errors import InputError, Problem, report_input_error
from trialrunner.inputs.loader import (
    LoadedProtocol,
    LoadedRig,
    check_against_rig,
    load_protocol,
    load_rig,
    resolve_participant,
)
from trialrunner.inputs.participant import MAX_NUMBER, Participant, simulated_participant
from trialrunner.inputs.protocol.design import StoppingRule
from trialrunner.inputs.protocol.model import FORMAT_21, Protocol
from trialrunner.inputs.protocol.plan import (
    Plan,
    PlannedTrial,
    plan_session,
    session_count,
)
from trialrunner.inputs.schema import MODELS, schema_text
from trialrunner.inputs.simulable import sim_notes
from trialrunner.inputs.upgrade import upgrade

EXIT_OK, EXIT_BAD_INPUT = 0, 2
MAX_SEED = 2**63 - 1
KIND_NAMES = {
    "practice": ("practice trial", "practice trials"),
    "trial": ("trial", "trials"),
    "demo": ("demo", "demos"),
    "calibration": ("calibration sweep", "calibration sweeps"),
}


def _counts(plan: Plan) -> str:
    counts = Counter(t.kind for t in plan.trials)
    return ", ".join(
        f"{counts[k]} {one if counts[k] == 1 else many}"
        for k, (one, many) in KIND_NAMES.items()
        if counts[k]
    )


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "protocol",
        help="check, plan, upgrade a protocol; print its schema",
        description="Work with protocol files before running them: check them, print the "
        "plan of one participant's session, upgrade an older format, or print the JSON "
        "Schema of the file formats.",
    )
    sub = parser.add_subparsers(dest="protocol_command", metavar="ACTION")
    sub.required = True

    check = sub.add_parser(
        "check",
        help="validate protocol files",
        description="Validate protocol files: every problem with its file, line and field, "
        "exit 2 on the first file that fails; with --rig, also against that rig's hard "
        "maxima.",
    )
    check.add_argument(
        "files", nargs="+", type=Path, metavar="FILE", help="protocol files (a folder: its *.yaml)"
    )
    check.add_argument("--rig", type=Path, help="also check against this rig's hard maxima")
    check.set_defaults(func=run_check)

    plan = sub.add_parser(
        "plan",
        help="the trials of one participant's session, in order",
        description="Print the plan of one participant's session: the trials in order with "
        "their conditions and the steps between them, as a run or dry run would do them.",
    )
    plan.add_argument("file", type=Path, metavar="FILE", help="the protocol")
    who = plan.add_mutually_exclusive_group(required=True)
    who.add_argument("--participant", metavar="ID", help="registry ID, or SIM01… (simulated)")
    who.add_argument(
        "--participant-number",
        type=_positive_int,
        metavar="N",
        help="plan for enrollment number N (a simulated participant, SIM0N)",
    )
    plan.add_argument(
        "--participants", type=Path, metavar="DIR", help="registry folder (default participants/)"
    )
    plan.add_argument(
        "--seed", type=_seed, metavar="S", help="seed for randomized orders (default: chosen)"
    )
    plan.add_argument(
        "--session",
        type=_positive_int,
        default=1,
        metavar="N",
        help="which of the participant's sessions (format /2 designs with several; default 1)",
    )
    plan.add_argument("--json", action="store_true", help="machine-readable output")
    plan.set_defaults(func=run_plan)

    upgrade = sub.add_parser(
        "upgrade",
        help="rewrite a format /1 or /2 protocol as /2.1 (checked to plan identically)",
        description="Print FILE as a trialrunner.protocol/2.1 file (comments and layout "
        "kept; a comment on the format line is dropped, and comments naming the old format "
        "name the new one), after checking that it plans exactly the same trials for "
        "participants 1-6 and three seeds. Notes on stderr say what the file still needs "
        "before a dry run can simulate it. With --write, replace FILE instead.",
    )
    upgrade.add_argument("file", type=Path, metavar="FILE", help="a format /1 or /2 protocol")
    upgrade.add_argument("--write", action="store_true", help="replace FILE with the result")
    upgrade.set_defaults(func=run_upgrade)

    schema = sub.add_parser(
        "schema",
        help="JSON Schema of the file format, to stdout",
        description="Print the JSON Schema of a file format (for editors that validate YAML "
        "as you type).",
    )
    schema.add_argument(
        "kind",
        nargs="?",
        default="protocol",
        choices=sorted(MODELS),
        help="which file format (default protocol)",
    )
    schema.set_defaults(func=run_schema)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 1 <= value <= MAX_NUMBER:
        raise argparse.ArgumentTypeError(f"must be from 1 to {MAX_NUMBER}, not {value}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"must be between 0 and {MAX_SEED}")
    return value


def run_check(args: argparse.Namespace) -> int:
    problems: list[Problem] = []
    rig: LoadedRig | None = None
    if args.rig is not None:
        try:
            rig = load_rig(args.rig)
        except InputError as exc:
            problems += exc.problems
    rig_failed = bool(problems)  # then no protocol is OK: none was checked against it
    for path in _expand(args.files):
        try:
            loaded = load_protocol(path)
        except InputError as exc:
            problems += exc.problems
            continue
        found = check_against_rig(loaded, rig) if rig is not None else []
        if found:
            problems += found
            continue
        if not rig_failed:
            fits = f", fits rig {rig.rig.id}" if rig is not None else ""
            print(f"OK {path}: {_describe(loaded)}{fits}")
            for line in sim_notes(loaded):  # not an error: the protocol is valid
                sys.stderr.write(line + "\n")
    if problems:
        report_input_error(InputError(problems))
        return EXIT_BAD_INPUT
    return EXIT_OK


def _expand(paths: list[Path]) -> list[Path]:
    """Files as given; a directory stands for the ``*.yaml`` files in it."""
    out: list[Path] = []
    for p in paths:
        found = sorted(p.glob("*.yaml")) if p.is_dir() else [p]
        if not found:
            raise InputError([Problem(str(p), 0, 0, "", "no protocol files (*.yaml) here")])
        out += found
    return out


def _describe(loaded: LoadedProtocol) -> str:
    study = loaded.protocol.study
    n = session_count(loaded.protocol)
    # Counts do not depend on who (participant values change lengths, not counts).
    plans = [plan_session(loaded.protocol, "SIM01", 1, 0, s) for s in range(1, n + 1)]
    merged = Plan("", 0, "", 1, tuple(t for p in plans for t in p.trials))
    analysed = sum(t.recorded for t in merged.trials)
    n_steps = sum(len(p.steps) for p in plans)
    steps = f", {_plural(n_steps, 'step')}" if n_steps else ""
    over = f" over {n} sessions" if n > 1 else ""
    return (
        f"{study.id} {study.version}, {len(merged.trials)} planned{over} ({_counts(merged)}; "
        f"{analysed} analysed){steps}, sha256 {loaded.sha256[:12]}"
    )


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _participant(args: argparse.Namespace) -> Participant:
    if args.participant_number is not None:
        if args.participants is not None:
            raise InputError("--participants is only used with --participant ID")
        return simulated_participant(f"SIM{args.participant_number:02d}")
    registry = args.participants if args.participants is not None else Path("participants")
    return resolve_participant(args.participant, registry)


def run_plan(args: argparse.Namespace) -> int:
    loaded = load_protocol(args.file)
    participant = _participant(args)
    chosen = args.seed is None
    seed: int = secrets.randbelow(2**31) if chosen else args.seed
    # A session the design lacks, or a measurement the participant lacks: PlanError,
    # an InputError (exit 2) that says which.
    plan = plan_session(loaded.protocol, participant.id, participant.number, seed,
                        args.session, measurements=participant.values())  # fmt: skip
    _warn_consent(participant, loaded)
    if chosen:
        sys.stderr.write(f"seed {seed} chosen at random: pass --seed {seed} to plan the same\n")
    if args.json:
        print(json.dumps(plan_json(plan, loaded.protocol), indent=2))
    else:
        _print_plan(plan, loaded, participant)
    return EXIT_OK


def plan_json(plan: Plan, protocol: Protocol | None = None) -> dict[str, Any]:
    """Exactly the documented keys of ``protocol plan --json``."""
    d: dict[str, Any] = {
        "protocol_sha256": plan.protocol_sha256,
        "seed": plan.seed,
        "participant": plan.participant,
        "trials": [t.summary() for t in plan.trials],
    }
    if plan.v2:  # format /2 adds the session, group, block order, steps, and what runs
        full = plan.to_json()
        d.update({k: full[k] for k in ("session", "group", "block_order", "steps")})
        for row, t in zip(d["trials"], plan.trials, strict=True):
            row.update(task=t.task, after_trial=list(t.after_trial))
            if t.v21:
                row.update(vocabulary=t.vocabulary, pull_end_cm=t.pull_end_cm)
        if protocol is not None:
            d["stopping_rules"] = [
                {**r.model_dump(mode="json"), "text": rule_text(r)} for r in protocol.stopping_rules
            ]
        if "design_session" in full:
            d["design_session"] = full["design_session"]
    return d


def rule_text(rule: StoppingRule) -> str:
    """A stopping rule in words, as the plan and the summary print it."""
    c = rule.count
    what = (f"attempts with stop reason {c.stop_reason}" if c.stop_reason is not None
            else f"attempts answered {' or '.join(c.outcome)}" if c.outcome
            else "attempts that are not a success")  # fmt: skip
    run = " in a row" if rule.consecutive else ""
    watched = ", ".join(rule.blocks) if rule.blocks else "every trial block"
    end = "skip the rest of the block" if rule.scope == "block" else "end the session"
    return f"{rule.threshold} {what}{run} ({watched}) {end}"


def run_upgrade(args: argparse.Namespace) -> int:
    loaded = load_protocol(args.file)
    done = upgrade(loaded)
    text = done.text
    for note in done.notes:  # what the author must add before the file dry-runs
        sys.stderr.write(f"note: {note}\n")
    if not args.write:
        sys.stdout.write(text)
        return EXIT_OK
    tmp = args.file.with_name(f".{args.file.name}.upgrade")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(args.file)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise InputError([Problem(str(args.file), 0, 0, "", f"cannot write: {exc}")]) from None
    sys.stderr.write(f"upgraded {args.file} to {FORMAT_21}; plans unchanged\n")
    return EXIT_OK


def _warn_consent(participant: Participant, loaded: LoadedProtocol) -> None:
    form = loaded.protocol.study.consent_form_version
    if not participant.consents_to(form):
        c = participant.consent
        sys.stderr.write(
            f"note: {participant.id} has consent {c.status!r} on form {c.form_version!r}; "
            f"this protocol needs 'given' on form {form!r}, so a session would not start\n"
        )


def _print_plan(plan: Plan, loaded: LoadedProtocol, participant: Participant) -> None:
    study = loaded.protocol.study
    console = Console(highlight=False)
    if not console.is_terminal:  # piped into a file or a pager: never crop columns
        console.width = max(console.width, 120)
    console.print(
        f"[bold]{study.title}[/] ({study.id} {study.version}) — {loaded.path}\n"
        f"protocol sha256 {plan.protocol_sha256}\n"
        f"participant {participant.id} (number {participant.number}), seed {plan.seed}"
    )
    table = Table(box=box.SIMPLE_HEAD, header_style="bold", pad_edge=False, collapse_padding=True)
    columns: list[tuple[str, JustifyMethod]] = [
        ("#", "right"),
        ("block", "left"),
        ("kind", "left"),
        ("method", "left"),
        ("start cm", "right"),
        ("condition", "left"),  # for a calibration sweep: where along the arm
        ("rep", "right"),
        ("analysed", "left"),  # every attempt is recorded; practice is not analysed
    ]
    rows = [
        [
            str(t.index),
            t.block,
            t.kind,
            t.method or "—",
            f"{t.start_height_cm:g}",
            t.condition if t.location_cm is None else f"at {t.location_cm:g} cm",
            str(t.repetition),
            "yes" if t.recorded else "no",
        ]
        for t in plan.trials
    ]
    for i, (name, justify) in enumerate(columns):
        # Never abbreviate a block or method name: the operator reads them.
        widest = max([len(name), *(len(r[i]) for r in rows)])
        table.add_column(name, justify=justify, min_width=widest, no_wrap=True)
    blocks = [t.block for t in plan.trials]
    for i, row in enumerate(rows):
        last_of_block = i + 1 < len(rows) and blocks[i + 1] != blocks[i]
        table.add_row(*row, end_section=last_of_block)
    console.print(table)
    if plan.v2:
        _print_v2(console, plan, loaded.protocol)
    analysed = sum(t.recorded for t in plan.trials)
    console.print(f"{len(plan.trials)} planned: {_counts(plan)}; {analysed} analysed")


def _print_v2(console: Console, plan: Plan, protocol: Protocol) -> None:
    """Format /2: the session, group, each block's task and measures, each trial's
    factors, the steps between trials and the stopping rules."""
    group = f", group {plan.group}" if plan.group else ""
    which = f" (design session {plan.design_session})" if plan.design_session else ""
    console.print(f"session {plan.session}{which}{group}; blocks in order: "
                  f"{', '.join(plan.block_order)}")  # fmt: skip
    seen: set[str] = set()
    for t in plan.trials:
        if t.block in seen or t.kind == "calibration":
            continue
        seen.add(t.block)
        asked = f"; after each trial: {', '.join(t.after_trial)}" if t.after_trial else ""
        words = (
            f"; outcomes: {t.vocabulary}" if t.v21 and t.vocabulary != "outcome_question" else ""
        )
        console.print(f"  block {t.block}: task {t.task}{asked}{words}")
    for t in plan.trials:
        if t.factors:
            resolved = dict(t.from_participant)  # participant.<name>: show the number too
            values = ", ".join(f"{k}={v:g}" if isinstance(v, float) else
                               f"{k}={v} ({_resolved(t, k):g})" if k in resolved else f"{k}={v}"
                               for k, v in t.factors.items())  # fmt: skip
            console.print(f"  #{t.index}: {values}")
    for step in plan.steps:
        what = ", ".join(step.measures) or step.title or step.text[:40]
        if step.kind == "break":
            what = f"{step.duration_s:g} s"
        console.print(f"  before #{step.before}: {step.kind} {step.id} ({what})")
    for rule in protocol.stopping_rules:
        console.print(f"  stopping rule {rule.id}: {rule_text(rule)}")


def _resolved(t: PlannedTrial, name: str) -> float:
    value = getattr(t, name, None)
    if name in ("d_desired_cm", "kp", "kd"):
        value = getattr(t.controller, name)
    elif name == "speed_cm_s":
        value = t.controller.step_along_arm_cm * t.controller.rate_hz
    return float(value) if isinstance(value, int | float) else float("nan")


def run_schema(args: argparse.Namespace) -> int:
    sys.stdout.write(schema_text(args.kind))
    return EXIT_OK
