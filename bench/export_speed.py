"""Speed of ``trialrunner export``: one table per topic from a study's recordings.

Prints {"format", "sessions", "recordings", "rows", "tables", "wall_seconds",
"cpu_seconds", "rows_per_s", "output_mb"} for ``export_streams`` on DIR (any folder of
sessions; typically the 10-participant dry run of the paper's study), writing into a
temporary folder that is removed afterwards. ``cpu_seconds`` is this process's CPU
time: the figure to compare on a shared machine, where wall time depends on the
other jobs.

    python bench/export_speed.py DIR [--format parquet|csv] [--json]

To compare with another checkout (e.g. before a change), run the same script with
that checkout first on PYTHONPATH: the script imports whichever ``trialrunner`` is
found, and ``export_streams`` has had the same signature throughout.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from trialrunner.analysis.export import export_streams
from trialrunner.analysis.sessions import find_sessions


def measure(root: Path, fmt: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "export"
        done: list[int] = []
        started, cpu = time.perf_counter(), time.process_time()
        rows = export_streams([root], out, fmt, progress=lambda d, total: done.append(total))
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu
        size = sum(f.stat().st_size for f in out.iterdir())
    total = sum(rows.values())
    return {
        "format": fmt,
        "sessions": len(find_sessions([root])),
        "recordings": done[-1] if done else None,
        "rows": total,
        "tables": len(rows),
        "wall_seconds": round(wall, 1),
        "cpu_seconds": round(cpu, 1),
        "rows_per_s": round(total / wall) if wall > 0 else None,
        "output_mb": round(size / 1e6, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    result = measure(args.dir, args.format)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>13}: {v}")


if __name__ == "__main__":
    main()
