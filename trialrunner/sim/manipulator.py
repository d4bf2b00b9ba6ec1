"""The simulated end effector: a compliant, low-gain arm following Cartesian targets.

Each axis follows its target through two equal first-order lags (a critically
damped second-order response), τ = 0.12 s each: a 0.5 cm step is 90 % done after
about 0.47 s and a steady 5 cm/s ramp is followed 2τ = 0.24 s (1.2 cm) behind,
the "time constant ~0.1–0.2 s" of a PR2 arm on low gains. With a target held
constant between commands the lags have an exact solution, so advancing by any
dt is exact (no integration error, no fixed step):

    e1(t) = e1·a,  e2(t) = (e2 + e1·dt/τ)·a,  a = exp(−dt/τ),  e = state − target.

Sag: the paper saw the end effector dip 1.2 ± 0.5 cm at the start of the
open-loop trials and put it down to "the low gains of the PR2 and its outstretched
arm". Modelled as the z loop's error from the outstretched arm's inertial coupling
while the controller's slow integral action catches up: the dip is κ times the
high-passed x speed (time constant τ_s = 0.8 s), so it appears when the arm starts
moving along x and fades within about a second of steady motion:

    sag = κ·(v_x − v̄_x),   dv̄_x/dt = (v_x − v̄_x)/τ_s,   κ = κ0·(reach/0.75 m)²·k_trial

κ0 = 0.35 s makes the dip 1.2 cm when the arm starts at 5 cm/s (the paper's
stepping speed); k_trial ~ N(1, 0.45) per trial gives the ± 0.5 cm: both are fitted
to the paper's bump, which is therefore reproduced, not predicted; the square of the
horizontal reach from the robot's shoulder (the origin) is the outstretched-arm
lever. The measured pose (forward kinematics) includes the sag, as on the PR2.

``halt()`` freezes the target at the measured position and zeroes the lag and sag
states, so the arm stops where it is at once and stays there.
"""

from __future__ import annotations

import math

from trialrunner.sim.constants import DEFAULT, ManipulatorModel


class Manipulator:
    """Position state of the end effector (robot frame, metres)."""

    def __init__(
        self, position: tuple[float, float, float], model: ManipulatorModel = DEFAULT.manipulator
    ) -> None:
        x, y, z = position
        self.tau = model.tau_s
        self._sag_tau = model.sag_tau_s
        self._kappa0 = model.kappa0_s
        self._inv_reach0_sq = 1.0 / (model.reach0_m * model.reach0_m)
        self.target = [x, y, z]
        self._s1 = [x, y, z]  # first lag
        self._s2 = [x, y, z]  # second lag: the commanded-path position
        self._vbar = 0.0  # slow average of the x speed (the integral's view)
        self.sag = 0.0
        self.kappa_trial = 1.0
        self.t = 0.0
        self._dt = -1.0
        self._a = self._k = self._b = 0.0
        # the step's coefficients per dt: the world's steps take a dozen distinct dt
        # (0.01 s and its float neighbours), so each is computed once
        self._coefs: dict[float, tuple[float, float, float]] = {}

    def set_target(self, x: float, y: float, z: float) -> None:
        self.target[0], self.target[1], self.target[2] = x, y, z

    def halt(self) -> None:
        """Hold the measured position: the lags and the sag stop where they are."""
        p = list(self.position())
        self.target[:] = p
        self._s1[:] = p
        self._s2[:] = p
        self._vbar = 0.0
        self.sag = 0.0

    def advance(self, dt: float) -> None:
        if dt <= 0.0:
            return
        if dt != self._dt:  # sensors at a fixed rate: the same dt almost every time
            self._dt = dt
            coefs = self._coefs.get(dt)
            if coefs is None:
                coefs = (math.exp(-dt / self.tau), dt / self.tau,
                         1.0 - math.exp(-dt / self._sag_tau))  # fmt: skip
                if len(self._coefs) < 64:
                    self._coefs[dt] = coefs
            self._a, self._k, self._b = coefs
        a, k = self._a, self._k
        u0, u1, u2 = self.target
        s1, s2 = self._s1, self._s2
        p0, p1, p2 = s1  # (unpacked once: every step; the same arithmetic per axis)
        q0, q1, q2 = s2
        e = p0 - u0
        q0 = u0 + (q0 - u0 + e * k) * a
        p0 = u0 + e * a
        e = p1 - u1
        q1 = u1 + (q1 - u1 + e * k) * a
        p1 = u1 + e * a
        e = p2 - u2
        q2 = u2 + (q2 - u2 + e * k) * a
        p2 = u2 + e * a
        s1[0], s1[1], s1[2] = p0, p1, p2
        s2[0], s2[1], s2[2] = q0, q1, q2
        vx = (p0 - q0) / self.tau
        self._vbar += (vx - self._vbar) * self._b
        reach2 = (q0 * q0 + q1 * q1) * self._inv_reach0_sq
        self.sag = self._kappa0 * reach2 * self.kappa_trial * (vx - self._vbar)
        self.t += dt

    def position(self) -> tuple[float, float, float]:
        """The measured end-effector position (includes the sag)."""
        s2 = self._s2
        return (s2[0], s2[1], s2[2] - self.sag)

    def velocity(self) -> tuple[float, float, float]:
        s1, s2, tau = self._s1, self._s2, self.tau
        return ((s1[0] - s2[0]) / tau, (s1[1] - s2[1]) / tau, (s1[2] - s2[2]) / tau)

    def acceleration(self) -> tuple[float, float, float]:
        tgt, s1, s2 = self.target, self._s1, self._s2
        c = 1.0 / (self.tau * self.tau)
        return (
            (tgt[0] - 2.0 * s1[0] + s2[0]) * c,
            (tgt[1] - 2.0 * s1[1] + s2[1]) * c,
            (tgt[2] - 2.0 * s1[2] + s2[2]) * c,
        )
