"""``trialrunner summarize DIR... [--json] [--csv OUTDIR]``: the study summary from recordings."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from trialrunner.analysis.by_factor import (
    by_factors,
    known_factors,
    write_measures_csv,
)
from trialrunner.analysis.render import output_console, render_summary
from trialrunner.analysis.summary import summarize_sessions
from trialrunner.analysis.tables import write_summary_tables
from trialrunner.cli.output import check_output_dir
from trialrunner.cli.progress import Reporter
from trialrunner.errors import InputError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "summarize",
        help="summarize recorded sessions",
        description="Summarize every session at or below DIR from its recordings: per attempt, "
        "per participant (success by height × method, contacts, tracking error by condition) "
        "and over the study (mean ± SD over participants). Partial sessions and torn files "
        "are read as far as they go and marked. A damaged record (a chunk, a metadata record, "
        "an attachment, a message index, the summary: any CRC that fails) is left out and "
        "named on stderr, as is a journal that is missing or contradicts the files, and the "
        "exit code is 1; a damaged journal line is an error (exit 2). One protocol per "
        "summary (study id and protocol hash, named at the top): a folder holding several is "
        "refused unless --study picks one. What the operator did (notes, redos, halts and by "
        "whom, pauses, stop acknowledgements, amended answers, ending early) is listed too; "
        "docs/analysis.md defines what counts.",
    )
    p.add_argument(
        "dirs", nargs="+", type=Path, metavar="DIR", help="session folders, or folders above them"
    )
    p.add_argument("--json", action="store_true", help="print the summary document as JSON")
    p.add_argument("--csv", type=Path, metavar="OUTDIR", help="write tidy CSV tables here")
    p.add_argument(
        "--study",
        metavar="ID",
        help="summarize only the sessions of this study (ID, or ID@HASH-PREFIX when one "
        "study has several protocol versions); required when DIR holds more than one",
    )
    p.add_argument(
        "--by",
        metavar="FACTOR[,FACTOR]",
        help="also tabulate success, force stops, contacts, tracking and after-trial measures "
        "by these factors (a protocol's factors, or method, start_height_cm, condition, block, "
        "group, session_number)",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.csv is not None:
        check_output_dir(args.csv, "--csv")
    with Reporter("summarize", 0, "sessions read", quiet=args.json) as progress:
        doc = summarize_sessions(list(args.dirs), study=args.study, progress=progress.update_of)
    if not doc["sessions"]:
        where = ", ".join(map(str, args.dirs))
        raise InputError(f"no sessions (folders with session.json or journal.jsonl) under {where}")
    if args.by is not None:
        names = [n.strip() for n in args.by.split(",") if n.strip()]
        known = known_factors(doc["trials"])
        unknown = [n for n in names if n not in known]
        if not names or unknown:
            raise InputError(f"--by {args.by}: unknown factor {', '.join(unknown) or '(none)'}; "
                             f"these sessions have: {', '.join(known)}")  # fmt: skip
        doc["by"] = {"factors": names, "rows": by_factors(doc, names)}
    if args.csv is not None:
        written = write_summary_tables(doc, args.csv)
        if doc["measures"]:
            written.append(write_measures_csv(doc["measures"], args.csv))
    if args.json:
        sys.stdout.write(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    else:
        console = output_console()
        render_summary(doc, console)  # with the measures table (format /2)
        if "by" in doc:
            render_by(doc["by"], console)
        if args.csv is not None:
            console.print(f"wrote {len(written)} tables to {args.csv}")
    return report_damage(doc)


def report_damage(doc: dict[str, Any]) -> int:
    """Name on stderr every file that could not be read in full and every session whose
    journal is missing or contradicts its files; 1 if there is any (data left out or
    not accounted for), else 0."""
    unread = [t for t in doc["trials"] if t.get("read_error")]
    for t in unread:
        sys.stderr.write(f"{t['session']}/{t['file']}: {t['read_error']}\n")
    for session in doc["sessions"]:  # what they are, not damage: no exit 1 for them
        ends = {(t["session"], t["file"]): t for t in doc["trials"]}
        for name in session.get("empty_files", []):
            t = ends.get((session["session"], name), {})
            sys.stderr.write(f"{session['path']}/{name}: empty (0 bytes): nothing was recorded; "
                             f"the journal ends this attempt as {t.get('outcome')} "
                             f"({t.get('stop_reason')})\n")  # fmt: skip
    journals = [(s["path"], p) for s in doc["sessions"] for p in s.get("journal_problems", [])]
    for path, problem in journals:
        sys.stderr.write(f"{path}/journal.jsonl: {problem}\n")
    return 1 if unread or journals else 0


def render_by(by: dict[str, Any], console: Console) -> None:
    names: list[str] = by["factors"]
    # on screen: one column per measure (a questionnaire by its score); --json has all
    measures = sorted({m for r in by["rows"] for m in r["measures"]
                       if "." not in m or m.endswith(".raw_tlx")})  # fmt: skip
    table = Table(title=f"Final trials by {', '.join(names)}", header_style="bold")
    columns = [*names, "n", "success", "outcomes", "force stops", "contacts", "tracking (cm)"]
    for col in [*columns, *measures]:
        table.add_column(col, justify="left" if col in (*names, "outcomes") else "right")
    for r in by["rows"]:
        frac = r["success_fraction"]
        track = r["tracking_error_mean_cm"]
        table.add_row(
            *(_text(r[n]) for n in names),
            str(r["attempts_n"]),
            "–" if frac is None else f"{r['success_count']} ({100 * frac:.0f} %)",
            ", ".join(f"{o} {n}" for o, n in r.get("outcome_counts", {}).items()) or "–",
            str(r["force_stops_n"]),
            str(r["contact_count"]),
            "–" if track is None else f"{track:.2f}",
            *("–" if r["measures"].get(m) is None else f"{r['measures'][m]:.2f}" for m in measures),
        )
    console.print(table)


def _text(v: Any) -> str:
    return "–" if v is None else f"{v:g}" if isinstance(v, float) else str(v)
