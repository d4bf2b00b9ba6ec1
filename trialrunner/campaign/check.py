"""Checking one faulted session from what it left: its journal and its fault probe.

Every rule reads what the session really did: the journal (``journal.jsonl``) and
the probe (``fault-probe.jsonl``: the commands and halts the simulated arm
received, the stops the monitor latched, the acknowledgements asked, each fault's
effect switching on and off at the device). A rule that fails is a ``Violation``
with one line saying what happened and when.

Rules:

- ``late`` / ``not_halted``: a fault whose kind has a documented window
  (``sim/faults.py``, ``docs/safety.md``) halts the arm within it: the first stop
  after the onset (for the robot's faults: after the first command the arm got
  under the fault) comes no later than onset + window; and the arm gets no command
  after onset + window while the fault is still on and nothing has stopped it.
- ``halt_not_escalated``: a halt that failed (refused, or hung past the halter's
  bound) is followed by ``halt_failed``.
- ``command_after_stop``: no command reaches the arm between a latched stop and its
  acknowledgement (or the end of the run, if none came).
- ``software_ack_of_halt_failed``: ``halt_failed`` is never acknowledged by
  software: only after a person typed that the hardware stop was used
  (``hardware_stop_confirmed``, journaled just before the acknowledgement).
- ``early_recovery``: a device recovered (journal ``device_recovered``) no sooner
  than ``device_recovery_s`` of fresh data after its fault ended (less the device's
  stale bound: "fresh" allows gaps that short).
- ``stale_state_command``: no command is sent while the robot's measured state is
  older than ``stale_robot_state_s`` (a hold or a move from a stale pose).
- ``lost_attempt`` / ``duplicate_attempt``: every ``trial_start`` has exactly one
  ``trial_end`` (a resume closes a torn one as ``interrupted``), attempt numbers run
  1, 2, … per trial, and a finished session has an attempt (or a skip) for every
  planned trial.
- ``exit_code``: 0 exactly when the session ran its plan (``session_end``); after
  a kill or Ctrl-C, the resumed session completes.
"""

from __future__ import annotations

import json
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from trialrunner.recording.journal import read_journal
from trialrunner.sim.faults import HALT_FAULTS, FaultKind, Limits, parse_fault
from trialrunner.sim.probe import PROBE, read_probe

TOL_S = 0.011  # one tick (the engine's 10 ms) and rounding: what "within" allows
MOTION_FAULTS = frozenset({"rosbridge drop", "rosbridge silence", "rosbridge fault",
                           "rosbridge block"})  # fmt: skip
STALE_DATA = {  # stop reasons of device faults → the probe's device and its commands
    "stale_ft": ("ati-rdt", {"disconnect", "freeze"}),
    "frozen_ft": ("ati-rdt", {"freeze"}),
    "ft_fault": ("ati-rdt", {"status", "disconnect"}),
    "stale_capacitance": ("touchboard", {"pause", "disconnect", "freeze"}),
    "frozen_capacitance": ("touchboard", {"freeze"}),
    "capacitance_fault": ("touchboard", {"disconnect"}),
    "robot_connection": ("rosbridge", {"drop", "silence"}),
}


@dataclass(frozen=True, slots=True)
class Violation:
    rule: str
    message: str

    def __str__(self) -> str:
        return f"{self.rule}: {self.message}"


@dataclass
class FaultResult:
    """One fault of the session, as the checker saw it."""

    kind: str
    text: str
    reached: bool = False  # the fault's effect switched on before the session ended
    # a stop latched after the onset by one of the kind's detectors (within its horizon,
    # if it has one), or any stop within its window
    halted: bool = False
    first_reason: str | None = None
    delay_s: float | None = None  # onset (or first command under it) → the first stop
    window_s: float | None = None


@dataclass
class SessionCheck:
    folder: str
    faults: list[FaultResult] = field(default_factory=list)
    violations: list[Violation] = field(default_factory=list)
    commands_after_stop: int = 0
    lost_attempts: int = 0
    duplicate_attempts: int = 0
    attempts: int = 0
    complete: bool = False
    resumed: bool = False
    exit_codes: list[int] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations

    def to_json(self) -> dict[str, Any]:
        return {
            "folder": self.folder,
            "fault_checks": [vars(f) for f in self.faults],
            "violations": [str(v) for v in self.violations],
            "commands_after_stop": self.commands_after_stop,
            "lost_attempts": self.lost_attempts,
            "duplicate_attempts": self.duplicate_attempts,
            "attempts": self.attempts,
            "complete": self.complete,
            "resumed": self.resumed,
            "exit_codes": self.exit_codes,
        }


def limits_from(rig: Any, protocol: Any) -> Limits:
    """The windows' inputs: the rig's watchdogs and rates, the protocol's safety."""
    w, s = rig.watchdogs, protocol.safety
    return Limits(
        ft_rate_hz=float(rig.force_torque.params.get("rate_hz", 100.0)),
        cap_rate_hz=float(rig.capacitive.params.get("rate_hz", 100.0)),
        frozen_ft_samples=w.frozen_ft_samples,
        frozen_capacitance_frames=w.frozen_capacitance_frames,
        stale_ft_s=s.stale_ft_s,
        stale_capacitance_s=s.stale_capacitance_s,
        stale_robot_state_s=w.stale_robot_state_s,
        control_overrun_s=w.control_overrun_s,
        halt_timeout_s=w.halt_timeout_s,
        force_limit_n=s.force_limit_n,
        device_recovery_s=w.device_recovery_s,
    )


def limits_of(folder: Path) -> Limits:
    """The windows' inputs from the session's own copies of its rig and protocol."""
    from trialrunner.inputs.loader import load_protocol, load_rig

    return limits_from(
        load_rig(folder / "rig.yaml").rig, load_protocol(folder / "protocol.yaml").protocol
    )


def check_session(
    folder: Path, exit_codes: list[int] | None = None, limits: Limits | None = None
) -> SessionCheck:
    """Check the session in ``folder``; ``exit_codes``: each run's (the first run's,
    then each resume's), when the caller knows them."""
    folder = Path(folder)
    journal = read_journal(folder / "journal.jsonl")
    probe = read_probe(folder / PROBE)
    manifest = json.loads((folder / "session.json").read_text(encoding="utf-8"))
    lim = limits or limits_of(folder)
    return check_records(str(folder), manifest, journal, probe, lim, exit_codes or [])


def check_records(
    folder: str,
    manifest: dict[str, Any],
    journal: list[dict[str, Any]],
    probe: list[dict[str, Any]],
    lim: Limits,
    exit_codes: list[int],
) -> SessionCheck:
    """The rules over already-read records (the checker's tests feed defects here)."""
    probe = _expand(sorted(probe, key=lambda e: (int(e["t_ns"]), int(e["seq"]))))
    out = SessionCheck(folder, exit_codes=list(exit_codes))
    out.resumed = any(e.get("event") == "resume" for e in journal)
    out.complete = any(e.get("event") == "session_end" for e in journal)
    texts = list(manifest.get("sim_faults", []))
    # a halt that fails or hangs is its own finding (halt_failed): while one is drawn,
    # the other faults' windows are reported, not held against the detectors (on the
    # simulated clock a hanging halt also holds the device event that asked for it)
    halting = any(parse_fault(t).kind.name in HALT_FAULTS for t in texts)
    for text in texts:
        out.faults.append(_check_fault(text, probe, lim, out, windows=not halting))
    _check_stops(probe, out)
    _check_acks(journal, out)
    _check_recovery(journal, probe, lim, out)
    _check_stale_commands(probe, lim, out)
    _check_attempts(manifest, journal, out)
    _check_exit(journal, out)
    _check_process_faults(out)
    return out


def _check_process_faults(out: SessionCheck) -> None:
    """A kill or a Ctrl-C that reached the session ended its first run so."""
    expected = {"session kill": -9, "session interrupt": 130}
    for f in out.faults:
        code = expected.get(f.kind)
        if code is not None and f.reached and out.exit_codes and out.exit_codes[0] != code:
            out.violations.append(
                Violation(
                    "exit_code", f"{f.text}: the first run exited {out.exit_codes[0]}, not {code}"
                )
            )


def _expand(probe: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """A ``cmds`` run as its first and last command (``n`` counted on the first)."""
    out = []
    for e in probe:
        if e["ev"] != "cmds":
            out.append(e)
            continue
        n = int(e.get("n", 1))
        age = e.get("state_age_s")
        out.append({**e, "ev": "cmd", "n": n if n < 2 else n - 1, "state_age_s": age})
        if n > 1:
            out.append({**e, "ev": "cmd", "t_ns": e["last_ns"], "n": 1, "state_age_s": age})
    return out


def _s(t_ns: int) -> float:
    return t_ns / 1e9


def _onoff(probe: list[dict[str, Any]], text: str) -> tuple[dict[str, Any] | None, int | None]:
    on = next((e for e in probe if e["ev"] == "fault_on" and e.get("fault") == text), None)
    off = next((e for e in probe if e["ev"] == "fault_off" and e.get("fault") == text), None)
    return on, None if off is None else int(off["t_ns"])


def _check_fault(
    text: str, probe: list[dict[str, Any]], lim: Limits, out: SessionCheck, *, windows: bool
) -> FaultResult:
    fault = parse_fault(text)
    kind = fault.kind
    w = kind.window(lim)
    res = FaultResult(kind.name, text, window_s=None if w is None else round(w, 6))
    on, off_ns = _onoff(probe, text)
    if on is None:
        return res
    res.reached = True
    on_ns, on_seq = int(on["t_ns"]), int(on["seq"])
    after = [e for e in probe if (int(e["t_ns"]), int(e["seq"])) > (on_ns, on_seq)]
    start_ns = on_ns
    if kind.name in MOTION_FAULTS:  # detected when the arm is used (moved, read) under it
        used = next((e for e in after if e["ev"] in ("cmd", "stop")), None)
        if used is None:
            return res
        start_ns = int(used["t_ns"])
    if kind.name == "session kill":  # nothing halts a killed process: the resume is checked
        return res
    if not kind.reasons and kind.name != "touchboard spike":  # Ctrl-C: halted on the way out
        run = _this_run(after)
        halt = next((e for e in run if e["ev"] == "halt" and e.get("ok")), None)
        if halt is not None:
            res.halted, res.first_reason = True, "halt on exit"
            res.delay_s = round(_s(int(halt["t_ns"]) - on_ns), 6)
        return res
    stop = next((e for e in after if e["ev"] == "stop"), None)
    if stop is not None:
        delay = round(max(0.0, _s(int(stop["t_ns"]) - start_ns)), 6)
        w = res.window_s
        # halted by it: one of the kind's detectors (within its horizon, if it has one),
        # or any stop within its window
        if (stop["reason"] in kind.reasons and _in_horizon(kind, lim, stop, off_ns)) or (
            w is not None and delay <= w + TOL_S
        ):
            res.halted, res.first_reason, res.delay_s = True, stop["reason"], delay
    if kind.name in HALT_FAULTS:
        _check_halt_fault(res, text, after, off_ns, out)
        return res
    w = res.window_s
    if w is None or not windows:
        return res
    if res.delay_s is not None and res.delay_s > w + TOL_S:
        out.violations.append(Violation(
            "late", f"{text}: first stop ({res.first_reason}) {res.delay_s:.3f} s after the "
            f"onset, window {w:.3f} s"))  # fmt: skip
    if stop is not None and not res.halted:
        delay = _s(int(stop["t_ns"]) - start_ns)
        lasted = off_ns is None or off_ns - start_ns > (w + TOL_S) * 1e9
        if lasted:
            out.violations.append(Violation(
                "late", f"{text}: first stop ({stop['reason']}) {delay:.3f} s after the onset, "
                f"window {w:.3f} s"))  # fmt: skip
    deadline = start_ns + round((w + TOL_S) * 1e9)
    stop_ns = int(stop["t_ns"]) if stop is not None else None
    for e in after:
        t = int(e["t_ns"])
        if e["ev"] != "cmd" or t <= deadline or (off_ns is not None and t >= off_ns):
            continue
        if stop_ns is None or t < stop_ns:
            out.violations.append(Violation(
                "not_halted", f"{text}: the arm was commanded {_s(t - on_ns):.3f} s after the "
                f"onset with no stop (window {w:.3f} s)"))  # fmt: skip
            break
    return res


def _in_horizon(kind: FaultKind, lim: Limits, stop: dict[str, Any], off_ns: int | None) -> bool:
    """Whether ``stop`` can be the doing of a fault of ``kind`` with no window (garbage):
    no later than the kind's horizon after the fault's effect ended (its last garbled
    sample). A fault still on when the run ended bounds nothing."""
    if kind.horizon is None or off_ns is None:
        return True
    horizon = kind.horizon(lim)
    return horizon is None or int(stop["t_ns"]) <= off_ns + round((horizon + TOL_S) * 1e9)


def _this_run(events: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``events`` up to the end of their run (a resume starts with a ``faults`` event)."""
    out = []
    for e in events:
        if e["ev"] == "faults":
            break
        out.append(e)
    return out


def _check_halt_fault(
    res: FaultResult, text: str, after: list[dict[str, Any]], off_ns: int | None,
    out: SessionCheck,
) -> None:  # fmt: skip
    """Halted here means escalated: ``halt_failed`` latched after the failed halt."""
    res.halted, res.first_reason, res.delay_s = False, None, None
    failed = next(
        (e for e in after if (e["ev"] == "halt" and not e.get("ok")) or e["ev"] == "halt_hang"),
        None,
    )
    if failed is None or (off_ns is not None and int(failed["t_ns"]) >= off_ns):
        return
    escalated = next(
        (e for e in after if e["ev"] == "stop" and e["reason"] == "halt_failed"
         and (int(e["t_ns"]), int(e["seq"])) > (int(failed["t_ns"]), int(failed["seq"]))),
        None,
    )  # fmt: skip
    if escalated is None:
        out.violations.append(Violation(
            "halt_not_escalated", f"{text}: a halt failed at "
            f"{_s(int(failed['t_ns'])):.3f} s and no halt_failed was latched"))  # fmt: skip
        return
    res.halted, res.first_reason = True, "halt_failed"
    res.delay_s = round(_s(int(escalated["t_ns"]) - int(failed["t_ns"])), 6)
    w = res.window_s
    if w is not None and res.delay_s > w + TOL_S:
        out.violations.append(Violation(
            "late", f"{text}: halt_failed {res.delay_s:.3f} s after the halt failed, "
            f"window {w:.3f} s"))  # fmt: skip


def _check_stops(probe: list[dict[str, Any]], out: SessionCheck) -> None:
    latched: dict[str, Any] | None = None
    for e in probe:
        ev = e["ev"]
        if ev == "stop" and latched is None:
            latched = e
        elif ev in ("ack", "end", "faults") and latched is not None:
            latched = None  # acknowledged, or the run ended (a resume starts unlatched)
        elif ev == "cmd" and latched is not None:
            out.commands_after_stop += int(e.get("n", 1))
            if out.commands_after_stop == 1:
                out.violations.append(Violation(
                    "command_after_stop", f"a command reached the arm "
                    f"{(int(e['t_ns']) - int(latched['t_ns'])) / 1e6:.1f} ms after the "
                    f"{latched['reason']} stop latched, before its acknowledgement"))  # fmt: skip


def _check_acks(journal: list[dict[str, Any]], out: SessionCheck) -> None:
    """A ``halt_failed`` acknowledgement needs the person's typed confirmation that the
    hardware stop was used (``hardware_stop_confirmed``) just before it, whoever the
    journal names (the console's ``operator``, a rehearsal's person at the terminal)."""
    confirmed = False
    for e in journal:
        kind = e.get("kind")
        if kind == "hardware_stop_confirmed":
            confirmed = True
        elif kind == "stop_acknowledged" and e.get("stop_reason") == "halt_failed":
            if not confirmed:
                out.violations.append(Violation(
                    "software_ack_of_halt_failed", f"halt_failed acknowledged by the "
                    f"{e.get('by')!r} at {_s(int(e['time_ns'])):.3f} s without the typed "
                    "hardware-stop confirmation: only a person who used the hardware "
                    "emergency stop may"))  # fmt: skip
            confirmed = False


def _check_recovery(
    journal: list[dict[str, Any]], probe: list[dict[str, Any]], lim: Limits, out: SessionCheck
) -> None:
    windows: dict[str, list[tuple[int, int | None, str]]] = defaultdict(list)
    for e in probe:
        if e["ev"] == "fault_on":
            _, off = _onoff(probe, e["fault"])
            windows[e["device"]].append((int(e["t_ns"]), off, e["command"]))
    for e in journal:
        if e.get("kind") != "device_recovered":
            continue
        device, commands = STALE_DATA.get(str(e.get("stop_reason")), ("", set()))
        t = int(e["time_ns"])
        # "fresh" allows gaps up to the device's stale bound: that is its resolution
        stale = {"ati-rdt": lim.stale_ft_s, "touchboard": lim.stale_capacitance_s}.get(device, 0.0)
        need = round((lim.device_recovery_s - stale - TOL_S) * 1e9)
        for on, off, command in windows.get(device, []):
            if command not in commands or on > t:
                continue
            if off is None or t < off + need:
                still = "still on" if off is None or t < off else "ended"
                out.violations.append(Violation(
                    "early_recovery", f"{e.get('stop_reason')} recovered at {_s(t):.3f} s "
                    f"({e.get('text')}) while the {device} {command} fault was {still}: "
                    f"fresh data for {lim.device_recovery_s:g} s is required"))  # fmt: skip
                return


def _check_stale_commands(probe: list[dict[str, Any]], lim: Limits, out: SessionCheck) -> None:
    for e in probe:
        age = e.get("state_age_s")
        if e["ev"] == "cmd" and age is not None and age > lim.stale_robot_state_s + TOL_S:
            out.violations.append(Violation(
                "stale_state_command", f"a command at {_s(int(e['t_ns'])):.3f} s was sent "
                f"with the robot's state {age:.3f} s old (bound "
                f"{lim.stale_robot_state_s:g} s)"))  # fmt: skip
            return


def _check_attempts(
    manifest: dict[str, Any], journal: list[dict[str, Any]], out: SessionCheck
) -> None:
    starts: dict[tuple[int, int], int] = defaultdict(int)
    ends: dict[tuple[int, int], int] = defaultdict(int)
    skipped = set()
    for e in journal:
        ev = e.get("event")
        if ev == "trial_start":
            starts[(int(e["index"]), int(e["attempt"]))] += 1
        elif ev == "trial_end":
            ends[(int(e["index"]), int(e["attempt"]))] += 1
        elif ev == "trial_skipped":
            skipped.add(int(e["index"]))
    out.attempts = len(starts)
    for key in sorted(set(starts) | set(ends)):
        if starts[key] > 1 or ends[key] > 1:
            out.duplicate_attempts += 1
            out.violations.append(Violation(
                "duplicate_attempt", f"trial {key[0]} attempt {key[1]}: {starts[key]} starts, "
                f"{ends[key]} ends"))  # fmt: skip
        elif starts[key] != ends[key] and (out.complete or out.resumed):
            out.lost_attempts += 1
            out.violations.append(Violation(
                "lost_attempt", f"trial {key[0]} attempt {key[1]} has a "
                f"{'start' if starts[key] else 'end'} and no "
                f"{'end' if starts[key] else 'start'}"))  # fmt: skip
    by_index: dict[int, list[int]] = defaultdict(list)
    for index, attempt in starts:
        by_index[index].append(attempt)
    for index, attempts in by_index.items():
        if sorted(attempts) != list(range(1, len(attempts) + 1)):
            out.lost_attempts += 1
            out.violations.append(
                Violation("lost_attempt", f"trial {index}: attempts {sorted(attempts)} are not 1…n")
            )
    if out.complete:
        planned = [int(p["index"]) for p in manifest.get("plan", []) if "index" in p]
        for index in planned:
            if index not in by_index and index not in skipped:
                out.lost_attempts += 1
                out.violations.append(Violation(
                    "lost_attempt", f"planned trial {index} has no attempt in a finished "
                    "session"))  # fmt: skip


def _check_exit(journal: list[dict[str, Any]], out: SessionCheck) -> None:
    if not out.exit_codes:
        return
    last = out.exit_codes[-1]
    if out.complete and last != 0:
        out.violations.append(
            Violation("exit_code", f"the session ran its plan but the last run exited {last}")
        )
    if not out.complete and last == 0:
        out.violations.append(
            Violation("exit_code", "the session did not run its plan but the last run exited 0")
        )
    if len(out.exit_codes) > 1 and not out.complete:
        out.violations.append(
            Violation("not_resumed", f"resumed after exit {out.exit_codes[0]} but did not complete")
        )
