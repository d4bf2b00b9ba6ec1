"""Fault commands for the emulators, as typed at ``trialrunner emulate`` or scheduled.

A command is a word and its arguments, e.g. ``disconnect 2`` or ``spike 300 5``;
``FAULTS`` lists what each emulator understands. ``apply_fault`` parses one and
calls the emulator's injection method, raising ``ValueError`` with usage on a bad
command, so the CLI can report it and carry on.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from trialrunner.emulators.ati_can import AtiCanEmulator
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.netft_can import NetFtCanEmulator
from trialrunner.emulators.rosbridge import RosbridgeEmulator
from trialrunner.emulators.touchboard import TouchBoardEmulator

Emulator = (
    TouchBoardEmulator | AtiRdtEmulator | AtiCanEmulator | NetFtCanEmulator | RosbridgeEmulator
)
Fault = tuple[str, Callable[[Any, list[str]], None]]


def _f(args: list[str], i: int, default: float | None = None) -> float:
    if i < len(args):
        return float(args[i])
    if default is None:
        raise ValueError("missing argument")
    return default


def _i(args: list[str], i: int, default: int | None = None) -> int:
    if i < len(args):
        return int(args[i], 0)
    if default is None:
        raise ValueError("missing argument")
    return default


def _fz(value: float) -> tuple[float, float, float, float, float, float]:
    return (0.0, 0.0, value, 0.0, 0.0, 0.0)


TOUCHBOARD: dict[str, Fault] = {
    "garbage": ("[BYTES=24]  random bytes inside the next frame",
                lambda e, a: e.inject_garbage(_i(a, 0, 24))),
    "text": ("[TEXT]  a line of other text (default: the MPR121 error)",
             lambda e, a: e.inject_text(" ".join(a) or "error setting up MPR121")),
    "overlong": ("[BYTES=400]  an over-long line", lambda e, a: e.inject_overlong(_i(a, 0, 400))),
    "drop": ("N  leave out the next N lines", lambda e, a: e.drop_lines(_i(a, 0))),
    "spike": ("COUNTS [FRAMES=1]  lower FDAT by COUNTS",
              lambda e, a: e.spike(_i(a, 0), _i(a, 1, 1))),
    "freeze": ("SECONDS  repeat the last value", lambda e, a: e.freeze(_f(a, 0))),
    "pause": ("SECONDS  send nothing, port open", lambda e, a: e.pause(_f(a, 0))),
    "disconnect": ("SECONDS  unplug, then come back", lambda e, a: e.disconnect(_f(a, 0))),
}  # fmt: skip
ATI_RDT: dict[str, Fault] = {
    "disconnect": ("SECONDS  send nothing, forget the stream", lambda e, a: e.disconnect(_f(a, 0))),
    "gap": ("N  skip N sequence numbers", lambda e, a: e.sequence_gap(_i(a, 0))),
    "status": ("[WORD=0x80000000] [RECORDS=1]  a status-word error",
               lambda e, a: e.status_error(_i(a, 0, 0x80000000), _i(a, 1, 1))),
    "freeze": ("SECONDS  repeat the last values", lambda e, a: e.freeze(_f(a, 0))),
    "spike": ("FZ_N [RECORDS=1]  add FZ_N newtons along z",
              lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1))),
    "garbage": ("[PACKETS=1]  malformed packets", lambda e, a: e.garbage(_i(a, 0, 1))),
    "duplicate": ("[PACKETS=1]  send the last packet again", lambda e, a: e.duplicate(_i(a, 0, 1))),
}  # fmt: skip
ATI_CAN: dict[str, Fault] = {
    "disconnect": ("SECONDS  answer nothing", lambda e, a: e.disconnect(_f(a, 0))),
    "status": ("[WORD=0x8040] [POLLS=1]  a status-word error",
               lambda e, a: e.status_error(_i(a, 0, 0x8040), _i(a, 1, 1))),
    "freeze": ("SECONDS  repeat the last gauges", lambda e, a: e.freeze(_f(a, 0))),
    "spike": ("FZ_N [POLLS=1]  add FZ_N newtons along z",
              lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1))),
    "garbage": ("[FRAMES=1]  wrong-length frames", lambda e, a: e.garbage(_i(a, 0, 1))),
    "half": ("[POLLS=1]  answer only the first frame", lambda e, a: e.half_answers(_i(a, 0, 1))),
}  # fmt: skip


NETFT_CAN: dict[str, Fault] = {
    "disconnect": ("SECONDS  answer nothing", lambda e, a: e.disconnect(_f(a, 0))),
    "freeze": ("SECONDS  repeat the last values", lambda e, a: e.freeze(_f(a, 0))),
    "spike": ("FZ_N [POLLS=1]  add FZ_N newtons along z",
              lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1))),
    "garbage": ("[FRAMES=1]  wrong-length frames", lambda e, a: e.garbage(_i(a, 0, 1))),
    "missing": ("[POLLS=1]  leave one axis out", lambda e, a: e.missing_axis(_i(a, 0, 1))),
}  # fmt: skip
ROSBRIDGE: dict[str, Fault] = {
    "drop": ("[SECONDS=0]  cut every connection (no close frame), refuse new ones for SECONDS",
             lambda e, a: e.inject_drop(_f(a, 0, 0.0))),
    "freeze": ("SECONDS  repeat the last state message", lambda e, a: e.inject_freeze(_f(a, 0))),
    "silence": ("SECONDS  publish no state", lambda e, a: e.inject_silence(_f(a, 0))),
    "slow": ("SECONDS [HZ=5]  publish the state at only HZ",
             lambda e, a: e.inject_slow(_f(a, 0), _f(a, 1, 5.0))),
    "ignore": ("SECONDS  drop every command (the arm stops following)",
               lambda e, a: e.inject_ignore(_f(a, 0))),
    "refuse": ("SECONDS  the halt service answers success: false",
               lambda e, a: e.inject_refuse_halt(_f(a, 0))),
    "hang": ("SECONDS  the halt service does not answer",
             lambda e, a: e.inject_hang_halt(_f(a, 0))),
}  # fmt: skip
BY_DEVICE: dict[str, dict[str, Fault]] = {
    "touchboard": TOUCHBOARD,
    "ati-rdt": ATI_RDT,
    "ati-can": ATI_CAN,
    "netft-can": NETFT_CAN,
    "rosbridge": ROSBRIDGE,
}


def faults_for(emulator: Emulator) -> dict[str, Fault]:
    if isinstance(emulator, TouchBoardEmulator):
        return TOUCHBOARD
    if isinstance(emulator, AtiRdtEmulator):
        return ATI_RDT
    if isinstance(emulator, NetFtCanEmulator):
        return NETFT_CAN
    if isinstance(emulator, RosbridgeEmulator):
        return ROSBRIDGE
    return ATI_CAN


def usage(emulator: Emulator) -> str:
    return "\n".join(f"  {name} {text}" for name, (text, _) in faults_for(emulator).items())


def parse_timed(item: str) -> tuple[float, str, str]:
    """A scheduled fault, ``"SECONDS DEVICE COMMAND [ARGS]"`` (``emulate session
    --fault``, ``dry-run --fault``) → (seconds, device, command with its arguments);
    ``ValueError`` on anything else."""
    words = item.split(maxsplit=2)
    try:
        t = float(words[0])
    except (ValueError, IndexError):
        raise ValueError(f"{item!r}: expected 'SECONDS DEVICE COMMAND'") from None
    if len(words) < 3 or not t >= 0:
        raise ValueError(f"{item!r}: expected 'SECONDS DEVICE COMMAND'")
    return t, words[1], words[2]


def apply_fault(emulator: Emulator, command: str) -> str:
    """Inject the fault ``command`` describes; returns it normalised for the log."""
    words = command.split()
    if not words:
        raise ValueError("empty fault command")
    table = faults_for(emulator)
    name, args = words[0].lower(), words[1:]
    if name not in table:
        raise ValueError(f"unknown fault {name!r}; one of: {', '.join(table)}")
    text, inject = table[name]
    try:
        inject(emulator, args)
    except ValueError as exc:
        raise ValueError(f"{name}: {exc} (usage: {name} {text.split('  ')[0]})") from None
    return " ".join(words)
