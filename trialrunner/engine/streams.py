"""The engine's data path: every device sample lands here the moment it arrives.

Order matters and is fixed: a force sample goes to the safety monitor *first*
(which halts the robot if it is over the limit), then to the bookkeeping and the
recorder. A recorder or device failure trips the monitor. On real hardware these
callbacks run in the drivers' reader threads; in a dry run, on the simulated clock.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from trialrunner.devices.base import SubscriberError
from trialrunner.engine.control import Baseline
from trialrunner.engine.params import SensorModel
from trialrunner.recording.base import NullRecorder, Recorder, RecorderError
from trialrunner.recording.topics import log_message
from trialrunner.safety import SafetyMonitor
from trialrunner.types import CapacitanceFrame, ContactEvent, ForceSample, StopReason, Vec3

# Derived values are recorded to a fixed resolution far below what they are compared
# with (the raw samples keep the driver's own): the tared force to 1 mN and 0.01 mN·m,
# ΔC to 10⁻⁶ counts and the distance estimate to 1 µm. The live values (safety,
# control) are not rounded. A 17-digit float costs 3x the bytes and encoding time.
TARED_FORCE_DECIMALS = 3
TARED_TORQUE_DECIMALS = 5
ESTIMATE_DECIMALS = 6
# a driver's silence is the host's only while (or just as) the host is stalled: the
# silence's length is not known here, so no earlier gap is taken to explain it
DRIVER_SILENCE_WINDOW_S = 0.0
_QF, _QT, _QE = 10.0**TARED_FORCE_DECIMALS, 10.0**TARED_TORQUE_DECIMALS, 10.0**ESTIMATE_DECIMALS


def _estimate(value: float | None) -> float | None:
    """A derived value to ESTIMATE_DECIMALS (None and non-finite values as they are)."""
    if value is None or not math.isfinite(value):
        return value
    return round(value * _QE) / _QE


class _Mean:
    """Running mean of 3-vectors (the F/T tare)."""

    def __init__(self) -> None:
        self.n = 0
        self._f = [0.0, 0.0, 0.0]
        self._t = [0.0, 0.0, 0.0]

    def add(self, f: Vec3, t: Vec3) -> None:
        self.n += 1
        for i in range(3):
            self._f[i] += f[i]
            self._t[i] += t[i]

    def value(self) -> tuple[Vec3, Vec3]:
        n = max(self.n, 1)
        f, t = self._f, self._t
        return (f[0] / n, f[1] / n, f[2] / n), (t[0] / n, t[1] / n, t[2] / n)


@dataclass(slots=True)
class LiveView:
    """The latest values, for the operator's display (read from any thread)."""

    t: float = 0.0
    raw_counts: int | None = None
    delta_c: float | None = None
    distance_m: float | None = None
    force_n: float = 0.0
    in_contact: bool = False
    ft_samples: int = 0
    cap_frames: int = 0
    contacts: list[ContactEvent] = field(default_factory=list)


class Streams:
    def __init__(
        self, monitor: SafetyMonitor, model: SensorModel, to_ns: Callable[[float], int]
    ) -> None:
        self.monitor = monitor
        self.to_ns = to_ns
        self.model = model
        self.recorder: Recorder = NullRecorder()
        # where samples go between attempts: the session-level recording, when a
        # session runs (``Session`` sets it), else nowhere
        self.idle_recorder: Recorder = NullRecorder()
        self.live = LiveView()
        self.baseline: Baseline | None = None
        self._tare: _Mean | None = None
        self.peak_force_n = 0.0
        self._contact_start: float | None = None
        self._contact_peak = 0.0

    @property
    def recording(self) -> bool:
        """Whether anything records what is written now (else a message is not built)."""
        return type(self.recorder) is not NullRecorder

    # ---- per-attempt lifecycle -----------------------------------------------
    def begin(self, recorder: Recorder, model: SensorModel) -> None:
        self.recorder = recorder
        self.model = model
        self.baseline = None
        self._tare = None
        self.peak_force_n = 0.0
        self._contact_start = None
        self._contact_peak = 0.0
        self.live = LiveView()

    def close_contacts(self, t: float) -> list[ContactEvent]:
        """Close a contact still open at ``t``; the attempt's contact events."""
        if self._contact_start is not None:
            self._close_contact(t)
        return list(self.live.contacts)

    def detach(self) -> None:
        """The attempt is over: samples from now on go to the session-level recording."""
        self.recorder = self.idle_recorder

    def start_baseline(self, samples: int) -> None:
        self.baseline = Baseline(samples)
        self._tare = _Mean()

    def start_tare(self) -> None:
        """Tare where the arm stands still, clear of the person (each attempt's start)."""
        self._tare = _Mean()
        self.monitor.rebase_force()

    def tare_samples(self) -> int:
        return 0 if self._tare is None else self._tare.n

    def baseline_done(self) -> bool:
        return self.baseline is not None and self.baseline.value is not None

    def finish_tare(self) -> tuple[Vec3, Vec3]:
        assert self._tare is not None
        bias = self._tare.value()
        self._tare = None
        self.monitor.set_bias(*bias)
        return bias

    # ---- the callbacks -------------------------------------------------------------
    def on_ft(self, s: ForceSample) -> None:
        tared = self.monitor.on_ft(s)  # the force check comes before anything else
        mag = tared.magnitude_n
        live = self.live
        live.t = s.t
        live.force_n = mag
        live.ft_samples += 1
        if self._tare is not None:
            self._tare.add(s.force, s.torque)
        if mag > self.peak_force_n:
            self.peak_force_n = mag
        if self._contact_start is not None and mag > self._contact_peak:
            self._contact_peak = mag
        if type(self.recorder) is NullRecorder:  # nothing records it: do not build it
            return
        f, tq = s.force, s.torque
        g, h = tared.force, tared.torque
        if math.isfinite(tared.magnitude_n + h[0] + h[1] + h[2]):
            qf, qt = _QF, _QT  # round(v * q) / q: v to that many decimals, cheaply
            ft: dict[str, object] = {
                "fx": round(g[0] * qf) / qf, "fy": round(g[1] * qf) / qf,
                "fz": round(g[2] * qf) / qf, "tx": round(h[0] * qt) / qt,
                "ty": round(h[1] * qt) / qt, "tz": round(h[2] * qt) / qt,
            }  # fmt: skip
        else:  # recorded as it came (null in JSON): the monitor has already halted
            ft = {"fx": g[0], "fy": g[1], "fz": g[2], "tx": h[0], "ty": h[1], "tz": h[2]}
        ft["raw"] = {"fx": f[0], "fy": f[1], "fz": f[2], "tx": tq[0], "ty": tq[1], "tz": tq[2]}
        ft["status"] = s.status
        if s.sequence is not None:
            ft["sequence"] = s.sequence
        self.write("/ft", s.t, ft)

    def on_capacitance(self, frame: CapacitanceFrame) -> None:
        self.monitor.on_capacitance(frame)  # freshness and the frozen-frame count first
        t, raw = frame.t, frame.raw_counts
        live = self.live
        live.cap_frames += 1
        live.raw_counts = raw
        baseline = self.baseline
        delta_c = distance = None
        base_value = None
        if baseline is not None:
            if baseline.value is None:
                baseline.add(raw)
            else:
                base_value = baseline.value
                delta_c = base_value - raw
                distance = self.model.distance_m(delta_c)
                self._track_contact(t, distance)
        live.delta_c, live.distance_m = delta_c, distance
        if type(self.recorder) is NullRecorder:  # nothing records it: do not build it
            return
        if base_value is None:  # unknown values are left out, not written as null
            self.write("/capacitance", frame.t, {"raw_counts": frame.raw_counts})
            return
        self.write(
            "/capacitance",
            frame.t,
            {
                "raw_counts": frame.raw_counts,
                "baseline_counts": base_value,
                "delta_c": _estimate(delta_c),
                "distance_m": _estimate(distance),
            },
        )

    def on_ft_error(self, error: BaseException) -> None:
        """The F/T sensor's own fault (status word, disconnect): ``ft_fault``; a
        subscriber that raised on a sample: ``sensor_error``."""
        t = self.monitor.now()
        if isinstance(error, SubscriberError):
            self.monitor.trip(StopReason.SENSOR_ERROR, t, f"force/torque data path: {error}")
            return
        msg = f"force/torque sensor failed: {error}"
        self.monitor.trip_missing(StopReason.FT_FAULT, t, msg, None, DRIVER_SILENCE_WINDOW_S)

    def on_capacitance_error(self, error: BaseException) -> None:
        t = self.monitor.now()
        if isinstance(error, SubscriberError):
            self.monitor.trip(StopReason.SENSOR_ERROR, t, f"capacitance data path: {error}")
            return
        detail = f"capacitive sensor failed: {error}"
        self.monitor.trip_missing(
            StopReason.CAPACITANCE_FAULT, t, detail, None, DRIVER_SILENCE_WINDOW_S
        )

    # ---- helpers ------------------------------------------------------------------
    def _track_contact(self, t: float, distance: float) -> None:
        touching = distance < self.model.contact_distance_m
        if touching and self._contact_start is None:
            self._contact_start, self._contact_peak = t, self.live.force_n
            self.live.in_contact = True
            self.event(
                t, 3, "contact.start", f"contact: estimated distance {distance * 100:.2f} cm"
            )
        elif not touching and self._contact_start is not None:
            self._close_contact(t)

    def _close_contact(self, t: float) -> None:
        assert self._contact_start is not None
        c = ContactEvent(self._contact_start, t, self._contact_peak)
        self.live.contacts.append(c)
        self._contact_start = None
        self.live.in_contact = False
        msg = f"contact ended after {c.duration_s:.2f} s, peak {c.peak_force_n:.2f} N"
        self.event(t, 3, "contact.end", msg)

    def event(self, t: float, level: int, name: str, message: str) -> None:
        """A ``/events`` entry (Foxglove Log: level 1 debug … 5 fatal)."""
        self.write("/events", t, log_message(self.to_ns(t), level, name, message))

    def write(self, topic: str, t: float, message: dict[str, object]) -> None:
        try:
            self.recorder.write(topic, t, message)
        except RecorderError as exc:
            self.monitor.trip(StopReason.RECORDER_ERROR, t, f"recorder failed: {exc}")
