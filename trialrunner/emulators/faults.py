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
from trialrunner.inputs.fault_spec import USAGE

Emulator = (
    TouchBoardEmulator | AtiRdtEmulator | AtiCanEmulator | NetFtCanEmulator | RosbridgeEmulator
)
Inject = Callable[[Any, list[str]], None]
Fault = tuple[str, Inject]


def _table(device: str, injects: dict[str, Inject]) -> dict[str, Fault]:
    """The device's commands: their words and usage from the one language, each with
    the emulator method it calls (a word without a method, or the reverse, is a bug)."""
    words = USAGE[device]
    if set(words) != set(injects):
        raise AssertionError(f"{device}: usage {sorted(words)} ≠ injections {sorted(injects)}")
    return {name: (words[name], injects[name]) for name in words}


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


TOUCHBOARD: dict[str, Fault] = _table(
    "touchboard",
    {
        "garbage": lambda e, a: e.inject_garbage(_i(a, 0, 24)),
        "text": lambda e, a: e.inject_text(" ".join(a) or "error setting up MPR121"),
        "overlong": lambda e, a: e.inject_overlong(_i(a, 0, 400)),
        "drop": lambda e, a: e.drop_lines(_i(a, 0)),
        "spike": lambda e, a: e.spike(_i(a, 0), _i(a, 1, 1)),
        "freeze": lambda e, a: e.freeze(_f(a, 0)),
        "pause": lambda e, a: e.pause(_f(a, 0)),
        "disconnect": lambda e, a: e.disconnect(_f(a, 0)),
    },
)
ATI_RDT: dict[str, Fault] = _table(
    "ati-rdt",
    {
        "disconnect": lambda e, a: e.disconnect(_f(a, 0)),
        "gap": lambda e, a: e.sequence_gap(_i(a, 0)),
        "status": lambda e, a: e.status_error(_i(a, 0, 0x80000000), _i(a, 1, 1)),
        "freeze": lambda e, a: e.freeze(_f(a, 0)),
        "spike": lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1)),
        "garbage": lambda e, a: e.garbage(_i(a, 0, 1)),
        "duplicate": lambda e, a: e.duplicate(_i(a, 0, 1)),
    },
)
ATI_CAN: dict[str, Fault] = _table(
    "ati-can",
    {
        "disconnect": lambda e, a: e.disconnect(_f(a, 0)),
        "status": lambda e, a: e.status_error(_i(a, 0, 0x8040), _i(a, 1, 1)),
        "freeze": lambda e, a: e.freeze(_f(a, 0)),
        "spike": lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1)),
        "garbage": lambda e, a: e.garbage(_i(a, 0, 1)),
        "half": lambda e, a: e.half_answers(_i(a, 0, 1)),
    },
)


NETFT_CAN: dict[str, Fault] = _table(
    "netft-can",
    {
        "disconnect": lambda e, a: e.disconnect(_f(a, 0)),
        "freeze": lambda e, a: e.freeze(_f(a, 0)),
        "spike": lambda e, a: e.spike(_fz(_f(a, 0)), _i(a, 1, 1)),
        "garbage": lambda e, a: e.garbage(_i(a, 0, 1)),
        "missing": lambda e, a: e.missing_axis(_i(a, 0, 1)),
    },
)
ROSBRIDGE: dict[str, Fault] = _table(
    "rosbridge",
    {
        "drop": lambda e, a: e.inject_drop(_f(a, 0, 0.0)),
        "freeze": lambda e, a: e.inject_freeze(_f(a, 0)),
        "silence": lambda e, a: e.inject_silence(_f(a, 0)),
        "slow": lambda e, a: e.inject_slow(_f(a, 0), _f(a, 1, 5.0)),
        "ignore": lambda e, a: e.inject_ignore(_f(a, 0)),
        "refuse": lambda e, a: e.inject_refuse_halt(_f(a, 0)),
        "hang": lambda e, a: e.inject_hang_halt(_f(a, 0)),
    },
)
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
