"""Speed and size of a dry run: the full paper study for N simulated participants.

Prints {"participants", "workers", "attempts", "sim_seconds", "wall_seconds",
"speedup", "mcap_bytes", "all_bytes", "bytes_per_sim_second"}: simulated robot time
against wall time, recording included (the real session, engine and MCAP recorder),
and what the recordings weigh (``mcap_bytes``: the attempts' recordings;
``all_bytes``: everything the run wrote, session-level recordings and journals too).

With ``--split`` it also runs participant 1 alone, in this process, three ways and
prints the CPU seconds of each and their differences, measured in the same run:
with no recording at all (the simulated world, the engine and the safety monitor),
with every message JSON-encoded but not written (+ encoding), and recorded to MCAP
(+ the recorder, the MCAP writer, compression and the disk). The first is split
further by module with cProfile (the profiler's own overhead inflates areas with many
small calls, so those shares are indicative). The variants swap the session store's
``open_recorder`` for a null or encode-only recorder: a measurement device, not a
feature.

    python bench/dry_run_speed.py [--participants 10] [--workers 2] [--split] [--json]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import pstats
import tempfile
import time
from collections import Counter
from collections.abc import Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from trialrunner.modes.dry_run import DryRunJob, run_participant
from trialrunner.recording import store
from trialrunner.recording.base import NullRecorder
from trialrunner.recording.journal import read_journal
from trialrunner.recording.jsonenc import encode_message

REPO = Path(__file__).resolve().parent.parent
AREAS = (
    ("trialrunner/sim/", "simulated world and devices"),
    ("trialrunner/engine/", "engine"),
    ("trialrunner/safety", "safety monitor"),
    ("trialrunner/clock", "clock"),
    ("trialrunner/devices/", "device base classes"),
    ("trialrunner/control", "control law"),
)


def sim_seconds(session: Path) -> float:
    """Simulated time covered by a session, from its journal's clock."""
    entries = read_journal(session / "journal.jsonl")
    times = [int(e["time_ns"]) for e in entries]
    return (max(times) - min(times)) / 1e9


class _EncodeOnly(NullRecorder):
    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        encode_message(message)


@contextmanager
def _recorder(kind: str) -> Iterator[None]:
    if kind == "mcap":
        yield
        return
    original = store.SessionStore.open_recorder
    rec = NullRecorder if kind == "none" else _EncodeOnly
    store.SessionStore.open_recorder = lambda self, *a, **k: rec()  # type: ignore[assignment,method-assign]
    try:
        yield
    finally:
        store.SessionStore.open_recorder = original  # type: ignore[method-assign]


def _one(protocol: Path, kind: str, profile: cProfile.Profile | None = None) -> float:
    with tempfile.TemporaryDirectory() as tmp, _recorder(kind):
        job = DryRunJob(protocol, REPO / "rigs/sim.yaml", Path(tmp), 1, 0)
        t0 = time.process_time()
        if profile is not None:
            profile.enable()
        run_participant(job)
        if profile is not None:
            profile.disable()
        return time.process_time() - t0


def split(protocol: Path) -> dict[str, Any]:
    none = _one(protocol, "none")
    encoded = _one(protocol, "encode")
    recorded = _one(protocol, "mcap")
    prof = cProfile.Profile()
    _one(protocol, "none", prof)
    areas: Counter[str] = Counter()
    for (path, _, _), (_, _, own, _, _) in pstats.Stats(prof).stats.items():  # type: ignore[attr-defined]
        label = next((name for key, name in AREAS if key in path), "other (stdlib, builtins)")
        areas[label] += own
    total = sum(areas.values()) or 1.0
    return {
        "cpu_s_no_recording": round(none, 2),
        "cpu_s_encoding": round(encoded - none, 2),
        "cpu_s_recorder_writer_disk": round(recorded - encoded, 2),
        "cpu_s_recorded": round(recorded, 2),
        "no_recording_profile_share": {k: round(v / total, 3) for k, v in areas.most_common()},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--protocol", type=Path, default=REPO / "protocols/erickson2018-dressing.yaml")
    ap.add_argument("--split", action="store_true", help="CPU split of participant 1")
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
        # everything the run wrote: the session-level recordings, journals and copies too
        written = sum(f.stat().st_size for f in Path(tmp).rglob("*") if f.is_file())
    result: dict[str, Any] = {
        "participants": args.participants,
        "workers": args.workers,
        "attempts": len(files),
        "sim_seconds": round(sim, 1),
        "wall_seconds": round(wall, 2),
        "speedup": round(sim / wall, 1),
        "mcap_bytes": size,
        "all_bytes": written,
        "bytes_per_sim_second": round(size / sim),
    }
    if args.split:
        result["split"] = split(args.protocol)
    if args.json:
        print(json.dumps(result))
    else:
        for k, v in result.items():
            print(f"{k:>20}: {v}")


if __name__ == "__main__":
    main()
