"""The garment on the tool: where its opening hangs, what the fist does to it, its forces.

The robot holds the sleeve by its armhole (the opening the fist enters); the
sleeve tube trails behind it. As held, the opening's top edge is 3 cm below the
plate (the fabric is gripped under the tool) and it hangs 0.75 of its width
(``opening_width_cm``) below that, the held opening sagging into a teardrop. The
lower hem is therefore

    L_hem = 0.03 + 0.75·W   below the plate: 18 cm for the gown (W = 20), 12 cm
    for the cardigan (W = 12).

The paper gives no tool drawing; these two numbers (``garment.top_below_plate_m``,
``garment.hang_fraction``) and the slide margins below are *fitted*: chosen so the
paper's open-loop result comes out (success from 5 and 10 cm, caught from 15, missed
from 20), so that result is not a prediction of the sim. A hang fraction of 0.6 makes
10 cm starts fail and 0.9 makes 15 cm starts succeed (``docs/validation.md`` has the
sensitivity). They are never adjusted per trial or method: given them, each outcome
follows from where the robot really is when the opening reaches the fist.

When the opening plane (at the plate's x) reaches the front of the fist, the hem's
height relative to the fist top, u = z_hem − z_fist_top, decides what happens.
The fist (knuckles vertical) has a flat front face between rounded top and bottom
edges; fabric meeting a rounded edge slides off it, fabric meeting the flat face
sticks (friction):

- u > −2 cm: the hem meets the rounded top or passes above: it rides over the
  fist and the sleeve slides along the top of the arm → **missed**;
- u < −(fist extent − 3 cm): the hem meets the rounded bottom or passes below:
  the fist goes into the sleeve → **entered**, then success if the armhole
  reaches within 6 cm of the shoulder;
- otherwise the hem catches on the face of the fist → **caught**: the sleeve
  between gripper and hem (length ≈ its hang) goes taut after 1 cm of slack as
  the robot moves on, and pulls the tool back and down with tension
  k·stretch, k = 400 N/m (woven fabric in series with a yielding arm): about
  10 N some 10 cm after the catch, enough to trip the 10 N force stop.

Forces on the tool (robot frame, N), as the F/T measures them:

- held garment weight: 2 N down (a hospital gown weighs ~0.4 kg; the tool
  carries about half), of which the arm takes up to half once the sleeve is on it;
- drag of the sleeve on the arm, along −x: 0.3 N for the gown body plus, over the
  engaged sleeve length ℓ, q·ℓ with q = 5 N/m·(girth/circumference)³ at the
  middle of the engaged part, the circumference being π·W. The gown (short,
  wide: girth/circumference ≈ 0.5) drags ~0.3 N; the cardigan (long, narrow:
  ≈ 0.8, up to 1 at the shoulder) up to ~2 N;
- a missed sleeve dragging over the top of the arm: 0.3 N along −x.

Plate contact forces (a stiff spring) are added by the world.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from trialrunner.inputs.protocol.model import GarmentSpec
from trialrunner.sim.constants import DEFAULT, Garment

CM = 0.01

HELD, CAUGHT, ENTERED, MISSED = "held", "caught", "entered", "missed"


@dataclass(frozen=True, slots=True)
class GarmentGeometry:
    """A garment's dimensions on the tool, in metres, and the garment constants."""

    name: str
    sleeve_length_m: float
    opening_width_m: float
    constants: Garment = DEFAULT.garment

    @classmethod
    def from_spec(
        cls, name: str, spec: GarmentSpec, constants: Garment = DEFAULT.garment
    ) -> GarmentGeometry:
        return cls(name, spec.sleeve_length_cm * CM, spec.opening_width_cm * CM, constants)

    @property
    def hang_m(self) -> float:
        """Gripper (opening top) to the lower hem."""
        return self.constants.hang_fraction * self.opening_width_m

    @property
    def hem_below_plate_m(self) -> float:
        return self.constants.top_below_plate_m + self.hang_m

    @property
    def circumference_m(self) -> float:
        return math.pi * self.opening_width_m


def classify_entry(u_m: float, fist_extent_m: float, c: Garment = DEFAULT.garment) -> str:
    """What the hem does at the fist, from its height ``u_m`` relative to the fist top."""
    if u_m > -c.slide_top_m:
        return MISSED
    if u_m < -(fist_extent_m - c.slide_bottom_m):
        return ENTERED
    return CAUGHT


def sleeve_drag_n(
    engaged_m: float, girth_m: float, circumference_m: float, c: Garment = DEFAULT.garment
) -> float:
    """Friction of the engaged sleeve on the arm (N, magnitude)."""
    ratio = girth_m / circumference_m
    return c.body_drag_n + c.drag_q0_n_m * ratio * ratio * ratio * engaged_m


def catch_tension_n(dx_m: float, dz_m: float, rest_m: float, c: Garment = DEFAULT.garment) -> float:
    """Tension of the sleeve from gripper to the caught hem (N)."""
    r = math.sqrt(dx_m * dx_m + dz_m * dz_m)
    stretch = r - rest_m - c.catch_slack_m
    return c.catch_stiffness_n_m * stretch if stretch > 0.0 else 0.0
