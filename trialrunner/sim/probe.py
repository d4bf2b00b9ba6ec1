"""The fault probe: what the simulated rig really did, in order, for the checker.

A light recorder beside the session's own record, written by the simulated devices
and the injector (never by the engine): every command the arm received and every
halt it was asked for (with how each ended), every stop the monitor latched (its
listener), every acknowledgement asked, and each fault's effect switching on and
off at the device. ``campaign.check`` reads it with the journal, so a check sees
what the arm got, not what the engine meant to send or what the fault was meant
to do.

One JSON object per line, ``{"seq", "t_ns", "ev", ...}``: ``seq`` orders events of
the same instant (the simulated clock has many), ``t_ns`` is session-clock time as
the journal has it. Lines are buffered and written at each stop, at each
acknowledgement and when the session ends; a fault that kills the process writes
them first (the probe is the test's instrument, not part of what is tested).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

from trialrunner.clock import Clock

PROBE = "fault-probe.jsonl"


class Probe:
    def __init__(self, clock: Clock, path: Path | None = None, seq: int = 0) -> None:
        self.clock = clock
        self.seq = seq
        self._lines: list[str] = []
        self._file: IO[str] | None = None
        self.events: list[dict[str, Any]] = []  # kept in memory too (tests, dry-run --check)
        if path is not None:
            self.attach(path)

    def attach(self, path: Path) -> None:
        """Write to ``path`` from now on (appending: a resumed session continues it,
        numbering on from its last event)."""
        before = read_probe(path)
        if before:
            self.seq = max(self.seq, max(int(e.get("seq", 0)) for e in before))
        self._file = open(path, "a", encoding="utf-8")  # noqa: SIM115 - closed by close()

    def event(self, ev: str, **fields: Any) -> None:
        self.seq += 1
        entry = {"seq": self.seq, "t_ns": self.clock.to_ns(self.clock.now()), "ev": ev, **fields}
        self.events.append(entry)
        self._lines.append(json.dumps(entry, allow_nan=False, default=str))

    def flush(self) -> None:
        if self._file is not None and self._lines:
            self._file.write("\n".join(self._lines) + "\n")
            self._file.flush()
        self._lines.clear()

    def close(self) -> None:
        self.flush()
        if self._file is not None:
            self._file.close()
            self._file = None


def read_probe(path: Path) -> list[dict[str, Any]]:
    """The probe's events (a torn last line, from a kill, is skipped)."""
    out = []
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    for line in text.splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out
