"""Before the first trial: consent, and a rig check the operator can read.

Consent: the participant's registry entry must say ``given`` for exactly the
consent-form version the protocol names, or the session is refused before anything
is opened or written. Rig check: the devices are open (``build_runtime``); for about
one second of session time every sample is counted, the measured rates are compared
with each device's nominal rate (≥ 80 % passes), the F/T sensor is tared on the mean
of that window (the monitor gets the bias, so the force check starts tared) and its
noise measured, the capacitive reading must be steady enough to take a baseline
from, and the robot must report a finite pose.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.registry import load_registry
from trialrunner.types import CapacitanceFrame, ForceSample

if TYPE_CHECKING:
    from trialrunner.session.assembly import Runtime

CHECK_S = 1.0
MIN_RATE_FRACTION = 0.8  # of the nominal rate; the watchdogs fault on far less
# F/T noise (mean + σ of |F − tare|) above 10 % of the limit (1 N at 10 N; an ATI
# Mini45 is ~0.1 N) would hide the light contacts the study expects (< 5 N)
MAX_NOISE_FRACTION = 0.1
# frame-to-frame σ of the raw counts: with d = α/(ΔC+β) (α = 84.38, β = 4.681) 3 counts
# move the 5 cm set point by about 0.7 cm; more means the reading is not steady
MAX_BASELINE_STD_COUNTS = 3.0
COUNTS_RANGE = (0, 1023)  # MPR121 filtered data are 10-bit


# what the operator is told for each consent status that is not "given"
CONSENT_REFUSALS = {
    "pending": "consent is pending (not yet given). No trial may run. Obtain consent on "
    "the form the protocol names, then update the registry entry.",
    "withdrawn": "consent has been WITHDRAWN. No trial may run, now or later: do not ask "
    "again or continue this participant's sessions. Handle the data already recorded as "
    "the approval and the consent form say for withdrawal.",
}


def consent_refusal(participant: Participant, protocol: Protocol) -> str | None:
    """Why this participant may not take part in this protocol, or None."""
    need = protocol.study.consent_form_version
    c = participant.consent
    if c.status != "given":
        return f"Participant {participant.id}: {CONSENT_REFUSALS[c.status]}"
    if c.form_version != need:
        return (
            f"Participant {participant.id} consented on form version "
            f"'{c.form_version}', but protocol {protocol.study.id} requires version "
            f"'{need}'. Obtain consent on form version '{need}' first."
        )
    return None


def consent_on_resume(
    participant: Participant, registry: str | None, protocol: Protocol
) -> str | None:
    """Why this participant's interrupted session may not go on, or None: consent as
    the registry the session started with says *now* (it may have been withdrawn)."""
    if registry is None or not Path(registry).is_dir():
        return consent_refusal(participant, protocol)
    current = load_registry(Path(registry)).get(participant.id)
    if current is None:
        return f"Participant {participant.id} is no longer in the registry {registry}."
    if current.number != participant.number:
        return (
            f"The registry entry of {participant.id} now has enrollment number "
            f"{current.number}, the session was planned for {participant.number}."
        )
    return consent_refusal(current, protocol)


@dataclass(frozen=True, slots=True)
class Check:
    name: str
    ok: bool
    value: str
    detail: str = ""


@dataclass
class RigReport:
    checks: list[Check] = field(default_factory=list)
    cap_rate_hz: float = 0.0
    ft_rate_hz: float = 0.0

    @property
    def ok(self) -> bool:
        return all(c.ok for c in self.checks)


class _Window:
    def __init__(self) -> None:
        self.frames: list[CapacitanceFrame] = []
        self.samples: list[ForceSample] = []

    def on_frame(self, frame: CapacitanceFrame) -> None:
        self.frames.append(frame)

    def on_sample(self, sample: ForceSample) -> None:
        self.samples.append(sample)


def check_rig(rt: Runtime, force_limit_n: float, seconds: float = CHECK_S) -> RigReport:
    """Measure the rig for ``seconds`` of session time and judge what it shows."""
    window = _Window()
    rt.capacitive.subscribe(window.on_frame)
    rt.force_torque.subscribe(window.on_sample)
    try:
        t0 = rt.clock.now()
        rt.clock.sleep_until(t0 + seconds)
        elapsed = max(rt.clock.now() - t0, 1e-9)
    finally:
        rt.capacitive.unsubscribe(window.on_frame)
        rt.force_torque.unsubscribe(window.on_sample)
    report = RigReport()
    report.cap_rate_hz = len(window.frames) / elapsed
    report.ft_rate_hz = len(window.samples) / elapsed
    report.checks.append(_robot_check(rt))
    report.checks.append(
        _rate_check("capacitive rate", report.cap_rate_hz, rt.capacitive.nominal_rate_hz)
    )
    report.checks.append(
        _rate_check("F/T rate", report.ft_rate_hz, rt.force_torque.nominal_rate_hz)
    )
    report.checks.append(_tare(rt, window.samples, force_limit_n))
    report.checks.append(_baseline_check(window.frames))
    stop = rt.monitor.stopped
    report.checks.append(
        Check(
            "safety monitor",
            stop is None,
            "clear" if stop is None else "STOP LATCHED",
            "" if stop is None else stop.detail,
        )
    )
    return report


def _robot_check(rt: Runtime) -> Check:
    try:
        pose = rt.robot.pose()
    except Exception as exc:  # any adapter failure is a failed check, said in words
        return Check("robot", False, "no pose", repr(exc))
    if not all(math.isfinite(v) for v in pose.position):
        return Check("robot", False, "invalid pose", str(pose.position))
    x, y, z = pose.position
    return Check("robot", True, "connected", f"at ({x:.3f}, {y:.3f}, {z:.3f}) m")


def _rate_check(name: str, measured: float, nominal: float) -> Check:
    ok = nominal > 0 and measured >= MIN_RATE_FRACTION * nominal
    return Check(name, ok, f"{measured:.0f} Hz", f"nominal {nominal:g} Hz")


def _tare(rt: Runtime, samples: list[ForceSample], limit_n: float) -> Check:
    if len(samples) < 2:
        return Check("F/T tare", False, "no samples", "the force/torque sensor sent nothing")
    n = len(samples)
    f = tuple(sum(s.force[i] for s in samples) / n for i in range(3))
    tq = tuple(sum(s.torque[i] for s in samples) / n for i in range(3))
    if not all(math.isfinite(v) for v in (*f, *tq)):
        return Check("F/T tare", False, "invalid", "non-finite force/torque values")
    rt.monitor.set_bias((f[0], f[1], f[2]), (tq[0], tq[1], tq[2]))
    residual = [math.dist(s.force, f) for s in samples]
    noise = statistics.pstdev(residual) + statistics.fmean(residual)
    ok = noise <= MAX_NOISE_FRACTION * limit_n
    return Check(
        "F/T tare", ok, f"noise {noise:.2f} N", f"bias ({f[0]:.2f}, {f[1]:.2f}, {f[2]:.2f}) N"
    )


def _baseline_check(frames: list[CapacitanceFrame]) -> Check:
    if len(frames) < 2:
        return Check("capacitive baseline", False, "no frames", "the sensor sent nothing")
    counts = [f.raw_counts for f in frames]
    mean, std = statistics.fmean(counts), statistics.pstdev(counts)
    lo, hi = COUNTS_RANGE
    ok = lo < mean < hi and std <= MAX_BASELINE_STD_COUNTS
    return Check(
        "capacitive baseline",
        ok,
        f"{mean:.1f} counts",
        f"std {std:.2f} counts (steady ≤ {MAX_BASELINE_STD_COUNTS:g})",
    )
