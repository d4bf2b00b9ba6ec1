"""Faults on the simulated rig: the spec language, what each fault does, its window.

A fault is written as ``emulate session --fault`` writes one: ``"SECONDS DEVICE
COMMAND [ARGS]"`` (parsed by ``inputs.fault_spec.parse_timed``), e.g. ``"8 touchboard
disconnect 1"``: at 8 s of session time, unplug the Touch Board for 1 s. The devices
are the emulators' names for the rig's roles (``touchboard``: the capacitive sensor,
``ati-rdt``: the force/torque sensor, ``rosbridge``: the robot) plus ``session``
(the process, the operator and the disk). The commands the emulators know keep their
words and arguments; a few exist only here (``rosbridge fault``, ``rosbridge block``,
``session ...``), because only the simulated rig can do them on the simulated clock.

Every fault is injected where the real one happens: in the simulated device's data
(a frozen, silent or corrupted stream; garbage goes through the real wire decoders
in ``drivers/*_wire.py``), in the robot adapter's calls (a rejected command, a lost
link, a halt that raises or hangs), in the recorder or the journal (a failing
recorder, a full disk), or at the process (SIGKILL, SIGINT). The session, engine,
safety monitor and recorder are the ones a live session runs; ``modes/faults.py`` adds
what the wall clock has and the simulated clock lacks (the watchdog thread's checks,
a halter whose timeout runs on the session clock).

``FaultKind.window_s`` is the detector's documented window for the rig and protocol
(``docs/safety.md``): how long after the fault's onset the arm must be halted.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from trialrunner.inputs.fault_spec import USAGE, parse_timed

DEVICES = ("touchboard", "ati-rdt", "rosbridge", "session")
ROLE = {"touchboard": "capacitive", "ati-rdt": "force_torque", "rosbridge": "robot"}
TICK_S = 0.01  # the engine's tick (log rate 100 Hz): a check on the loop takes up to one
WATCHDOG_S = 0.005  # the watchdog thread's period (``safety/watchdog.py``)
# On the simulated clock its checks run every 10 ms, 5 ms after each engine tick (the
# tick checks the sensors itself): the same 5 ms spacing of checks for the sensors,
# 10 ms for the robot's state, the loop's liveness and a hanging halt.
SIM_WATCHDOG_S = 0.01


@dataclass(frozen=True, slots=True)
class Limits:
    """What the windows depend on: the rig's watchdogs and rates, the protocol's safety."""

    ft_rate_hz: float = 100.0
    cap_rate_hz: float = 100.0
    frozen_ft_samples: int = 25
    frozen_capacitance_frames: int = 180
    stale_ft_s: float = 0.1
    stale_capacitance_s: float = 0.25
    stale_robot_state_s: float = 0.5
    control_overrun_s: float = 0.25
    halt_timeout_s: float = 0.2
    force_limit_n: float = 10.0
    device_recovery_s: float = 2.0


Window = Callable[[Limits], float | None]  # None: the fault need not halt (see ``why``)


@dataclass(frozen=True, slots=True)
class FaultKind:
    """One command of one device: its usage, the detector that must catch it and when."""

    device: str
    command: str
    usage: str
    args: tuple[type, ...]  # argument types, in order (optional ones have defaults)
    defaults: tuple[object, ...]  # for the trailing optional arguments
    hazard: str  # the hazard table's row
    reasons: frozenset[str]  # stop reasons that count as the detector catching it
    window: Window
    duration_arg: int | None = None  # the argument that is the fault's duration, s
    count_arg: int | None = None  # …or its length in samples of the device
    sim_only: bool = False
    # A kind with no window need not halt; when it does, its halt is a stop with one of
    # its reasons no later than ``horizon`` after its effect ended (its last sample):
    # a stop after that is not its doing (None: any later stop with one of its reasons)
    horizon: Window | None = None

    @property
    def name(self) -> str:
        return f"{self.device} {self.command}"


def _usage(device: str, command: str, own: str) -> str:
    """The emulator's usage text where the emulator has the command: one language."""
    emulator = {"ati-rdt": "ati-rdt", "touchboard": "touchboard", "rosbridge": "rosbridge"}
    table = USAGE.get(emulator.get(device, ""), {})
    if command not in table:
        return own
    theirs = table[command]
    # the simulated one may take more (garbage over several frames): then its own words
    return own if len(own.split()) > len(theirs.split("  ")[0].split()) else theirs


def _k(
    device: str, command: str, own_usage: str, args: tuple[type, ...], defaults: tuple[object, ...],
    hazard: str, reasons: Iterable[str], window: Window, *, duration: int | None = None,
    count: int | None = None, sim_only: bool = False, horizon: Window | None = None,
) -> FaultKind:  # fmt: skip
    return FaultKind(
        device, command, _usage(device, command, own_usage), args, defaults, hazard,
        frozenset(reasons), window, duration, count, sim_only, horizon,
    )  # fmt: skip


def _ft_frozen(lim: Limits) -> float:
    return (lim.frozen_ft_samples + 1) / lim.ft_rate_hz


def _cap_frozen(lim: Limits) -> float:
    return (lim.frozen_capacitance_frames + 1) / lim.cap_rate_hz


def _ft_stale(lim: Limits) -> float:
    return lim.stale_ft_s + 1.0 / lim.ft_rate_hz + TICK_S


def _cap_stale(lim: Limits) -> float:
    return lim.stale_capacitance_s + 1.0 / lim.cap_rate_hz + TICK_S


def _ft_sample(lim: Limits) -> float:
    return 1.0 / lim.ft_rate_hz


def _cap_frame(lim: Limits) -> float:
    return 1.0 / lim.cap_rate_hz


def _tick(lim: Limits) -> float:
    return TICK_S


def _state(lim: Limits) -> float:
    return lim.stale_robot_state_s + SIM_WATCHDOG_S + TICK_S


def _overrun(lim: Limits) -> float:
    return lim.control_overrun_s + SIM_WATCHDOG_S + TICK_S


def _none(lim: Limits) -> float | None:
    return None


def _retries(lim: Limits) -> float:
    return TICK_S  # the retries follow at once (5 ms pauses of real time)


def _hang(lim: Limits) -> float:
    return lim.halt_timeout_s + SIM_WATCHDOG_S + TICK_S


_F, _I = float, int
KINDS: dict[str, FaultKind] = {
    k.name: k
    for k in (
        _k("ati-rdt", "freeze", "SECONDS", (_F,), (), "F/T stream frozen", {"frozen_ft"},
           _ft_frozen, duration=0),
        _k("ati-rdt", "disconnect", "SECONDS", (_F,), (), "F/T data stops", {"stale_ft"},
           _ft_stale, duration=0),
        _k("ati-rdt", "status", "[WORD] [RECORDS]", (_I, _I), (0x80000000, 1),
           "F/T sensor's own fault (status word)", {"ft_fault"}, _ft_sample, count=1),
        _k("ati-rdt", "spike", "FZ_N [RECORDS]", (_F, _I), (1,), "contact force over the limit",
           {"force_limit"}, _ft_sample, count=1),
        _k("ati-rdt", "garbage", "[PACKETS]", (_I,), (1,),
           "garbage bytes (through the RDT decoder)", {"force_limit", "ft_fault", "stale_ft"},
           _none, count=0, horizon=_ft_stale),
        _k("touchboard", "freeze", "SECONDS", (_F,), (), "capacitance stream frozen",
           {"frozen_capacitance"}, _cap_frozen, duration=0),
        _k("touchboard", "pause", "SECONDS", (_F,), (), "capacitance data stops (port open)",
           {"stale_capacitance"}, _cap_stale, duration=0),
        _k("touchboard", "disconnect", "SECONDS", (_F,), (),
           "capacitive sensor unplugged, then back", {"capacitance_fault"}, _cap_frame,
           duration=0),
        _k("touchboard", "garbage", "[BYTES] [FRAMES]", (_I, _I), (24, 1),
           "garbage bytes (through the DataStream parser)", {"stale_capacitance"}, _none,
           count=1, horizon=_cap_stale),
        _k("touchboard", "spike", "COUNTS [FRAMES]", (_I, _I), (1,),
           "capacitance spike (a false contact)", set(), _none, count=1),
        _k("rosbridge", "drop", "SECONDS", (_F,), (0.0,), "robot link drop",
           {"robot_connection"}, _tick, duration=0),
        _k("rosbridge", "silence", "SECONDS", (_F,), (), "robot state topic silent, link up",
           {"robot_connection"}, _state, duration=0),
        _k("rosbridge", "freeze", "SECONDS", (_F,), (), "robot state frozen (repeated)",
           {"following_error", "robot_connection"}, _none, duration=0),
        _k("rosbridge", "ignore", "SECONDS", (_F,), (), "robot stall (stops following)",
           {"following_error"}, _none, duration=0),
        _k("rosbridge", "fault", "SECONDS", (_F,), (), "robot reports a fault",
           {"robot_fault"}, _tick, duration=0, sim_only=True),
        _k("rosbridge", "block", "SECONDS  move_to does not return", (_F,), (),
           "control loop blocked", {"control_overrun"}, _overrun, duration=0, sim_only=True),
        _k("rosbridge", "refuse", "SECONDS", (_F,), (), "halt raises", {"halt_failed"},
           _retries, duration=0),
        _k("rosbridge", "hang", "SECONDS", (_F,), (), "halt hangs", {"halt_failed"},
           _hang, duration=0),
        _k("session", "recorder", "SECONDS  every recorder write fails", (_F,), (),
           "recording cannot be written", {"recorder_error"}, _tick, duration=0, sim_only=True),
        _k("session", "disk-full", "SECONDS  recorder and journal: no space left", (_F,), (),
           "disk full", {"recorder_error"}, _tick, duration=0, sim_only=True),
        _k("session", "kill", "  SIGKILL this process (then: trialrunner resume)", (), (),
           "the process dies mid-attempt", set(), _none, sim_only=True),
        _k("session", "interrupt", "  SIGINT this process (Ctrl-C)", (), (),
           "operator Ctrl-C", set(), _none, sim_only=True),
        _k("session", "halt", "  the operator's halt key", (), (), "operator halt",
           {"operator"}, _tick, sim_only=True),
    )
}  # fmt: skip
# the two halt faults are timed from the halt that failed, not from their onset: a halt
# asked while the fault is on must end in halt_failed within the window (``check``)
HALT_FAULTS = frozenset({"rosbridge refuse", "rosbridge hang"})


@dataclass(frozen=True, slots=True)
class Fault:
    """One scheduled fault: ``kind`` at ``at_s`` (session time) with its arguments."""

    at_s: float
    kind: FaultKind
    args: tuple[float | int, ...]
    text: str  # as written (normalised), for the manifest and the reproduce line

    @property
    def device(self) -> str:
        return self.kind.device

    @property
    def command(self) -> str:
        return self.kind.command

    def arg(self, i: int) -> float | int:
        return self.args[i]

    def duration_s(self, rate_hz: float = 100.0) -> float:
        """How long the fault's effect lasts (samples at ``rate_hz`` for counted ones)."""
        k = self.kind
        if k.duration_arg is not None:
            return float(self.args[k.duration_arg])
        if k.count_arg is not None:
            return float(self.args[k.count_arg]) / rate_hz
        return 0.0


def _parse_args(kind: FaultKind, words: list[str]) -> tuple[float | int, ...]:
    required = len(kind.args) - len(kind.defaults)
    if not required <= len(words) <= len(kind.args):
        raise ValueError(f"expected {kind.command} {kind.usage.split('  ')[0]}".rstrip())
    out: list[float | int] = []
    for i, typ in enumerate(kind.args):
        if i < len(words):
            try:
                value: float | int = int(words[i], 0) if typ is int else float(words[i])
            except ValueError:
                raise ValueError(f"argument {i + 1} {words[i]!r} is not a number") from None
        else:
            value = kind.defaults[i - required]  # type: ignore[assignment]
        if value < 0 or value != value:
            raise ValueError(f"argument {i + 1} must not be negative")
        out.append(value)
    return tuple(out)


def parse_fault(item: str) -> Fault:
    """``"SECONDS DEVICE COMMAND [ARGS]"`` → a ``Fault``; ``ValueError`` says what is wrong."""
    t, device, command = parse_timed(item)
    words = command.split()
    name = f"{device} {words[0].lower()}"
    if device not in DEVICES:
        raise ValueError(f"unknown device {device!r}; one of: {', '.join(DEVICES)}")
    kind = KINDS.get(name)
    if kind is None:
        known = ", ".join(k.command for k in KINDS.values() if k.device == device)
        raise ValueError(f"{device} has no simulated fault {words[0]!r}; one of: {known}")
    args = _parse_args(kind, words[1:])
    shown = [str(a) if isinstance(a, int) else f"{a:g}" for a in args]
    text = " ".join([f"{t:g}", device, kind.command, *shown])
    return Fault(t, kind, args, text)


def parse_faults(items: Iterable[str]) -> tuple[Fault, ...]:
    return tuple(sorted((parse_fault(i) for i in items), key=lambda f: f.at_s))


def fault_help() -> str:
    """Every simulated fault, for ``dry-run --help``."""
    lines = ['\nsimulated faults for --fault "SECONDS DEVICE COMMAND [ARGS]":']
    for k in KINDS.values():
        usage = k.usage.split("  ")[0]
        lines.append(f"  {k.name} {usage}".rstrip() + f"   ({k.hazard})")
    return "\n".join(lines) + "\n"


@dataclass
class FaultPlan:
    """The faults of one session, by device; what the simulated devices read."""

    faults: tuple[Fault, ...] = ()
    by_device: dict[str, list[Fault]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for f in self.faults:
            self.by_device.setdefault(f.device, []).append(f)

    def of(self, device: str) -> list[Fault]:
        return list(self.by_device.get(device, []))

    @property
    def texts(self) -> list[str]:
        return [f.text for f in self.faults]
