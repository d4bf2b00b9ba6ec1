"""``trialrunner export DIR... --format csv|parquet [--out OUTDIR]``: per-sample tables."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from trialrunner.analysis.export import FORMATS, export_streams
from trialrunner.cli.output import check_output_dir
from trialrunner.cli.progress import Reporter


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = subparsers.add_parser(
        "export",
        help="write per-sample tidy tables of every recorded stream",
        description="Write one table per topic (a row per message, with participant, session, "
        "index, attempt and time columns) over every attempt at or below DIR. A damaged chunk "
        "(CRC mismatch) is left out and named on stderr, and the exit code is 1. Parquet needs "
        "pyarrow (in a checkout: pip install -e '.[parquet]').",
    )
    p.add_argument(
        "dirs", nargs="+", type=Path, metavar="DIR", help="session folders, or folders above them"
    )
    p.add_argument("--format", choices=FORMATS, default="csv", help="table format (default csv)")
    p.add_argument("--out", type=Path, metavar="OUTDIR", help="output folder (default DIR/export)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    out = args.out if args.out is not None else args.dirs[0] / "export"
    check_output_dir(out)
    read_errors: list[str] = []
    with Reporter("export", 0, "recordings") as progress:
        rows = export_streams(
            list(args.dirs), out, args.format, read_errors, progress=progress.update
        )
    table = Table(title=f"Exported to {out}")
    table.add_column("table")
    table.add_column("rows", justify="right")
    for name, n in rows.items():
        table.add_row(name, str(n))
    Console().print(table)
    for problem in read_errors:
        sys.stderr.write(f"{problem}\n")
    return 1 if read_errors else 0  # damaged data was left out: say so in the exit code
