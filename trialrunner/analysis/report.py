"""``report``: the summary's tables and the figures, as a Markdown file with PNGs.

Everything comes from the recordings (and, optionally, extra CSV calibration sweeps):
the summary document (``summary.py``), the streams of each final recorded trial for
the figures (``figures.py``), and the recorded calibration sweeps with a fit of the
sensor model to them (``calibration.py``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trialrunner.analysis import figures
from trialrunner.analysis.calibration import (
    CM,
    CalibrationError,
    Fit,
    Generalization,
    Sweep,
    fit_sweeps,
    generalization,
)
from trialrunner.analysis.read import load_recording
from trialrunner.analysis.render import protocol_line
from trialrunner.analysis.sessions import final_attempts, find_sessions, read_session
from trialrunner.analysis.streams import streams_from_recording
from trialrunner.analysis.summary import select_protocol, summarize_sessions
from trialrunner.analysis.sweeps import load_csv_sweeps, load_recorded_sweep
from trialrunner.errors import InputError

FIGURE_TOPICS = ("/trial", "/controller", "/capacitance", "/ee_pose", "/sim/truth")
# For comparison, what Erickson et al. (2018) report (seed paper, §IV).
PAPER_NOTE = (
    "_The paper (10 participants): open loop succeeded from 5 and 10 cm and failed from 15 "
    "(caught) and 20 cm (missed); capacitive control succeeded from every height; the "
    "estimated distance stayed within 4–6 cm for most of a trial; contacts were rare, short "
    "(< 0.4 s) and light (< 5 N); under arm motion the tracking error was about 1.5 cm; one "
    "sensor model fitted every participant's sweep with R² 0.964 and a distance SD < 0.2 cm._"
)


@dataclass
class SweepSet:
    """Sweeps fitted together: one tool, one mounting (recorded, or the lab's CSVs)."""

    name: str
    slug: str
    sweeps: list[Sweep]
    fit: Fit | None = None
    generalization: Generalization | None = None

    def fitted(self) -> SweepSet:
        if self.sweeps:
            try:
                self.fit = fit_sweeps(self.sweeps)
                self.generalization = generalization(self.fit, self.sweeps)
            except CalibrationError:
                self.fit = None
        return self


@dataclass
class ReportData:
    doc: dict[str, Any]
    trials: list[figures.Labelled] = field(default_factory=list)
    tilt: figures.Labelled | None = None
    recorded: list[Sweep] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # recorded sweeps left out, and why
    sets: list[SweepSet] = field(default_factory=list)


PAPER_STUDY = "erickson2018-dressing"  # the protocol PAPER_NOTE describes
NO_DATA = "_no data: no recorded attempt gives one yet_"


def collect(
    paths: list[Path],
    calibration_csv: Sequence[Path] = (),
    study: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> ReportData:
    """Everything the report draws; ``progress`` gets (steps done, steps): each session
    is read twice, once for the summary and once for the figures' streams."""
    say = progress or (lambda done, total: None)
    doc = summarize_sessions(paths, study=study, progress=lambda d, n: say(d, 2 * n))
    entries = {(t["participant"], t["session"], t["index"], t["attempt"]): t for t in doc["trials"]}
    data = ReportData(doc=doc)
    folders, _ = select_protocol(find_sessions(paths), study)
    for done, folder in enumerate(folders, start=len(folders) + 1):
        say(done, 2 * len(folders))
        session = read_session(folder)
        for index, attempt, path in final_attempts(session):
            entry = entries.get((session.participant(), folder.name, index, attempt))
            if entry is None:
                continue
            if entry["kind"] == "calibration":
                try:
                    data.recorded.append(load_recorded_sweep(path))
                except InputError as exc:  # unfinished, or no contact: no distance reference
                    data.skipped.append(
                        f"{session.participant()}/{path.name}: {exc.problems[0].message}"
                    )
            elif entry["kind"] == "trial" or (entry["kind"] == "demo" and data.tilt is None):
                streams = streams_from_recording(load_recording(path, FIGURE_TOPICS))
                if entry["kind"] == "trial":
                    data.trials.append((entry, streams))
                elif entry["condition"] == "tilt":
                    data.tilt = (entry, streams)
    # Different tools need their own fits: recorded and CSV sweeps are never pooled.
    if data.recorded:
        data.sets.append(SweepSet("recorded sweeps", "calibration", data.recorded).fitted())
    if calibration_csv:
        lab = load_csv_sweeps(list(calibration_csv))
        data.sets.append(SweepSet("CSV sweeps", "calibration_csv", lab).fitted())
    return data


def _msd(cell: dict[str, Any], scale: float = 1.0, digits: int = 2) -> str:
    if cell.get("mean") is None:
        return "–"
    if cell.get("sd") is None:
        return f"{cell['mean'] * scale:.{digits}f}"
    return f"{cell['mean'] * scale:.{digits}f} ± {cell['sd'] * scale:.{digits}f}"


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return [*out, ""]


def _design_md(study: dict[str, Any]) -> list[str]:
    rows = study["design"]
    if not rows:
        return [NO_DATA, ""]
    heights = sorted({r["start_height_cm"] for r in rows})
    lines = []
    for method in sorted({r["method"] for r in rows}):
        cells = []
        for h in heights:
            r = next((r for r in rows if r["method"] == method and r["start_height_cm"] == h), None)
            if r is None:
                cells.append("–")
                continue
            other = ", ".join(f"{o} {n}" for o, n in r["outcome_counts"].items() if o != "success")
            cells.append(
                f"{r['success_count']}/{r['n']} ({_msd(r['success_fraction'], 100, 0)} %)"
                + (f" — {other}" if other else "")
            )
        lines.append([method, *cells])
    return _table(["method", *[f"start {h:g} cm" for h in heights]], lines)


def _tracking_md(study: dict[str, Any]) -> list[str]:
    if not study["tracking"]:
        return [NO_DATA, ""]
    rows = [
        [
            r["condition"],
            str(r["participants_n"]),
            _msd(r["tracking_error_mean_cm"]),
            _msd(r["tracking_error_rms_cm"]),
            _msd(r["within_1cm_fraction"], 100, 0),
            _msd(r["true_tracking_error_mean_cm"]),
        ]
        for r in study["tracking"]
    ]
    header = ["condition", "participants", "mean abs error (cm)", "RMS (cm)",
              "within ±1 cm (%)", "true mean abs error (cm)"]  # fmt: skip
    return _table(header, rows)


def _contacts_md(doc: dict[str, Any]) -> list[str]:
    if not any(p["contacts"]["attempts_n"] for p in doc["participants"]):
        return [NO_DATA, ""]
    rows = []
    for p in doc["participants"]:
        c = p["contacts"]
        rows.append(
            [
                p["participant"],
                str(c["attempts_n"]),
                str(c["contact_count"]),
                "–"
                if c["contact_max_duration_s"] is None
                else f"{c['contact_max_duration_s']:.2f}",
                "–" if c["contact_max_force_n"] is None else f"{c['contact_max_force_n']:.1f}",
                "–" if c["peak_force_max_n"] is None else f"{c['peak_force_max_n']:.1f}",
                str(c["force_stops_n"]),
            ]
        )
    header = ["participant", "attempts", "contacts", "longest contact (s)",
              "max contact force (N)", "peak force (N)", "force stops"]  # fmt: skip
    return _table(header, rows)


def _calibration_md(data: ReportData) -> list[str]:
    lines = [line for one in data.sets for line in _sweep_set_md(one)]
    if data.skipped:
        lines += ["Recorded sweeps left out of the fit:", "", *[f"- {s}" for s in data.skipped], ""]
    return lines or ["No calibration sweeps were recorded or given.", ""]


def _spread_across_groups(sd_m: float, groups: int) -> str:
    if groups < 2 or not math.isfinite(sd_m):  # one participant or file: no spread to show
        return f"; no SD across groups ({groups} group{'s' if groups != 1 else ''})"
    return f"; SD of distance across groups at equal ΔC {sd_m / CM:.3f} cm"


def _sweep_set_md(one: SweepSet) -> list[str]:
    if one.fit is None or one.generalization is None:
        return [f"The {one.name} could not be fitted.", ""]
    f, g = one.fit, one.generalization
    limit = f.selection.max_distance_m
    within = "" if limit is None else f" and within {limit / CM:g} cm"
    lines = [
        f"**{one.name[0].upper()}{one.name[1:]}**: fit of d(ΔC) = α/(ΔC + β) to {len(one.sweeps)} "
        f"sweep(s), samples at or below the contact threshold{within}:",
        "",
        f"- α = {f.alpha_cm:.2f} cm·count, β = {f.beta_counts:.3f} counts",
        f"- R² = {f.r2:.4f}, RMSE = {f.rmse_m / CM:.3f} cm, n = {f.n}",
        f"- ΔC {f.delta_c_range_counts[0]:.1f} … {f.delta_c_range_counts[1]:.1f} counts, "
        f"distance {f.distance_range_m[0] / CM:.2f} … {f.distance_range_m[1] / CM:.2f} cm",
        "- the one model on each group: R² "
        + ", ".join(f"{s.group} {s.r2:.3f}" for s in g.groups)
        + _spread_across_groups(g.distance_sd_m, len(g.groups)),
        "",
    ]
    return lines


def write_report(
    paths: list[Path],
    outdir: Path,
    calibration_csv: Sequence[Path] = (),
    study: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write ``report.md`` and its PNGs into ``outdir``; returns the report's path."""
    data = collect(paths, calibration_csv, study, progress)
    if not data.doc["sessions"] and not data.sets:
        raise InputError("no sessions or calibration sweeps to report on")
    outdir.mkdir(parents=True, exist_ok=True)
    figs: list[tuple[str, Path | None]] = [
        ("Success by start height × method (final attempts)",
         figures.design_table(data.doc["study"]["design"], outdir / "design_table.png")),
        ("End-effector height along the arm, by start height (mean ± SD; caught and "
         "missed trials marked where they ended)",
         figures.ee_height_along_arm(data.trials, outdir / "ee_height_along_arm.png")),
        ("Estimated distance during capacitive trials, by start height (mean ± SD)",
         figures.estimated_distance(data.trials, outdir / "estimated_distance.png")),
        ("One arm-motion (tilt) trial: arm and end-effector heights. The end effector "
         "ripples at the control rate (10 Hz in the paper's protocol): each control step "
         "sends a new height and the compliant arm moves to it within the step. The arm "
         "estimate (ee height − estimated distance) carries the sensor's noise and "
         "whole-count steps; the dark line is its 0.5 s moving mean",
         figures.tilt_trial(data.tilt, outdir / "tilt_trial.png") if data.tilt else None),
    ]  # fmt: skip
    for one in data.sets:
        png = outdir / f"{one.slug}.png"
        drawn = figures.calibration(one.sweeps, one.fit, png) if one.fit else None
        figs.append((f"Calibration: {one.name} with the fitted sensor model", drawn))
    if not data.sets:
        figs.append(("Calibration sweeps with the fitted sensor model", None))
    doc = data.doc
    partial = [
        s
        for s in doc["sessions"]
        if s["status"] != "complete" or s["torn_files"] or s["missing_files"]
    ]
    md = [
        "# Study report",
        "",
        protocol_line(doc) + ".",
        "",
        f"{len(doc['sessions'])} session(s), {len(doc['participants'])} participant(s), "
        f"{len(doc['trials'])} attempt(s). Computed from the recordings only "
        "(`trialrunner summarize --json` gives every number per attempt).",
        "",
    ]
    if partial:
        md += [f"**{len(partial)} session(s) are partial or have torn or missing files**: "
               + ", ".join(s["path"] for s in partial), ""]  # fmt: skip
    md += ["## Success by start height × method", "", *_design_md(doc["study"])]
    protocol = doc.get("protocol") or {}
    if protocol.get("study_id") == PAPER_STUDY and doc["study"]["design"]:
        md += [PAPER_NOTE, ""]
    md += ["## Tracking error after settling (capacitive)", "", *_tracking_md(doc["study"])]
    md += ["## Contacts and forces", "", *_contacts_md(doc)]
    md += ["## Calibration", "", *_calibration_md(data)]
    md += ["## Figures", ""]
    for title, path in figs:
        md += [
            f"### {title}",
            "",
            f"![{title}]({path.name})" if path else "_no data for this figure_",
            "",
        ]
    report = outdir / "report.md"
    tmp = outdir / ".report.md.tmp"
    tmp.write_text("\n".join(md), encoding="utf-8")
    tmp.replace(report)
    return report
