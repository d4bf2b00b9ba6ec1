"""Lab Streaming Layer outlets, so LabRecorder puts the trials beside the lab's devices.

Three outlets (``pylsl``, the ``lsl`` extra):

- ``trialrunner.events`` (type ``Markers``, irregular rate, one string channel): one
  JSON object per marker, keys sorted, ``"event"`` naming it:
  ``trial_start`` / ``trial_end`` (index, attempt, kind, method, start_height_cm,
  condition; at the end also outcome, stop_reason, answered_by), ``stop`` (reason,
  detail: every safety stop), ``note`` (text, marked during a trial), ``measure``
  (``measure``: the ``/measures`` message as recorded), and ``log`` for every other ``/events``
  entry (name, level, message: contacts, baselines). Each carries ``t``, the
  session time in seconds, which is the recording's time base.
- ``trialrunner.capacitance`` (type ``Capacitance``): raw_counts, baseline_counts,
  delta_c (counts) and distance (m) of every ``/capacitance`` frame; NaN until the
  baseline is taken.
- ``trialrunner.ft`` (type ``ForceTorque``): the tared wrench of every ``/ft``
  sample, fx fy fz (N) and tx ty tz (N·m), what the safety monitor sees.

Timestamps are on the LSL clock: session time mapped onto ``local_clock()`` once,
when the session starts (``anchor``), so each sample keeps the time the session
clock gave it when it arrived, not the time this output's thread got to it. Live,
the session clock is monotonic time like LSL's, so the mapping does not drift; in a
paced dry run, session time runs ``pace`` times faster and is scaled back. The
mapping is recorded: every recording opened while the outlets are up starts with a
``/lsl_clock`` message (``opening_records``), so an XDF file and the MCAP files can
be put on one time line (``examples/align_xdf.py``).

Nothing is lost at either end. Before the first trial the session waits (bounded)
until a recorder is connected to *every* outlet, not only the markers: a sample
pushed before an inlet is connected never reaches it. At the end the outlets stay
open until the consumers have had time to take the last samples (``LINGER_S``
after the last push, only while a consumer is connected): liblsl sends from the
outlet's own buffer, and an outlet destroyed right after its last ``push_sample``
takes what it had not sent with it (with LabRecorder's ``recover=True`` the inlet
also reconnects and waits for more, so it never learns of the end).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from trialrunner.live import liblsl_log
from trialrunner.live.errors import LiveError, require
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.topics import CAPACITANCE, EVENTS, FT, LSL_CLOCK, TRIAL, event_kind

log = logging.getLogger(__name__)

FLAG = "--lsl"
MARKERS_NAME = "trialrunner.events"
CAPACITANCE_NAME = "trialrunner.capacitance"
FT_NAME = "trialrunner.ft"
MEASURES = "/measures"  # the measures topic (its contract is the protocol's)
STOP_PREFIX = "safety."
LINGER_S = 1.0  # after the last push, while a consumer is connected (liblsl sends within ms)

_CAP_CHANNELS = (
    ("raw_counts", "counts"),
    ("baseline_counts", "counts"),
    ("delta_c", "counts"),
    ("distance_m", "m"),
)
_FT_CHANNELS = (
    ("fx", "N"),
    ("fy", "N"),
    ("fz", "N"),
    ("tx", "N*m"),
    ("ty", "N*m"),
    ("tz", "N*m"),
)
_TRIAL_FIELDS = ("kind", "method", "start_height_cm", "condition")
TOPICS_USED = frozenset({CAPACITANCE, FT, TRIAL, EVENTS, MEASURES})  # what handle() reads


def loopback_config(discovery_port: int, session_id: str) -> str:
    """``lsl_api.cfg`` text that keeps LSL on this machine: discovery by multicast at
    machine scope (TTL 0, never leaves the host) on the loopback interface, on
    ``discovery_port`` instead of 16571, data ports chosen by the OS, and a session
    ID of its own (so a lab's streams are not seen). For tests, benches and demos on
    one computer: ``pylsl.set_config_content`` before any other LSL call, or a file
    named by ``LSLAPICFG``. liblsl still binds its data ports on every interface;
    nothing off the machine learns of them."""
    return f"""[ports]
MulticastPort = {discovery_port}
PortRange = 0
AllowRandomPorts = 1
IPv6 = disable
[multicast]
ResolveScope = machine
MachineAddresses = {{239.255.172.215}}
Interfaces = {{127.0.0.1}}
[lab]
SessionID = {session_id}
[log]
level = -2
"""


@dataclass(frozen=True, slots=True)
class StreamRates:
    """Nominal rates (Hz) of the sensors as their samples arrive in real time."""

    capacitance_hz: float
    ft_hz: float


class LslOutlets:
    """A ``LiveOutput``: the marker, capacitance and F/T outlets.

    ``source`` makes the outlets' source IDs (``<source>.events`` …), so a recorder
    that loses them finds them again; use the study and participant pseudonym."""

    def __init__(
        self,
        source: str,
        rates: StreamRates,
        to_ns: Callable[[float], int] | None = None,
        *,
        linger_s: float = LINGER_S,
    ) -> None:
        pylsl = require("pylsl", "lsl", FLAG)
        liblsl_log.apply(pylsl)  # before liblsl's first use: its lines off the screen
        self._pylsl = pylsl
        self._to_ns = to_ns or (lambda t: round(t * 1e9))
        self._linger_s = linger_s
        self._anchor: tuple[float, float, float] | None = None
        self._last_push = time.monotonic()
        try:
            self.markers = self._outlet(MARKERS_NAME, "Markers", source, (("marker", ""),), 0.0)
            self.capacitance = self._outlet(
                CAPACITANCE_NAME, "Capacitance", source, _CAP_CHANNELS, rates.capacitance_hz
            )
            self.ft = self._outlet(FT_NAME, "ForceTorque", source, _FT_CHANNELS, rates.ft_hz)
        except (RuntimeError, ValueError) as exc:
            raise LiveError(f"{FLAG}: cannot open the LSL outlets: {exc}") from None

    def _outlet(
        self,
        name: str,
        kind: str,
        source: str,
        channels: tuple[tuple[str, str], ...],
        rate_hz: float,
    ) -> Any:
        pylsl = self._pylsl
        markers = kind == "Markers"
        info = pylsl.StreamInfo(
            name,
            kind,
            len(channels),
            pylsl.IRREGULAR_RATE if markers else rate_hz,
            pylsl.cf_string if markers else pylsl.cf_double64,
            f"{source}.{name.rsplit('.', 1)[-1]}",
        )
        if not markers:
            info.set_channel_labels([label for label, _ in channels])
            info.set_channel_units([unit for _, unit in channels])
        info.desc().append_child_value("manufacturer", "trialrunner")
        return pylsl.StreamOutlet(info)

    def outlets(self) -> dict[str, Any]:
        return {MARKERS_NAME: self.markers, CAPACITANCE_NAME: self.capacitance,
                FT_NAME: self.ft}  # fmt: skip

    def wait_for_consumer(self, timeout: float) -> bool:
        """Whether a recorder is connected to every outlet within ``timeout`` s in all
        (markers first: a recorder subscribes to its streams one after another)."""
        return not self.wait_for_consumers(timeout)

    def wait_for_consumers(self, timeout: float) -> list[str]:
        """Wait up to ``timeout`` s in all for a consumer on each outlet; the names of
        those still without one."""
        deadline = time.monotonic() + timeout
        missing = []
        for name, outlet in self.outlets().items():
            left = max(0.0, deadline - time.monotonic())
            if outlet is None or not outlet.wait_for_consumers(left):
                missing.append(name)
        return missing

    def opening_records(self) -> list[tuple[str, dict[str, Any]]]:
        """What a recording opened now starts with: the LSL clock mapping (once anchored)."""
        if self._anchor is None:
            return []
        t0, lsl0, pace = self._anchor
        return [(LSL_CLOCK, {"session_t_s": t0, "lsl_t_s": lsl0, "pace": pace,
                             "log_time_ns": self._to_ns(t0)})]  # fmt: skip

    # ---- LiveOutput ----------------------------------------------------------------
    def handle(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self._last_push = time.monotonic()
        if topic == CAPACITANCE:
            self.capacitance.push_sample(_values(message, _CAP_CHANNELS), self._lsl_time(t))
        elif topic == FT:
            self.ft.push_sample(_values(message, _FT_CHANNELS), self._lsl_time(t))
        else:
            marker = marker_for(topic, t, message)
            if marker is not None:
                self.markers.push_sample([encode_message(marker).decode()], self._lsl_time(t))

    def anchor(self, t: float, pace: float | None = None) -> None:
        """Session time ``t`` is now on the LSL clock; ``pace`` (a simulated clock's) is
        how much faster session time runs. Until anchored, a sample is stamped with the
        LSL time it is sent at."""
        self._anchor = (t, float(self._pylsl.local_clock()), pace or 1.0)  # one assignment

    def _lsl_time(self, t: float) -> float:
        if self._anchor is None:
            now: float = self._pylsl.local_clock()
            return now
        t0, lsl0, scale = self._anchor
        return lsl0 + (t - t0) / scale

    def close(self) -> None:
        """Let connected consumers take the last samples, then destroy the outlets
        (pylsl destroys an outlet when it is collected: drop ours; idempotent)."""
        outlets = [o for o in self.outlets().values() if o is not None]
        if any(o.have_consumers() for o in outlets):
            left = self._last_push + self._linger_s - time.monotonic()
            if left > 0:
                time.sleep(left)
        self.markers = self.capacitance = self.ft = None


def _values(message: Mapping[str, Any], channels: tuple[tuple[str, str], ...]) -> list[float]:
    out = []
    for key, _ in channels:
        value = message.get(key)
        out.append(math.nan if value is None else float(value))
    return out


def marker_for(topic: str, t: float, message: Mapping[str, Any]) -> dict[str, Any] | None:
    """The marker a recorded message makes, or None (a message no marker is for)."""
    if topic == TRIAL:
        spec = message.get("spec") or {}
        marker: dict[str, Any] = {
            "event": f"trial_{message.get('marker')}",
            "t": t,
            "index": message.get("index"),
            "attempt": message.get("attempt"),
            **{key: spec.get(key) for key in _TRIAL_FIELDS},
        }
        if message.get("marker") == "end":
            for key in ("outcome", "stop_reason", "answered_by"):
                marker[key] = message.get(key)
        return marker
    if topic == EVENTS:
        name = event_kind(message)  # the text is "kind: message"
        text = str(message.get("message", "")).partition(": ")[2]
        if name.startswith(STOP_PREFIX):
            return {"event": "stop", "t": t, "reason": name[len(STOP_PREFIX) :], "detail": text}
        if name == "note":
            return {"event": "note", "t": t, "text": text}
        return {"event": "log", "t": t, "name": name, "level": message.get("level"),
                "message": text}  # fmt: skip
    if topic == MEASURES:
        return {"event": "measure", "t": t, "measure": dict(message)}
    return None
