"""The setpoint stream a real arm receives: rates by motion, over rosbridge.

Runs a robot-in-the-loop rehearsal (``emulate session``) of one fast capacitive trial
(``tests/robots/data/quick.yaml``, control law at 10 Hz) with the real ``rosbridge``
adapter against the rosbridge emulator on 127.0.0.1, and reads each attempt's
recording: every ``/command`` the gate sent, with its ``source`` (``transit``,
``controller``) and log time. Prints the median rate (1 / median interval between
consecutive setpoints of one source) and the median step per source, and how many
setpoints reached the server.

Prints {"transit_hz", "controller_hz", "transit_step_mm", "controller_step_mm",
"received"}.

    python bench/command_rate.py [--json]
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from trialrunner.cli import main as cli
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.recording.reader import read_messages

REPO = Path(__file__).resolve().parents[1]
QUICK = REPO / "tests" / "robots" / "data" / "quick.yaml"


def rig_text(url: str) -> str:
    text = (REPO / "rigs" / "robot-in-the-loop.yaml").read_text()
    return text.replace("ws://127.0.0.1:9090", url).replace("max_speed_cm_s: 10",
                                                            "max_speed_cm_s: 25")  # fmt: skip


def measure() -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp, RosbridgeEmulator(
        RosbridgeSetup(halt_service="/arm/halt")
    ) as em:  # fmt: skip
        rig = Path(tmp) / "rig.yaml"
        rig.write_text(rig_text(em.url))
        out = Path(tmp) / "out"
        code = cli(["emulate", "session", "--protocol", str(QUICK), "--rig", str(rig),
                    "--out", str(out)])  # fmt: skip
        if code != 0:
            raise SystemExit(f"the rehearsal did not run (exit {code})")
        by_source: dict[str, list[tuple[int, tuple[float, float, float]]]] = {}
        for f in sorted(out.rglob("trial-*.mcap")):
            for topic, ns, msg in read_messages(f):
                if topic == "/command":
                    by_source.setdefault(msg["source"], []).append(
                        (ns, (msg["x"], msg["y"], msg["z"]))
                    )
        received = len(em.commands())
    result: dict[str, Any] = {"received": received}
    for source in ("transit", "controller"):
        points = by_source.get(source, [])
        gaps = [(b[0] - a[0]) / 1e9 for a, b in itertools.pairwise(points)]
        steps = [math.dist(a[1], b[1]) * 1000 for a, b in itertools.pairwise(points)]
        gaps = [g for g in gaps if 0 < g < 0.5]  # within one motion
        result[f"{source}_hz"] = round(1 / statistics.median(gaps), 1) if gaps else None
        result[f"{source}_step_mm"] = round(statistics.median(steps), 2) if steps else None
    return result


def main() -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    ap.add_argument("--json", action="store_true", help="one JSON object only")
    args = ap.parse_args()
    result = measure()
    if not args.json:
        sys.stderr.flush()
        print(f"transit: {result['transit_hz']} Hz, steps {result['transit_step_mm']} mm")
        print(f"controller: {result['controller_hz']} Hz, steps {result['controller_step_mm']} mm")
    print(json.dumps(result))


if __name__ == "__main__":
    main()
