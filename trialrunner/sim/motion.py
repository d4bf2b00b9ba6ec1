"""How a participant moves the hand during a trial: the vertical hand offset h(t).

Profiles (``MotionSpec.profile``), all relative to the trial's start time:

- ``static``: the arm is held still, but nobody holds perfectly still: a slow sway
  of a few millimetres (``Body.sway_m``, period 3–8 s) around where the fist was
  placed this trial.
- ``random_tilt``: the participant starts level and still, and starts tilting
  1.3–2.5 s after the robot starts pulling (so the fist enters the sleeve with the
  arm level), then moves the hand to random targets within ±amplitude, at least
  4 cm each, with pauses of 0–0.2 s. A move cruises at ``fraction · max_speed``
  (0.85–1 of the participant's ``tilt_speed_fraction``) with half-cosine
  speed ramps of 0.3 s at both ends, so position and speed are continuous and
  |dh/dt| ≤ max_speed and |h| ≤ amplitude always hold.
- Any profile: the sudden movements ``pulses`` (``behaviour.py``) are added on top.
- ``scripted``: smooth moves between the (time, offset) waypoints (speed ramps up
  and down over each half of the interval); the offset holds before the first
  and after the last. The protocol author owns the
  speed (max_speed_cm_s is not applied).

Evaluation keeps a cursor: queries come in increasing time, so each is O(1).
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Sequence

from trialrunner.inputs.protocol.model import MotionSpec
from trialrunner.sim.behaviour import Pulse
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.constants import Motion as MotionConstants

CM = 0.01
HORIZON_S = 600.0  # segments are generated this far ahead (trials last ~20 s)


class HandMotion:
    """h(t): the vertical offset of the hand from where it was placed (m).

    Time starts at ``t0`` (or at ``start(t)``: the world starts it when the robot
    starts pulling along the arm); before that the hand is where it was placed.
    """

    def __init__(
        self,
        spec: MotionSpec,
        t0: float | None,
        rng: random.Random,
        *,
        sway_m: float,
        sway_period_s: float,
        speed_fraction: float,
        constants: MotionConstants = DEFAULT.motion,
        pulses: Sequence[Pulse] = (),
    ) -> None:
        self.t0 = t0
        self._pulses = list(pulses)  # sudden movements (behaviour.py), in time order
        self._p = 0
        self.profile = spec.profile
        self._sway = sway_m if spec.profile == "static" else 0.0
        self._sway_w = 2.0 * math.pi / sway_period_s
        self._sway_phase = rng.uniform(0.0, 2.0 * math.pi)
        self._sway0 = math.sin(self._sway_phase)  # the sway starts where the fist was placed
        self._segs: list[Segment] = []  # empty: h = 0
        if spec.profile == "random_tilt":
            self._segs = _random_segments(spec, rng, speed_fraction, constants)
        elif spec.profile == "scripted":
            self._segs = _scripted_segments(spec)
        self._i = 0

    def start(self, t0: float) -> None:
        """The participant starts moving (when the robot starts pulling)."""
        if self.t0 is None:
            self.t0 = t0

    def offset(self, t: float) -> float:
        if self.t0 is None:
            return 0.0
        tau = t - self.t0
        h = self._pulse(tau) if self._pulses else 0.0
        if self._sway:  # added to the sudden movements (a static arm's are on top of it)
            h += self._sway * (math.sin(self._sway_w * tau + self._sway_phase) - self._sway0)
        segs = self._segs
        if not segs:
            return h
        i = self._i
        while i + 1 < len(segs) and segs[i + 1][0] <= tau:
            i += 1
        while i > 0 and segs[i][0] > tau:  # a query in the past (rare)
            i -= 1
        self._i = i
        start, dur, h0, dh, vp, ta = segs[i]
        r = tau - start
        if r <= 0.0:
            return h + h0
        if r >= dur:
            return h + h0 + dh
        return h + h0 + math.copysign(_ramp_distance(r, dur, vp, ta), dh)

    def _pulse(self, tau: float) -> float:
        ps, p = self._pulses, self._p
        while p + 1 < len(ps) and ps[p].end <= tau:
            p += 1
        while p > 0 and ps[p].start > tau:  # a query in the past (rare)
            p -= 1
        self._p = p
        return ps[p].offset(tau)


def _ramp_distance(r: float, dur: float, vp: float, ta: float) -> float:
    """Distance covered after ``r`` of a move with half-cosine speed ramps of ``ta``."""
    if r < ta:
        return vp * (0.5 * r - ta / (2.0 * math.pi) * math.sin(math.pi * r / ta))
    total = vp * (dur - ta)
    back = dur - r
    if back < ta:
        return total - vp * (0.5 * back - ta / (2.0 * math.pi) * math.sin(math.pi * back / ta))
    return vp * (0.5 * ta + (r - ta))


Segment = tuple[float, float, float, float, float, float]  # start, dur, h0, dh, vp, ta


def _random_segments(
    spec: MotionSpec, rng: random.Random, speed_fraction: float, c: MotionConstants
) -> list[Segment]:
    amp = spec.amplitude_cm * CM
    vmax = spec.max_speed_cm_s * CM * speed_fraction
    t = rng.uniform(*c.start_delay_range_s)
    h = 0.0
    segs: list[Segment] = []
    while t < HORIZON_S:
        target = h
        for _ in range(20):
            target = rng.uniform(-amp, amp)
            if abs(target - h) >= min(c.min_move_m, amp):
                break
        dh = target - h
        vp = vmax * rng.uniform(*c.cruise_fraction_range)
        ta = min(c.ramp_s, abs(dh) / vp)
        dur = abs(dh) / vp + ta
        segs.append((t, dur, h, dh, vp, ta))
        h = target
        t += dur + rng.uniform(*c.pause_range_s)
    return segs


def _scripted_segments(spec: MotionSpec) -> list[Segment]:
    pts = [(t, h * CM) for t, h in spec.waypoints]
    segs: list[Segment] = [(pts[0][0], 0.0, pts[0][1], 0.0, 0.0, 0.0)]
    for (ta, ha), (tb, hb) in itertools.pairwise(pts):
        dur = tb - ta
        segs.append((ta, dur, ha, hb - ha, abs(hb - ha) / (0.5 * dur), 0.5 * dur))
    return segs
