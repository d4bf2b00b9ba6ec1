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
the journal has it. Accepted commands with nothing else between them are one
``cmds`` line (``t_ns`` of the first, ``last_ns``, ``n``, the oldest ``state_age_s``).
Lines are buffered and written at each stop, at each acknowledgement and when the
session ends; a fault that kills the process writes them first (the probe is the
test's instrument, not part of what is tested).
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
        self._run: dict[str, Any] | None = None  # consecutive accepted commands
        self._run_last_t = 0.0  # session time of the run's last command (its last_ns, lazily)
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
        if self._run is not None:
            self._end_run()
        self._add({"t_ns": self.clock.to_ns(self.clock.now()), "ev": ev, **fields})

    def command(self, state_age_s: float, *, ok: bool = True, **fields: Any) -> None:
        """A command the arm received. Consecutive accepted ones (nothing else between)
        are kept as one ``cmds`` run: its first and last time, count and the oldest
        robot state any of them was sent on (a session has ~10⁴ commands)."""
        if not ok or fields:
            self.event("cmd", ok=ok, state_age_s=state_age_s, **fields)
        else:
            self.accepted(state_age_s)

    def accepted(self, state_age_s: float) -> None:
        """``command(state_age_s)``: an accepted command (the robot's every tick)."""
        run = self._run
        if run is None:
            t_ns = self.clock.to_ns(self.clock.now())
            self._run = {"t_ns": t_ns, "ev": "cmds", "last_ns": t_ns, "n": 1,
                         "state_age_s": state_age_s}  # fmt: skip
            return
        # the last one's time, converted once the run ends (~10⁴ commands a session)
        self._run_last_t = self.clock.now()
        run["n"] += 1
        if state_age_s > run["state_age_s"]:
            run["state_age_s"] = state_age_s

    def _end_run(self) -> None:
        run, self._run = self._run, None
        if run is not None:
            if run["n"] > 1:
                run["last_ns"] = self.clock.to_ns(self._run_last_t)
            self._add(run)

    def _add(self, entry: dict[str, Any]) -> None:
        self.seq += 1
        entry = {"seq": self.seq, **entry}
        self.events.append(entry)
        self._lines.append(json.dumps(entry, allow_nan=False, default=str))

    def flush(self) -> None:
        self._end_run()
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
