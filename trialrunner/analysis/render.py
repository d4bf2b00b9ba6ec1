"""Rich tables of a summary document (the terminal view of ``summarize``/``dry-run``).

The tables mirror the paper's: success by start height × method, contacts, and
tracking error by condition, each over participants as mean ± SD.
"""

from __future__ import annotations

import sys
from typing import Any

from rich.console import Console
from rich.table import Table

from trialrunner.analysis.by_factor import measure_means

WIDE = 10_000  # off a terminal, tables take their natural width: nothing is cut


def output_console(file: object = None) -> Console:
    """A console for tables: the terminal's width on a terminal; off one (a file, a
    pipe) wide enough that no cell is ever truncated."""
    out = sys.stdout if file is None else file
    console = Console(file=out)  # type: ignore[arg-type]
    if not console.is_terminal:
        console = Console(file=out, width=WIDE)  # type: ignore[arg-type]
    return console


def protocol_line(doc: dict[str, Any]) -> str:
    p = doc.get("protocol")
    if not p:
        return "Protocol: unknown (no session names one)"
    title = f" — {p['title']}" if p.get("title") else ""
    sha = (p.get("sha256") or "unknown")[:16]
    study = p.get("study_id") or "(study id not recorded)"
    return f"Protocol: {study} v{p.get('version') or '?'}, sha256 {sha}{title}"


def _f(x: float | None, digits: int = 2) -> str:
    return "–" if x is None else f"{x:.{digits}f}"


def _msd(cell: dict[str, Any], digits: int = 2, scale: float = 1.0) -> str:
    mean, sd = cell.get("mean"), cell.get("sd")
    if mean is None:
        return "–"
    if sd is None:
        return f"{mean * scale:.{digits}f}"
    return f"{mean * scale:.{digits}f}±{sd * scale:.{digits}f}"


def _sessions(doc: dict[str, Any]) -> Table:
    t = Table(title="Sessions")
    for c in (
        "participant",
        "session",
        "status",
        "done/planned",
        "attempts",
        "not ended",
        "torn files",
    ):
        t.add_column(c)
    rules = any(s.get("stopping_rules") for s in doc["sessions"])
    if rules:  # what a stopping rule did: its name, where, and how many trials it skipped
        t.add_column("stopped by rule", overflow="fold")
    for s in doc["sessions"]:
        status = s["status"] + (" (journal torn)" if s["journal_torn"] else "")
        style = "" if s["status"] == "complete" and not s["torn_files"] else "yellow"
        if s["missing_files"]:
            status += f" ({len(s['missing_files'])} file(s) missing)"
            style = "red"
        t.add_row(
            s["participant"],
            s["path"],
            status,
            f"{s['finished_n']} / {'?' if s['planned_n'] is None else s['planned_n']}",
            str(s["attempts_n"]),
            ", ".join(
                f"{o} {n}"
                for o, n in s["attempt_outcomes"].items()
                if o in ("aborted", "fault", "interrupted")
            )
            or "–",
            ", ".join(s["torn_files"]) or "–",
            *([_rules_text(s.get("stopping_rules") or [])] if rules else []),
            style=style,
        )
    return t


def _rules_text(fired: list[dict[str, Any]]) -> str:
    return "; ".join(
        f"{r['rule']} ended the {r['scope']} after trial {r['after_trial']}, "
        f"{r['skipped_n']} trial(s) skipped" for r in fired
    ) or "–"  # fmt: skip


def _outcomes(doc: dict[str, Any]) -> Table:
    t = Table(title="Outcomes by question (final attempts of recorded trials)")
    for c in ("question", "blocks", "n", "successes", "outcomes"):
        t.add_column(c, justify="right" if c in ("n", "successes") else "left", overflow="fold")
    for r in doc["outcomes"]:
        counts = ", ".join(f"{o} {n}" for o, n in r["outcome_counts"].items())
        t.add_row(r["vocabulary"], ", ".join(r["blocks"]), str(r["n"]), str(r["success_count"]),
                  counts)  # fmt: skip
    return t


NO_SIGNAL = (
    "Simulated answers marked * follow no response model: drawn uniformly on each scale, "
    "they carry no signal (give the measure a `simulation` model, format /2.1, to rehearse "
    "an analysis)."
)


def render_measures(rows: list[dict[str, Any]], console: Console) -> None:
    table = Table(title="Participant measures (every answer)", header_style="bold")
    for col in ("measure", "item", "answers", "participants", "mean", "answered by"):
        table.add_column(col, justify="left" if col in ("measure", "item") else "right")
    for r in rows:
        mean = "–" if r["mean"] is None else f"{r['mean']:.2f}"
        by = ", ".join(r["answered_by"]) + (" *" if r.get("no_signal") else "")
        table.add_row(r["measure"], r["item"], str(r["answers_n"]), str(r["participants_n"]),
                      mean, by)  # fmt: skip
    console.print(table)
    if any(r.get("no_signal") for r in rows):
        console.print(NO_SIGNAL, highlight=False)


def _design(doc: dict[str, Any]) -> Table:
    rows = doc["study"]["design"]
    heights = sorted({r["start_height_cm"] for r in rows})
    methods = sorted({r["method"] for r in rows})
    t = Table(
        title="Success by start height × method (final attempts; % mean±SD over participants)"
    )
    t.add_column("method")
    for h in heights:
        t.add_column(f"{h:g} cm", justify="right")
    for m in methods:
        cells = []
        for h in heights:
            r = next((r for r in rows if r["method"] == m and r["start_height_cm"] == h), None)
            if r is None:
                cells.append("–")
                continue
            ok = r["success_count"]
            other = ", ".join(f"{o} {n}" for o, n in r["outcome_counts"].items() if o != "success")
            cells.append(
                f"{_msd(r['success_fraction'], 0, 100)}%\n{ok}/{r['n']}"
                + (f" ({other})" if other else "")
            )
        t.add_row(m, *cells)
    return t


def _tracking(doc: dict[str, Any]) -> Table:
    t = Table(
        title="Capacitive tracking |d − d_desired| after settling (mean±SD over participants)"
    )
    for c in ("condition", "n", "mean (cm)", "RMS (cm)", "±1 cm (%)", "true (cm)", "contacts"):
        t.add_column(c, justify="left" if c == "condition" else "right", no_wrap=True)
    for r in doc["study"]["tracking"]:
        t.add_row(
            r["condition"],
            str(r["participants_n"]),
            _msd(r["tracking_error_mean_cm"]),
            _msd(r["tracking_error_rms_cm"]),
            _msd(r["within_1cm_fraction"], 0, 100),
            _msd(r["true_tracking_error_mean_cm"]),
            _msd(r["contact_count"], 1),
        )
    return t


def _contacts(doc: dict[str, Any]) -> Table:
    t = Table(title="Contacts and forces per participant (trials and demos, final attempts)")
    for c in (
        "participant",
        "attempts",
        "contacts",
        "longest (s)",
        "contact |F| (N)",
        "peak |F| (N)",
        "force stops",
    ):
        t.add_column(c, justify="left" if c == "participant" else "right")
    for p in doc["participants"]:
        c = p["contacts"]
        t.add_row(
            p["participant"],
            str(c["attempts_n"]),
            str(c["contact_count"]),
            _f(c["contact_max_duration_s"]),
            _f(c["contact_max_force_n"], 1),
            _f(c["peak_force_max_n"], 1),
            str(c["force_stops_n"]),
        )
    study = doc["study"]["contacts"]
    if len(doc["participants"]) > 1:
        t.add_row(
            "all (mean±SD)",
            str(study["attempts_n"]),
            f"{study['contact_total_count']} ({_msd(study['contact_count'], 1)})",
            _f(study["contact_max_duration_s"]),
            _f(study["contact_max_force_n"], 1),
            _f(study["peak_force_max_n"], 1),
            str(study["force_stops_n"]),
            style="bold",
        )
    return t


def _operator(doc: dict[str, Any]) -> Table:
    t = Table(title="What the operator did (per session; details in --json and --csv)")
    t.add_column("session", no_wrap=True)
    for c in ("notes", "redos (reason)", "halts: operator / safety", "pauses", "stop acks",
              "amended answers", "interrupted / ended early"):  # fmt: skip
        t.add_column(c, overflow="fold")
    for s in doc["sessions"]:
        op = s["operator"]
        by_op = sum(1 for h in op["halts"] if h["by"] == "operator")
        redos = "; ".join(f"trial {r['index']}: {r['reason']}" for r in op["redos"])
        amended = "; ".join(
            f"trial {a['index']} a{a['attempt']}: {a['original']} → {a['amended']}"
            for a in op["amendments"]
        )
        # a completed session was resumed after each interruption: say so, not "ended"
        resumed = " (resumed)" if s["status"] == "complete" else ""
        ends = "; ".join(f"{e['kind']}{resumed if e['kind'] == 'interrupted' else ''}: "
                         f"{e['reason']}" for e in op["ended_early"])  # fmt: skip
        t.add_row(
            f"{s['participant']}/{s['session']}",
            str(len(op["notes"])),
            f"{len(op['redos'])}" + (f" ({redos})" if redos else ""),
            f"{by_op} / {len(op['halts']) - by_op}",
            f"{len(op['pauses'])} ({op['paused_total_s']:.0f} s)" if op["pauses"] else "0",
            str(len(op["stop_acknowledgements"])),
            amended or "–",
            ends or "–",
        )
    return t


def render_summary(doc: dict[str, Any], console: Console) -> None:
    """Print the summary's tables to ``console``."""
    console.print(protocol_line(doc), highlight=False)
    console.print(_sessions(doc))
    if doc["study"]["design"]:
        console.print(_design(doc))
    if doc["study"]["tracking"]:
        console.print(_tracking(doc))
    if len(doc.get("outcomes", [])) > 1:  # blocks with their own words (format /2.1)
        console.print(_outcomes(doc))
    if doc["participants"]:
        console.print(_contacts(doc))
    if any(any(s["operator"][k] for k in s["operator"] if k != "paused_total_s")
           for s in doc["sessions"]):  # fmt: skip
        console.print(_operator(doc))
    if doc.get("measures"):
        render_measures(measure_means(doc["measures"]), console)
    if doc.get("measures") or doc.get("measures_missing"):
        console.print(_measures(doc))
    unfinished = [s for s in doc["sessions"] if s["status"] != "complete"]
    damaged = [s for s in doc["sessions"] if s["torn_files"] or s["missing_files"]]
    if unfinished:
        console.print(
            f"[yellow]{len(unfinished)} session(s) not complete (resumable): figures cover "
            "the attempts that were recorded.[/yellow]"
        )
    if damaged:
        console.print(
            f"[yellow]{len(damaged)} session(s) with torn or missing files: figures cover "
            "the attempts that were recorded.[/yellow]"
        )


def _measures(doc: dict[str, Any]) -> Table:
    """Answers per measure, and the missing ones with why (declined, left, cut off)."""
    t = Table(title="Participant measures (answers per measure; missing ones with why)")
    for c in ("measure", "answered", "missing", "why missing"):
        t.add_column(c, overflow="fold")
    answered: dict[str, int] = {}
    for a in doc.get("measures", []):
        if a.get("item") != "raw_tlx":
            answered[a["measure"]] = answered.get(a["measure"], 0) + 1
    missing: dict[str, list[str]] = {}
    for m in doc.get("measures_missing", []):
        item = f", {m['item']}" if m.get("item") else ""
        where = f"trial {m['index']} a{m['attempt']}" if m.get("index") else str(m["step"])
        missing.setdefault(m["measure"], []).append(f"{where}{item}: {m['why']}")
    for name in sorted(set(answered) | set(missing)):
        why = missing.get(name, [])
        t.add_row(name, str(answered.get(name, 0)), str(len(why)), "; ".join(why) or "–",
                  style="yellow" if why else "")  # fmt: skip
    return t
