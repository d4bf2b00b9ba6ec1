"""The participant's arm as a tapered body: its top surface and the plate's distance to it.

Coordinates: ``s`` runs along the arm from the front of the fist (s = 0) toward the
shoulder (s = arm length), which is robot +x from ``fist_x``. Heights are relative
to the fist top with the arm level.

Top surface (piecewise linear through these knots, from ``Body``):

- fist: flat at 0 from s = 0 to the fist length (knuckles vertical, the top is
  the index-finger knuckle row and the thumb);
- wrist, 2 cm behind the fist: the forearm top, ``wrist_drop`` below the fist top;
  the arm's axis is one wrist radius below that;
- widest forearm (70 % of the way to the elbow), elbow, mid upper arm (biceps) and
  shoulder: axis + that section's radius (girth / 2π), so the top rises as the arm
  thickens toward the shoulder;
- a flat shoulder cap for 8 cm past the shoulder point; nothing beyond it, and
  nothing in front of the fist.

Arm motion: a hand offset h is made partly by lifting the whole arm (fraction f,
``Body.lift_fraction``) and the rest by rotating it about the shoulder, so the
surface at s moves by h·(f + (1 − f)·(L − s)/L), and the shoulder cap by h·f
(small-angle: a rotation of ±20 cm over 0.7 m is 16°, where cos is 0.96).

Plate distance: the plate (11.5 cm along the arm × 8.5 cm across, the paper's
electrode) is centred over the arm. Its distance to the arm is the shortest
distance from the plate rectangle to the surface: straight down to the highest
surface point under the footprint, or diagonally to a knot outside it (the
fringe field sees the fist's top edge before the plate is over it). Negative
means the plate is pressed into the surface by that much. More than 20 cm above
the arm's highest point (transit, baseline: no sensor reads anything there) the
distance is that height, which is a lower bound of the true distance.
"""

from __future__ import annotations

import math
from bisect import bisect_left

from trialrunner.sim.constants import DEFAULT, ArmShape
from trialrunner.sim.participants import Body

# Numerics of the distance search, not constants of the simulated world:
FRINGE_M = 0.10  # knots further than this outside the footprint cannot be nearest
FAR_M = 0.20  # above the arm's highest point by more than this, the height is the distance


class ArmSurface:
    """The top surface of one arm; heights relative to the fist top (level arm)."""

    def __init__(self, body: Body, shape: ArmShape = DEFAULT.arm) -> None:
        b = body
        self.half_plate = shape.plate_length_m / 2.0
        axis = -b.wrist_drop_m - b.r_wrist_m
        s_wrist = b.fist_length_m + shape.wrist_gap_m
        s_elbow = b.arm_length_m - b.upper_arm_m
        s_forearm = s_wrist + 0.7 * (s_elbow - s_wrist)
        s_biceps = s_elbow + 0.5 * b.upper_arm_m
        knots = [
            (0.0, 0.0),
            (b.fist_length_m, 0.0),
            (s_wrist, -b.wrist_drop_m),
            (s_forearm, axis + b.r_forearm_m),
            (s_elbow, axis + b.r_elbow_m),
            (s_biceps, axis + b.r_biceps_m),
            (b.arm_length_m, axis + b.r_shoulder_m),
            (b.arm_length_m + shape.shoulder_cap_m, axis + b.r_shoulder_m),
        ]
        self.length = b.arm_length_m
        self.lift = b.lift_fraction
        self.s = tuple(k[0] for k in knots)
        self.z = tuple(k[1] for k in knots)
        self.end = self.s[-1]
        # radius of the section at each knot (for the sleeve's girth)
        self.radius = (
            b.fist_extent_m / 2.0,
            b.fist_extent_m / 2.0,
            b.r_wrist_m,
            b.r_forearm_m,
            b.r_elbow_m,
            b.r_biceps_m,
            b.r_shoulder_m,
            b.r_shoulder_m,
        )
        self._n = len(knots)
        # slope of the segment ending at each knot (index 0 unused)
        slopes = [
            (self.z[i] - self.z[i - 1]) / (self.s[i] - self.s[i - 1]) for i in range(1, self._n)
        ]
        self._slope = (0.0, *slopes)
        self._z_max = max(self.z)

    def height(self, s: float, hand: float = 0.0) -> float:
        """Top surface at ``s`` (−inf where there is no body) with hand offset ``hand``."""
        if s < 0.0 or s > self.end:
            return -math.inf
        return self._level(s) + self._tilt(s, hand)

    def radius_at(self, s: float) -> float:
        """The section's radius at ``s`` (0 outside the arm)."""
        if s < 0.0 or s > self.end:
            return 0.0
        ks, kr = self.s, self.radius
        i = bisect_left(ks, s)
        if i == 0:
            return kr[0]
        f = (s - ks[i - 1]) / (ks[i] - ks[i - 1])
        return kr[i - 1] + f * (kr[i] - kr[i - 1])

    def _level(self, s: float) -> float:
        ks, kz = self.s, self.z
        i = bisect_left(ks, s)
        if i == 0:
            return kz[0]
        if i >= self._n:
            return kz[-1]
        f = (s - ks[i - 1]) / (ks[i] - ks[i - 1])
        return kz[i - 1] + f * (kz[i] - kz[i - 1])

    def _tilt(self, s: float, hand: float) -> float:
        f = self.lift
        if s >= self.length:
            return hand * f
        return hand * (f + (1.0 - f) * (self.length - s) / self.length)

    def plate_distance(self, s_plate: float, z_plate: float, hand: float) -> float:
        """Shortest distance (m) from the plate at (s_plate, z_plate) to the surface.

        ``z_plate`` is relative to the level fist top. Negative: pressed in.
        """
        lo = s_plate - self.half_plate
        hi = s_plate + self.half_plate
        length, end = self.length, self.end
        ks, kz, slope = self.s, self.z, self._slope
        lift = hand * self.lift
        rot = (hand - lift) / length  # surface offset = lift + rot·(L − s) for s < L
        zp = z_plate - lift  # plate height over the lifted (not yet rotated) arm
        far = zp - self._z_max - (rot * length if rot > 0.0 else 0.0)
        if far > FAR_M:  # well above the arm's highest point: nothing to resolve
            return far
        best = math.inf
        # straight down to the footprint's ends (inside the body)
        if 0.0 <= lo <= end:
            j = bisect_left(ks, lo)
            level = kz[j - 1] + slope[j] * (lo - ks[j - 1]) if j else kz[0]
            best = zp - level - (rot * (length - lo) if lo < length else 0.0)
        if 0.0 <= hi <= end:
            j = bisect_left(ks, hi)
            level = kz[j - 1] + slope[j] * (hi - ks[j - 1]) if j else kz[0]
            g = zp - level - (rot * (length - hi) if hi < length else 0.0)
            if g < best:
                best = g
        # knots under the footprint (straight down) or near it (diagonally)
        n = self._n
        i = bisect_left(ks, lo - FRINGE_M)
        reach = hi + FRINGE_M
        while i < n:
            s = ks[i]
            if s > reach:
                break
            off = lo - s if s < lo else (s - hi if s > hi else 0.0)
            if off > 0.0 and off >= best:  # a diagonal is at least the horizontal offset
                i += 1
                continue
            g = zp - kz[i] - (rot * (length - s) if s < length else 0.0)
            i += 1
            if off == 0.0:  # under the footprint: straight down
                if g < best:
                    best = g
                continue
            d = math.sqrt(g * g + off * off) if g > 0.0 else off
            if d < best:
                best = d
        if best == math.inf:  # far beyond either end: the diagonal to that end
            j = 0 if hi < 0.0 else n - 1
            s = ks[j]
            off = lo - s if s < lo else s - hi
            g = zp - kz[j] - (rot * (length - s) if s < length else 0.0)
            best = math.sqrt(g * g + off * off) if g > 0.0 else off
        return best
