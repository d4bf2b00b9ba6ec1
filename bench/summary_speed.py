"""Speed of the analysis: summarizing a whole study from its recordings.

Prints {"sessions", "attempts", "messages", "wall_seconds", "messages_per_s",
"attempts_per_s", "read_seconds", "stock_read_seconds", "read_speedup"} for
``summarize_sessions`` on DIR (any folder of sessions), or on a fresh dry run of the
paper's study when ``--dry-run N`` is given (N simulated participants; the dry run
itself is not timed). ``read_speedup`` compares, in the same run, the analysis reader
with the stock seeking reader (``make_reader``, log-time order, JSON-decoded) on the
same files and topics.

    python bench/summary_speed.py DIR [--json]
    python bench/summary_speed.py --dry-run 10 [--workers 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from mcap.reader import make_reader

from trialrunner.analysis.read import load_recording
from trialrunner.analysis.summary import TOPICS, summarize_sessions

REPO = Path(__file__).resolve().parent.parent


def measure(root: Path) -> dict[str, Any]:
    started = time.perf_counter()
    doc = summarize_sessions([root])
    wall = time.perf_counter() - started
    files = sorted(root.rglob("trial-*.mcap"))
    t = time.perf_counter()
    messages = sum(sum(len(m) for m in load_recording(f, TOPICS).topics.values()) for f in files)
    ours = time.perf_counter() - t
    t = time.perf_counter()
    for f in files:
        with f.open("rb") as stream:
            for _, _, m in make_reader(stream).iter_messages(topics=list(TOPICS)):
                json.loads(m.data)
    stock = time.perf_counter() - t
    return {
        "sessions": len(doc["sessions"]),
        "attempts": len(doc["trials"]),
        "messages": messages,
        "wall_seconds": round(wall, 3),
        "messages_per_s": round(messages / wall) if wall > 0 else None,
        "attempts_per_s": round(len(doc["trials"]) / wall, 2) if wall > 0 else None,
        "read_seconds": round(ours, 3),
        "stock_read_seconds": round(stock, 3),
        "read_speedup": round(stock / ours, 2) if ours > 0 else None,
    }


def dry_run(out: Path, participants: int, workers: int) -> None:
    from trialrunner.modes.dry_run import DryRunJob, run_participant

    protocol = REPO / "protocols/erickson2018-dressing.yaml"
    jobs = [
        DryRunJob(protocol, REPO / "rigs/sim.yaml", out, n, 1, None)
        for n in range(1, participants + 1)
    ]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        list(pool.map(run_participant, jobs))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path, nargs="?")
    ap.add_argument("--dry-run", type=int, metavar="N", help="summarize a fresh dry run of N")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.dir is None and args.dry_run is None:
        ap.error("give DIR or --dry-run N")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.dir
        if root is None:
            root = Path(tmp)
            dry_run(root, args.dry_run, args.workers)
        result = measure(root)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>16}: {v}")


if __name__ == "__main__":
    main()
