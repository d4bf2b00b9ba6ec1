"""Speed of a fault campaign: N sessions of protocols/smoke.yaml under random faults.

Runs ``campaigns/smoke-faults.yaml`` (every simulated fault kind, drawn at random;
docs/safety.md "Fault campaigns") for ``--sessions`` sessions on ``--workers`` local
processes (or ``--ray local``), each checked, and prints the rate, the machine's
load before and after (``os.getloadavg``: the machine may be shared) and the table
by fault kind. The figures are what this run measured; nothing is extrapolated.

    python bench/campaign_speed.py [--sessions 1000] [--workers 2] [--ray] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from trialrunner.campaign.model import load_campaign
from trialrunner.campaign.report import markdown, table, violation_lines
from trialrunner.campaign.runner import run_campaign

REPO = Path(__file__).resolve().parent.parent
CAMPAIGN = REPO / "campaigns/smoke-faults.yaml"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--ray", action="store_true", help="run on a local Ray instance")
    ap.add_argument("--campaign", type=Path, default=CAMPAIGN)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    campaign = load_campaign(args.campaign).model_copy(update={"sessions": args.sessions})
    text = args.campaign.read_text(encoding="utf-8")
    load_before = os.getloadavg()
    cpu0 = os.times()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rows = run_campaign(campaign, text, Path(tmp) / "campaign", workers=args.workers,
                            ray="local" if args.ray else None)  # fmt: skip
        wall = time.perf_counter() - t0
    cpu1 = os.times()
    child_cpu = (cpu1.children_user + cpu1.children_system) - (
        cpu0.children_user + cpu0.children_system
    )
    result = {
        "sessions": len(rows),
        "workers": args.workers,
        "executor": "ray local" if args.ray else "local processes",
        "wall_s": round(wall, 1),
        "sessions_per_min": round(60 * len(rows) / wall, 1),
        "cpu_s_per_session": round(
            sum(float(r.get("cpu_s", 0)) for r in rows) / max(len(rows), 1), 3
        ),
        "worker_cpu_s": round(child_cpu, 1),
        "load_before": [round(x, 2) for x in load_before],
        "load_after": [round(x, 2) for x in os.getloadavg()],
        "violations": sum(len(r.get("violations") or []) for r in rows),
        "table": table(rows),
    }
    if args.json:
        print(json.dumps(result))
        return
    for k, v in result.items():
        if k != "table":
            print(f"{k:>18}: {v}")
    print()
    print(markdown(rows))
    for line in violation_lines(rows):
        print(line, file=sys.stderr)


if __name__ == "__main__":
    main()
