"""What several commands print the same way."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from rich.console import Console


def print_summary(sessions: list[Path], *, as_json: bool) -> None:
    """The summary of ``sessions`` from their recordings: rich tables, or the
    ``summarize --json`` document on stdout."""
    from trialrunner.analysis.summary import render_summary, summarize_sessions

    doc = summarize_sessions(sessions)
    if as_json:
        json.dump(doc, sys.stdout, indent=2, sort_keys=True)
        sys.stdout.write("\n")
    else:
        render_summary(doc, Console())
