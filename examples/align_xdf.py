"""Put a LabRecorder XDF file and a session's MCAP recordings on one time line.

    python examples/align_xdf.py RECORDING.xdf runs/STUDY/P01/session-01

Each MCAP file a session writes with ``--lsl`` starts with a ``/lsl_clock`` message:
the session time ``session_t_s`` (MCAP log time ``log_time_ns``) that was
``lsl_t_s`` on the LSL clock, and ``pace`` (session seconds per LSL second: 1 live,
X in a dry run at ``--pace X``). So an LSL timestamp maps to an MCAP log time by

    log_time_ns = log_time_ns0 + (lsl_t - lsl_t_s) * pace * 1e9

(a resumed session has one mapping per run; each LSL time uses the latest that
starts before it). pyxdf's clock synchronisation first puts every stream of the
XDF file on the recording computer's LSL clock, the one trialrunner's stamps are
on when both run on one computer; with trialrunner on another computer it maps
them onto that one, which is what makes the lab's EEG and the robot comparable.
Timestamps are not de-jittered here (``dejitter_timestamps=False``): the stamps
trialrunner sends are the session clock's own, and a fit would move them.

Prints, per marker of ``trialrunner.events``, its MCAP log time and the log time of
the recorded ``/trial`` message it stands for. Needs ``pyxdf`` (the ``xdf`` extra).
"""

from __future__ import annotations

import bisect
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.recording.reader import read_messages
from trialrunner.recording.topics import LSL_CLOCK, TRIAL


@dataclass(frozen=True)
class ClockMapping:
    lsl_t_s: float
    log_time_ns: int
    pace: float

    def log_time(self, lsl_t: float) -> int:
        return self.log_time_ns + round((lsl_t - self.lsl_t_s) * self.pace * 1e9)


def mappings(session: Path) -> list[ClockMapping]:
    """Every LSL clock mapping the session's recordings hold, in LSL time order."""
    found: set[ClockMapping] = set()
    for path in sorted(session.glob("*.mcap")):
        for _, _, m in read_messages(path, [LSL_CLOCK], log_time_order=False):
            found.add(ClockMapping(m["lsl_t_s"], m["log_time_ns"], m["pace"]))
    return sorted(found, key=lambda c: c.lsl_t_s)


def to_log_time(maps: list[ClockMapping], lsl_t: float) -> int:
    starts = [m.lsl_t_s for m in maps]
    i = max(0, bisect.bisect_right(starts, lsl_t) - 1)
    return maps[i].log_time(lsl_t)


def load_streams(xdf: Path) -> dict[str, dict[str, Any]]:
    import pyxdf

    streams, _ = pyxdf.load_xdf(str(xdf), dejitter_timestamps=False)
    return {s["info"]["name"][0]: s for s in streams}


def align(xdf: Path, session: Path) -> list[dict[str, Any]]:
    """Per trial marker: its LSL time, the MCAP log time it maps to, and the log
    time of the recorded ``/trial`` message (start or end) of that attempt."""
    maps = mappings(session)
    if not maps:
        raise SystemExit(f"{session}: no /lsl_clock message (was the session run with --lsl?)")
    trial_times: dict[tuple[str, int, int], int] = {}
    for path in sorted(session.glob("trial-*.mcap")):
        for _, log_time, m in read_messages(path, [TRIAL], log_time_order=False):
            trial_times[(f"trial_{m['marker']}", m["index"], m["attempt"])] = log_time
    events = load_streams(xdf)["trialrunner.events"]
    rows = []
    for (text,), lsl_t in zip(events["time_series"], events["time_stamps"], strict=True):
        marker = json.loads(text)
        key = (marker["event"], marker.get("index"), marker.get("attempt"))
        if key[0] not in ("trial_start", "trial_end"):
            continue
        rows.append({"event": key[0], "index": key[1], "attempt": key[2], "lsl_t": float(lsl_t),
                     "log_time_ns": to_log_time(maps, float(lsl_t)),
                     "recorded_log_time_ns": trial_times.get(key)})  # fmt: skip
    return rows


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__.split("\n\n")[1], file=sys.stderr)
        return 2
    for row in align(Path(argv[0]), Path(argv[1])):
        recorded = row["recorded_log_time_ns"]
        off = (
            ""
            if recorded is None
            else f"  (recorded {recorded}, Δ {row['log_time_ns'] - recorded} ns)"
        )
        print(
            f"{row['event']:<12} trial {row['index']} a{row['attempt']}  LSL {row['lsl_t']:.6f} s"
            f"  → log time {row['log_time_ns']}{off}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
