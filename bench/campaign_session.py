"""One or more sessions of a fault campaign in this process, for an instruction count.

The machine is shared, so CPU seconds move with its load; an instruction count does
not. This runs the given sessions of ``campaigns/smoke-faults.yaml`` (as a campaign
worker runs them: run, resume if need be, check) after every import, so a run with
``0`` (no session) counts the imports alone:

    PYTHONHASHSEED=1 valgrind --tool=cachegrind --cache-sim=no \\
        --cachegrind-out-file=/dev/null python bench/campaign_session.py 3
    PYTHONHASHSEED=1 valgrind ... python bench/campaign_session.py 0   # the imports

The difference of the two ``I refs`` is the session's. Fix ``PYTHONHASHSEED``: the
string hashes move attribute and dict lookups by a few per cent between runs.
"""

from __future__ import annotations

import argparse
import importlib
import tempfile
from pathlib import Path

from trialrunner.campaign.draw import draw_session
from trialrunner.campaign.model import load_campaign
from trialrunner.campaign.session import run_session

CAMPAIGN = Path(__file__).resolve().parent.parent / "campaigns/smoke-faults.yaml"
for _module in ("trialrunner.modes.dry_run", "trialrunner.campaign.check"):
    importlib.import_module(_module)  # every import before the first session


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("numbers", help="session numbers, comma-separated (0: none)")
    ap.add_argument("--campaign", type=Path, default=CAMPAIGN)
    args = ap.parse_args()
    campaign = load_campaign(args.campaign)
    numbers = [int(n) for n in args.numbers.split(",") if int(n) > 0]
    with tempfile.TemporaryDirectory() as tmp:
        for n in numbers:
            spec = draw_session(campaign, n, Path(tmp))
            row = run_session(spec)
            print(n, " ".join(spec.faults) or "no fault", "violations:", row.get("violations"))


if __name__ == "__main__":
    main()
