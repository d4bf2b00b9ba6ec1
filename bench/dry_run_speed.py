"""Speed of a dry run: the full paper study for N simulated participants.

Prints {"participants", "sim_seconds", "wall_seconds", "speedup", "workers",
"attempts", "messages"}: simulated robot time against wall time, recording
included (the real session, engine and MCAP recorder).

    python bench/dry_run_speed.py [--participants 10] [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from trialrunner.dryrun import DryRunJob, run_participant
from trialrunner.recording.journal import read_journal

REPO = Path(__file__).resolve().parent.parent


def sim_seconds(session: Path) -> float:
    """Simulated time covered by a session, from its journal's clock."""
    entries = read_journal(session / "journal.jsonl")
    times = [e["time_ns"] for e in entries]
    return (max(times) - min(times)) / 1e9


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--protocol", type=Path, default=REPO / "protocols/erickson2018-dressing.yaml")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        jobs = [
            DryRunJob(args.protocol, REPO / "rigs/sim.yaml", Path(tmp), n, 0)
            for n in range(1, args.participants + 1)
        ]
        t0 = time.perf_counter()
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            sessions = list(pool.map(run_participant, jobs))
        wall = time.perf_counter() - t0
        sim = sum(sim_seconds(s) for s in sessions)
        files = [f for s in sessions for f in s.glob("trial-*.mcap")]
        size = sum(f.stat().st_size for f in files)
    result = {
        "participants": args.participants,
        "workers": args.workers,
        "attempts": len(files),
        "sim_seconds": round(sim, 1),
        "wall_seconds": round(wall, 2),
        "speedup": round(sim / wall, 1),
        "mcap_bytes": size,
    }
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>14}: {v}")


if __name__ == "__main__":
    main()
