"""What the console prints before and after the live view: the rig check, the plan,
the start question, and at the end the attempts, the summary and where the files are."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table
from rich.text import Text

from trialrunner.console.amendments import AMENDMENT
from trialrunner.console.keys import KeyReader, Kind
from trialrunner.console.preflight import RigReport
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.recording.journal import SessionState
from trialrunner.session.session import Session, needs_attempt


def done_trials(plan: Plan, state: SessionState) -> int:
    """Planned trials that need no further attempt: the one done count everywhere
    (the live view, the plan printout, the RESUMED banner, the summary's table)."""
    return sum(1 for t in plan.trials if not needs_attempt(t, state.attempts.get(t.index, [])))


def resumed_text(plan: Plan, state: SessionState) -> str:
    """The banner of a resumed session: where it picks up, and what was done before."""
    todo = [t for t in plan.trials if needs_attempt(t, state.attempts.get(t.index, []))]
    where = f"at trial {todo[0].index}" if todo else "after the last trial"
    return f"RESUMED {where} · {done_trials(plan, state)} of {len(plan.trials)} done before"


def print_resuming(console: Console, folder: Path, plan: Plan, state: SessionState) -> None:
    """Before a resumed session's rig opens: what was journaled, where it picks up."""
    console.print(
        f"Resuming {folder}: {sum(len(v) for v in state.attempts.values())} "
        f"attempt(s) already journaled. {resumed_text(plan, state)}."
    )


def print_report(console: Console, report: RigReport) -> None:
    table = Table(title="Rig check", title_justify="left", show_edge=False, pad_edge=False)
    for col in ("check", "result", "value", "detail"):
        table.add_column(col, no_wrap=col != "detail")
    for c in report.checks:
        table.add_row(c.name, "PASS" if c.ok else "FAIL", c.value, c.detail)
    console.print(table)


def print_plan(console: Console, plan: Plan, state: SessionState | None) -> None:
    table = Table(
        title=f"Plan: {len(plan.trials)} trials (seed {plan.seed})",
        title_justify="left",
        show_edge=False,
        pad_edge=False,
    )
    for col in ("block", "kind", "trials", "methods", "start heights / sweeps (cm)"):
        table.add_column(col)
    blocks: dict[str, list[Any]] = {}
    for t in plan.trials:
        blocks.setdefault(t.block, []).append(t)
    for block, trials in blocks.items():
        methods = Counter(t.method or "sweep" for t in trials)
        table.add_row(
            block,
            trials[0].kind,
            str(len(trials)),
            ", ".join(f"{m} ×{n}" for m, n in methods.items()),
            _where(trials),
        )
    console.print(table)
    _print_steps(console, plan)
    if state is not None:
        console.print(
            f"Already done: {done_trials(plan, state)} of {len(plan.trials)} planned trials."
        )


def _where(trials: list[Any]) -> str:
    """Start heights, or for a calibration block where its sweeps are (as on screen)."""
    if trials[0].kind == "calibration":
        spots = sorted({t.location_cm for t in trials if t.location_cm is not None})
        return "sweeps at " + ", ".join(f"{x:g}" for x in spots) + " from the fist"
    return ", ".join(f"{h:g}" for h in sorted({t.start_height_cm for t in trials}))


def _print_steps(console: Console, plan: Plan) -> None:
    """The steps besides trials (format /2): instructions, breaks, questionnaires."""
    if not plan.steps:
        return
    last = max((t.index for t in plan.trials), default=0)
    table = Table(title="Steps besides trials", title_justify="left", show_edge=False,
                  pad_edge=False)  # fmt: skip
    for col in ("when", "step", "what"):
        table.add_column(col)
    for step in plan.steps:
        when = f"before trial {step.before}" if step.before <= last else "after the last trial"
        if step.kind == "break":
            what = f"break, {step.duration_s:g} s"
        elif step.measures:
            what = f"{step.kind}: {', '.join(step.measures)}"
        else:
            what = step.kind
        table.add_row(when, step.title or step.id, what)
    console.print(table)
    rated = sorted({m for t in plan.trials for m in t.after_trial})
    if rated:
        console.print(f"After each attempt of the rated blocks: {', '.join(rated)}.")


def confirm_start(console: Console, keys: KeyReader) -> bool:
    console.print(
        Text("Start the session?  [y] yes, start   [q] quit (nothing is written)", style="bold")
    )
    while True:
        key = keys.keys.get()
        if key.kind is Kind.EOF:
            return False
        if key.is_char("y"):
            return True
        if key.is_char("q") or key.is_char("n"):
            return False


def print_attempts(console: Console, session: Session) -> None:
    table = Table(title="Attempts this run", title_justify="left", box=None, pad_edge=False)
    for col in ("trial", "att.", "block", "method", "start cm", "outcome", "stop", "by"):
        table.add_column(col, no_wrap=col != "outcome")
    # "by": who answered, or, for a halted attempt nobody answered, who halted it
    from trialrunner.analysis.summary import halted_by

    amended = {(int(d["index"]), int(d["attempt"])): str(d["amended"])
               for d in session.state.deviations if d.get("kind") == AMENDMENT}  # fmt: skip
    for r in session.results:
        t = session.plan.trial(r.index)
        outcome = r.outcome
        if (r.index, r.attempt) in amended:  # the journal's amendment, as the summary shows
            outcome = f"{amended[(r.index, r.attempt)]} (was {r.outcome})"
        table.add_row(
            str(r.index),
            str(r.attempt),
            t.block,
            t.method or "sweep",
            f"{t.start_height_cm:g}",
            outcome,
            str(r.stop_reason),
            f"{halted_by(str(r.stop_reason))} (halt)"
            if r.answered_by == "engine" and halted_by(str(r.stop_reason))
            else r.answered_by,
        )
    console.print(table)


def print_summary(console: Console, folder: Path) -> None:
    try:
        from trialrunner.analysis.summary import render_summary, summarize_sessions
    except ImportError:
        console.print("(the study summary is not available in this installation)")
        return
    render_summary(summarize_sessions([folder]), console)
