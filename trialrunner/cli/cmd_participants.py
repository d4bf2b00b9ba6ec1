"""``trialrunner participants check|list [DIR]``: validate and show the registry.

The registry (default ``participants/``) holds one ``<ID>.yaml`` per pseudonymous
participant; see ``participants/README.md``. ``list`` shows only what the files
hold: pseudonyms and measurements, never who anyone is.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from trialrunner.inputs.loader import load_registry

DEFAULT_DIR = Path("participants")
_DIR_HELP = "the registry folder (default participants/)"


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "participants",
        help="check or list the participant registry",
        description="The participant registry: one trialrunner.participant/1 YAML file per "
        "pseudonymous participant in a folder (default participants/).",
    )
    sub = parser.add_subparsers(dest="participants_command", metavar="ACTION")
    sub.required = True
    check = sub.add_parser(
        "check",
        help="validate every registry file",
        description="Validate every participant file in DIR (fields, pseudonyms, unique "
        "numbers); exit 2 with the file, line and field of the first problem.",
    )
    check.add_argument(
        "dir", nargs="?", type=Path, default=DEFAULT_DIR, metavar="DIR", help=_DIR_HELP
    )
    check.set_defaults(func=run_check)
    listing = sub.add_parser(
        "list",
        help="a table of the registered participants",
        description="A table of the participants registered in DIR: ID, number, arm and fist "
        "measurements, handedness, consent and consent form.",
    )
    listing.add_argument(
        "dir", nargs="?", type=Path, default=DEFAULT_DIR, metavar="DIR", help=_DIR_HELP
    )
    listing.add_argument("--json", action="store_true", help="machine-readable output")
    listing.set_defaults(func=run_list)


def run_check(args: argparse.Namespace) -> int:
    registry = load_registry(args.dir)
    ids = ", ".join(sorted(registry, key=lambda i: registry[i].number)) or "none"
    print(f"OK {args.dir}: {len(registry)} participants ({ids})")
    return 0


def run_list(args: argparse.Namespace) -> int:
    registry = sorted(load_registry(args.dir).values(), key=lambda p: p.number)
    if args.json:
        entries = [p.model_dump(mode="json", exclude_none=True) for p in registry]
        print(json.dumps(entries, indent=2))
        return 0
    table = Table(header_style="bold")
    for name in ("id", "number", "arm cm", "fist cm", "handedness", "consent", "form"):
        table.add_column(name, justify="right" if name.endswith(("cm", "number")) else "left")
    for p in registry:
        table.add_row(
            p.id,
            str(p.number),
            f"{p.arm_length_cm:g}",
            f"{p.fist_height_cm:g}",
            p.handedness,
            p.consent.status,
            p.consent.form_version,
        )
    Console(highlight=False).print(table)
    return 0
