"""``trialrunner report DIR... --out OUTDIR``: figures and a Markdown report from recordings."""

from __future__ import annotations

import argparse
from pathlib import Path

from rich.console import Console

from trialrunner.analysis.report import write_report
from trialrunner.cli.output import check_output_dir


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "report",
        help="write figures and a Markdown report from recorded sessions",
        description="Draw the study's figures (PNG) from the recordings at or below DIR and "
        "write report.md embedding them with the summary tables; a figure or table without "
        "data says so instead of being drawn empty. Needs matplotlib "
        "(in a checkout: pip install -e '.[figures]').",
    )
    p.add_argument(
        "dirs", nargs="+", type=Path, metavar="DIR", help="session folders, or folders above them"
    )
    p.add_argument("--out", type=Path, required=True, metavar="OUTDIR", help="output folder")
    p.add_argument(
        "--calibration",
        type=Path,
        nargs="+",
        default=[],
        metavar="CSV",
        help="extra calibration sweeps in the lab's CSV format to fit and plot",
    )
    p.add_argument(
        "--study",
        metavar="ID",
        help="report only the sessions of this study (ID, or ID@HASH-PREFIX); required "
        "when DIR holds sessions of more than one protocol",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_output_dir(args.out)
    from trialrunner.cli.progress import Reporter

    with Reporter("report", 0, "session reads") as progress:
        report = write_report(
            list(args.dirs), args.out, args.calibration, args.study, progress.update_of
        )
    Console().print(f"wrote {report} and its figures")
    return 0
