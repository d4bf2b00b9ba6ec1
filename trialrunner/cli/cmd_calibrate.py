"""``trialrunner calibrate fit FILE... [--json] [--write-rig RIG]``: fit the sensor model."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from trialrunner.analysis.calibration import (
    CM,
    LAB_SELECTION,
    CalibrationError,
    Fit,
    Generalization,
    Selection,
    fit_sweeps,
    generalization,
)
from trialrunner.analysis.rigfile import write_calibration
from trialrunner.analysis.sweeps import load_sweeps
from trialrunner.errors import InputError


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser(
        "calibrate",
        help="fit the capacitive sensor model",
        description="Fit the capacitive distance model d(ΔC) = α/(ΔC + β) to calibration "
        "sweeps, and optionally write it into a rig file.",
    )
    sub = parser.add_subparsers(dest="calibrate_command", metavar="ACTION", required=True)
    fit = sub.add_parser(
        "fit",
        help="fit d(ΔC) = α/(ΔC+β) to sweeps",
        description="Fit d(ΔC) = alpha/(ΔC + beta) by least squares on distance residuals to "
        "calibration sweeps: the lab's CSV files (delta_c_counts, dz_m), recorded "
        "calibration attempts (.mcap) and/or session folders (their final calibration "
        "attempts). Reports the fit and how it scores on each participant's (recordings) "
        "or each file's (CSV) samples.",
    )
    fit.add_argument(
        "files",
        nargs="+",
        type=Path,
        metavar="FILE|DIR",
        help="sweep CSV files, calibration recordings (.mcap) or session folders",
    )
    fit.add_argument("--json", action="store_true", help="print the fit as JSON")
    fit.add_argument("--write-rig", type=Path, metavar="RIG", help="write the fit into this rig")
    fit.add_argument(
        "--max-distance-cm",
        type=float,
        default=10.0,
        help="use samples up to this height above the arm (cm; default 10, the sensing range)",
    )
    fit.add_argument(
        "--all-samples",
        action="store_true",
        help="use every sample, contact and out-of-range included (the lab's own fit)",
    )
    fit.set_defaults(func=run_fit)


def _selection(args: argparse.Namespace) -> Selection:
    if args.all_samples:
        return LAB_SELECTION
    if not 0 < args.max_distance_cm <= 100:
        raise InputError("--max-distance-cm must be in (0, 100]")
    return Selection(max_distance_m=args.max_distance_cm * CM, exclude_contact=True)


def _table(fit: Fit, gen: Generalization) -> Table:
    t = Table(title="Sensor model fit  d(ΔC) = α / (ΔC + β)")
    t.add_column("quantity")
    t.add_column("value", justify="right")
    rows = [
        ("α (cm·count)", f"{fit.alpha_cm:.3f}"),
        ("β (counts)", f"{fit.beta_counts:.3f}"),
        ("R²", f"{fit.r2:.4f}"),
        ("RMSE (cm)", f"{fit.rmse_m / CM:.3f}"),
        ("samples n", str(fit.n)),
        (
            "ΔC range (counts)",
            f"{fit.delta_c_range_counts[0]:.1f} … {fit.delta_c_range_counts[1]:.1f}",
        ),
        (
            "distance range (cm)",
            f"{fit.distance_range_m[0] / CM:.2f} … {fit.distance_range_m[1] / CM:.2f}",
        ),
        ("distance SD across groups (cm)", f"{gen.distance_sd_m / CM:.3f}"),
    ]
    for k, v in rows:
        t.add_row(k, v)
    return t


def _groups(gen: Generalization) -> Table:
    t = Table(title="The one model applied to each group's samples")
    for name in ("group", "n", "R²", "RMSE (cm)"):
        t.add_column(name, justify="left" if name == "group" else "right")
    for g in gen.groups:
        t.add_row(g.group, str(g.n), f"{g.r2:.4f}", f"{g.rmse_m / CM:.3f}")
    t.add_row("all", str(sum(g.n for g in gen.groups)), f"{gen.r2_pooled:.4f}", "")
    return t


def run_fit(args: argparse.Namespace) -> int:
    selection = _selection(args)
    sweeps, skipped = load_sweeps(args.files)
    try:
        fit = fit_sweeps(sweeps, selection)
    except CalibrationError as exc:
        raise InputError(f"cannot fit: {exc}") from None
    gen = generalization(fit, sweeps, selection)
    if args.write_rig is not None:
        comment = (
            f"n={fit.n}, R²={fit.r2:.4f}, RMSE {fit.rmse_m / CM:.3f} cm, "
            f"from {len(sweeps)} sweep(s)"
        )
        write_calibration(args.write_rig, fit.alpha_cm, fit.beta_counts, comment)
    if args.json:
        doc = fit.to_json() | {"generalization": gen.to_json(), "skipped": skipped}
        if args.write_rig is not None:
            doc["rig_written"] = str(args.write_rig)
        sys.stdout.write(json.dumps(doc, indent=2) + "\n")
        return 0
    console = Console()
    console.print(_table(fit, gen))
    console.print(_groups(gen))
    if skipped:
        console.print(f"[yellow]{len(skipped)} recorded sweep(s) left out of the fit:[/yellow]")
        for line in skipped:
            console.print(f"  {line}", highlight=False)
    if args.write_rig is not None:
        console.print(f"wrote calibration to {args.write_rig}")
    return 0
