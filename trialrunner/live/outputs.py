"""What ``--foxglove`` and ``--lsl`` ask for, and opening it as record taps.

``LiveOptions`` is parsed from the command line; ``LiveOutputs.open`` starts the
Foxglove server and the LSL outlets, each behind its own ``QueuedTap``, and
``taps`` is what the session assembly takes. Nothing here touches the robot: the
outputs only see messages after they are recorded.
"""

from __future__ import annotations

import argparse
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from trialrunner.clock import Clock, SimClock
from trialrunner.live.errors import LiveError
from trialrunner.live.foxglove_server import DEFAULT_PORT, LIVE_VIEW_RATE_CAPS, FoxgloveServer
from trialrunner.live.lsl_outlets import TOPICS_USED, LslOutlets, StreamRates
from trialrunner.live.tap_queue import QueuedTap, TapStats

log = logging.getLogger(__name__)

DEFAULT_HOST = "127.0.0.1"  # a second screen on this machine; 0.0.0.0 to serve the lab
RECORDER_WAIT_S = 10.0


@dataclass(frozen=True, slots=True)
class LiveOptions:
    foxglove: tuple[str, int] | None = None  # (host, port); port 0: any free port
    lsl: bool = False

    @property
    def enabled(self) -> bool:
        return self.foxglove is not None or self.lsl


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` → (host, port); an argparse ``type`` (a bad value exits 2)."""
    host, sep, port_text = text.rpartition(":")
    if not sep:
        host = DEFAULT_HOST
    host = host.strip("[]")  # [::1]:8765
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or (sep and not host):
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected [HOST:]PORT, e.g. 8765 or 127.0.0.1:8765 (port 0–65535)"
        )
    return host, port


def add_arguments(parser: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """``--foxglove`` and ``--lsl``, the same on every command that runs a session."""
    parser.add_argument(
        "--foxglove",
        type=parse_address,
        metavar="[HOST:]PORT",
        help=f"serve the session live to Foxglove on ws://HOST:PORT (host {DEFAULT_HOST} "
        f"unless given; Foxglove's default port is {DEFAULT_PORT}; 0 picks a free port); "
        "needs the 'live' extra",
    )
    parser.add_argument(
        "--lsl",
        action="store_true",
        help="publish markers (trialrunner.events) and the capacitive and F/T streams as "
        "Lab Streaming Layer outlets, for LabRecorder; needs the 'lsl' extra",
    )


def options_from(args: argparse.Namespace) -> LiveOptions:
    return LiveOptions(foxglove=args.foxglove, lsl=args.lsl)


class _Sensor(Protocol):
    @property
    def nominal_rate_hz(self) -> float: ...


class OpenRig(Protocol):
    """What the live outputs need of an assembled session (``runtime.Runtime``)."""

    @property
    def clock(self) -> Clock: ...
    @property
    def capacitive(self) -> _Sensor: ...
    @property
    def force_torque(self) -> _Sensor: ...


def open_live(
    options: LiveOptions | None,
    rig: OpenRig,
    source: str,
    pace: float | None = None,
    announce: Callable[[str], None] | None = None,
) -> LiveOutputs:
    """The live outputs ``options`` asks for on an opened rig (none for None); call it
    just before the session starts.

    ``pace`` (a simulated clock's) scales the nominal rates and the LSL timestamps to
    real time. ``announce`` gets where to connect, then, with LSL, whether a recorder
    connected within ``RECORDER_WAIT_S``; a paced simulated clock is re-paced after
    that wait so the session does not rush to catch up on it."""
    if options is None or not options.enabled:
        return LiveOutputs()
    scale = pace or 1.0
    rates = StreamRates(
        capacitance_hz=rig.capacitive.nominal_rate_hz * scale,
        ft_hz=rig.force_torque.nominal_rate_hz * scale,
    )
    outputs = LiveOutputs.open(
        options, to_ns=rig.clock.to_ns, source=f"trialrunner.{source}", rates=rates
    )
    try:
        _start(outputs, rig.clock, pace, announce or (lambda line: log.info("%s", line)))
    except BaseException:  # Ctrl-C during the wait: nothing stays open
        outputs.close()
        raise
    return outputs


def _start(
    outputs: LiveOutputs, clock: Clock, pace: float | None, say: Callable[[str], None]
) -> None:
    for line in outputs.describe():
        say(line)
    if outputs.lsl is not None:
        say(f"LSL: waiting up to {RECORDER_WAIT_S:g} s for a recorder on every outlet …")
        missing = outputs.lsl.wait_for_consumers(RECORDER_WAIT_S)
        if not missing:
            say("LSL: a recorder is connected to every outlet")
        elif len(missing) == len(outputs.lsl.outlets()):
            say("LSL: no recorder yet; going on")
        else:
            say(
                f"LSL: no recorder on {', '.join(missing)} yet; going on (its samples until "
                "one connects are not recorded by LSL; the MCAP files have them)"
            )
    if isinstance(clock, SimClock):
        clock.repace()
    if outputs.lsl is not None:
        outputs.lsl.anchor(clock.now(), pace)


@dataclass
class LiveOutputs:
    """The open live outputs; ``taps`` go to the session, ``close()`` after it."""

    taps: list[QueuedTap] = field(default_factory=list)
    foxglove: FoxgloveServer | None = None
    lsl: LslOutlets | None = None

    @classmethod
    def open(
        cls,
        options: LiveOptions,
        *,
        to_ns: Callable[[float], int],
        source: str,
        rates: StreamRates,
    ) -> LiveOutputs:
        """Start what ``options`` asks for. Raises ``LiveError`` (missing extra, port
        taken) having closed whatever it had already started."""
        out = cls()
        try:
            if options.foxglove is not None:
                host, port = options.foxglove
                out.foxglove = FoxgloveServer(host, port, to_ns)
                out.taps.append(QueuedTap("foxglove", out.foxglove, rate_caps=LIVE_VIEW_RATE_CAPS))
            if options.lsl:
                out.lsl = LslOutlets(source, rates, to_ns)
                out.taps.append(QueuedTap("lsl", out.lsl, topics=TOPICS_USED))
        except BaseException:
            out.close()
            raise
        return out

    def wait_for_recorder(self, timeout: float = RECORDER_WAIT_S) -> bool:
        """Before the first trial: give an LSL recorder (LabRecorder) up to ``timeout``
        s to connect to every outlet, so the file starts with the first trial's first
        sample. True when one is connected to each (or LSL is off)."""
        if self.lsl is None:
            return True
        return self.lsl.wait_for_consumer(timeout)

    def stats(self) -> dict[str, TapStats]:
        return {tap.name: tap.stats for tap in self.taps}

    def describe(self) -> list[str]:
        """One line per output, for the operator (stderr)."""
        lines = []
        if self.foxglove is not None:
            lines.append(
                f"live view: {self.foxglove.url} (Foxglove: Open connection → Foxglove "
                "WebSocket; layout docs/foxglove-layout.json)"
            )
        if self.lsl is not None:
            lines.append(
                "LSL outlets: trialrunner.events (Markers), trialrunner.capacitance, trialrunner.ft"
            )
        return lines

    def close(self) -> None:
        """Send what is queued, then stop every output (idempotent)."""
        errors: list[Any] = []
        tapped = [tap.output for tap in self.taps]
        untapped = [o for o in (self.foxglove, self.lsl) if o is not None and o not in tapped]
        for closer in [tap.close for tap in self.taps] + [o.close for o in untapped]:
            try:
                closer()  # a tap closes its output after sending what is queued
            except Exception as exc:  # closing one output never keeps another open
                errors.append(exc)
        self.taps = []
        self.foxglove = self.lsl = None
        for error in errors:
            log.warning("closing a live output: %s", error)

    def __enter__(self) -> LiveOutputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "LiveError",
    "LiveOptions",
    "LiveOutputs",
    "StreamRates",
    "add_arguments",
    "open_live",
]
