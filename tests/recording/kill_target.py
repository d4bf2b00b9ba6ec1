"""A process that records in real time until it is killed (run by the crash tests).

usage: python kill_target.py OUT.mcap FLUSH_INTERVAL_S
Writes /ft at 500 Hz and /capacitance at 100 Hz of real time and prints the
session time of each written batch on stdout, so the parent knows a lower bound
of what was handed to the recorder when it sends SIGKILL.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from trialrunner.recording.mcap_recorder import McapRecorder


def main() -> None:
    out, interval = Path(sys.argv[1]), float(sys.argv[2])
    t0 = time.monotonic()
    recorder = McapRecorder(
        out,
        to_ns=lambda t: 1_700_000_000_000_000_000 + round(t * 1e9),
        metadata={"trial": {"spec": "{}"}},
        attachments=[("protocol.yaml", "application/yaml", b"study: crash\n")],
        flush_interval_s=interval,
    )
    n = 0
    sys.stdout.write("ready\n")
    sys.stdout.flush()
    while True:
        t = time.monotonic() - t0
        for _ in range(5):
            recorder.write(
                "/ft", t, {"fx": 0.1, "fy": 0.2, "fz": n * 1e-3, "tx": 0, "ty": 0, "tz": 0}
            )
            n += 1
        recorder.write(
            "/capacitance",
            t,
            {"raw_counts": 600, "baseline_counts": 640.0, "delta_c": 40.0, "distance_m": 0.02},
        )
        sys.stdout.write(f"{t:.6f}\n")
        sys.stdout.flush()
        time.sleep(0.01)


if __name__ == "__main__":
    main()
