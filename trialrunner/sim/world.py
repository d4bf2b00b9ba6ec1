"""The simulated world: participant, arm motion, garment and end effector, on one clock.

Robot frame (REP 103, metres): the fist top is at (fist_x, fist_y, fist_height)
= (workcell.fist_x_cm, workcell.fist_y_cm, participant.fist_height_cm) / 100,
and the arm runs along +x from the fist to the shoulder at fist_x + arm length.
Each trial the participant places the fist at the mark with an error of
``Body.hold_sd_m`` (s.d. 0.5–1 cm) once the robot is 20 cm (or 0.8 of the rig's
clearance, if less) above the mark (until then the arm stays where the last trial
left it: nobody moves an arm into a robot), holds it there, and moves as the
trial's motion profile says (``motion.py``) once the robot, having been clear,
starts pulling along the arm.
Where the fist is put each trial, sudden movements, drift and learning are
``behaviour.py``'s (each from its own random stream).
Pressed on by the plate for more than a reaction time (0.3 s, ≥ 2 mm ≈ 3 N), the
participant pulls the whole arm down and away until it is 1 cm clear.

``advance_to(t)`` is lazy and idempotent: every query first advances the physics
to its time (times within 1 µs of the last step count as the same instant: the
engine's tick times and the sensors' sample times differ by float rounding), in
internal steps of at most 10 ms (the manipulator's lags are
solved exactly within a step; the garment's state machine and the contact
statistics are updated once per step). A query for a time already reached
changes nothing, so the same world runs on a ``SimClock`` (queries come from
the clock's events, in order) or on a ``WallClock`` with devices on threads (a
lock serializes queries).

Garment and clothing specs are not in a ``PlannedTrial``: the constructor takes
the protocol's ``garments`` and ``clothing`` tables, and ``begin_trial`` looks the
trial's names up in them.

Forces on the tool, as the F/T sensor sees them (before its own bias and noise):
the tool below the sensor (0.45 kg: gravity and −m·a inertia), the garment
(``garment.py``) and plate contact: a spring of 1500 N/m (soft tissue over the
forearm, ~1.5 N per mm) up, with friction μ = 0.4 against the motion along x.
"""

from __future__ import annotations

import math
import random
import threading
from collections.abc import Mapping
from dataclasses import asdict, dataclass

from trialrunner.clock import Clock
from trialrunner.inputs.protocol.model import ClothingSpec, GarmentSpec
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Workcell
from trialrunner.sim import garment as gm
from trialrunner.sim.arm import ArmSurface
from trialrunner.sim.behaviour import Placement, sudden_pulses
from trialrunner.sim.constants import DEFAULT, SimConstants
from trialrunner.sim.manipulator import Manipulator
from trialrunner.sim.motion import HandMotion
from trialrunner.sim.participants import SimParticipant

CM = 0.01
G = 9.81
MAX_STEP_S = 0.01  # numerics: the longest internal step
_EVOLVING = (gm.HELD, gm.ENTERED)  # garment states that still change with the motion
MIN_STEP_S = 1e-6  # numerics: times this close are the same instant
# Ground truth is recorded to 1 µm and 1 µN: finer than anything it is compared with,
# and a 6-digit number encodes and compresses far better than a 17-digit one.
TRUTH_DECIMALS = 6
_TQ = 10.0**TRUTH_DECIMALS


@dataclass(frozen=True, slots=True)
class TrialTruth:
    """What physically happened in one trial (the simulator's ground truth).

    ``outcome`` answers the protocol's question "are the arm and shoulder both in
    the sleeve?" as the lab classified it: ``success`` when the fist went into the
    opening and the armhole reached within 6 cm of the shoulder; ``caught`` when the
    hem caught on the fist, or the fist went in but the pull stopped short (the
    sleeve is stuck part-way on the arm); ``missed`` when the opening passed above
    the fist or never reached it.
    """

    outcome: str  # success | caught | missed
    garment: str | None
    reached_fist: bool  # the opening got as far as the fist
    entry_t: float | None  # when the opening reached the fist (session time)
    hem_offset_m: float | None  # hem height minus fist top at that moment
    sleeve_progress_m: float  # how far past the front of the fist the armhole got
    dressed_fraction: float  # sleeve progress / arm length (0–1)
    max_true_force_n: float  # largest |interaction force| (garment + contact)
    max_penetration_m: float  # deepest the plate pressed into the arm
    contact_time_s: float  # time the plate touched the arm
    min_distance_m: float  # closest plate–surface distance
    duration_s: float

    def to_dict(self) -> dict[str, object]:
        return asdict(self)


class SimWorld:
    """One simulated participant at the simulated rig."""

    def __init__(
        self,
        clock: Clock,
        participant: SimParticipant,
        workcell: Workcell,
        seed: int,
        garments: Mapping[str, GarmentSpec] | None = None,
        clothing: Mapping[str, ClothingSpec] | None = None,
        constants: SimConstants = DEFAULT,
        manipulator: Manipulator | None = None,
    ) -> None:
        """``manipulator`` replaces the simulated arm, e.g. with a real robot's measured
        pose (the robot-in-the-loop rehearsal, ``sim.loop.MeasuredArm``)."""
        self.clock = clock
        self.constants = constants
        c = constants.contact
        self._g = constants.garment
        self._eps_r = constants.sensing.cotton_eps_r
        self._sag_trial_sd = constants.manipulator.sag_trial_sd
        self._start_vx = c.start_vx_m_s
        self._tool_mass = c.tool_mass_kg
        self._lever = c.gripper_below_sensor_m
        self._skin_k, self._skin_mu = c.skin_stiffness_n_m, c.skin_friction
        self._w_press, self._w_clear = c.withdraw_press_m, c.withdraw_clear_m
        self._w_reaction, self._w_speed = c.withdraw_reaction_s, c.withdraw_speed_m_s
        self._w_max = c.withdraw_max_m
        self.participant = participant
        self.body = participant.body
        self.workcell = workcell
        self.seed = seed
        # every random stream in the rig derives from this: seed and participant
        self.rng_key = f"{seed}:{participant.entry.id}"
        self.garments = dict(garments or {})
        self.clothing = dict(clothing or {})
        self.fist_x = workcell.fist_x_cm * CM
        self.fist_y = workcell.fist_y_cm * CM
        self.fist_top = workcell.fist_top_m(participant.entry.fist_height_cm)  # floor + fist
        self.arm = ArmSurface(self.body, constants.arm)
        # the fist is re-placed once the robot is this high (below the rig's clearance)
        self._place_clearance = min(c.place_clearance_m, 0.8 * workcell.clearance_cm * CM)
        # devices on threads (wall clock) query concurrently, and a halt may come from
        # another thread (the safety monitor's). The queries of every sample take it with
        # acquire() / release() in try/finally: `with` costs a thousand instructions
        # more (two special-method lookups, bound methods, an argument tuple), ~2 % of a
        # campaign session at four queries a tick.
        self._lock = threading.Lock()
        self._t = clock.now()
        home = (
            self.fist_x - workcell.lead_in_cm * CM,
            self.fist_y,
            self.fist_top + workcell.clearance_cm * CM,
        )
        self.robot = manipulator or Manipulator(home, constants.manipulator)
        self._placer = Placement(self.rng_key, self.body.hold_sd_m, constants.behaviour)
        self.trial_key = ""  # the attempt in progress: devices reseed their noise on a change
        self._hold = 0.0  # where the hand rests (offset from the mark) when not moving
        self._placement: float | None = None  # where it will be put for the next trial
        self._drop = 0.0  # how far the participant has pulled the whole arm down, away
        self._pressed_s = 0.0  # how long the plate has been pressing on the arm
        self._motion: HandMotion | None = None
        self._hand = 0.0
        self._thickness = 0.0
        self._gap = math.inf  # plate to the outer surface (clothing if worn)
        self._x, self._z = home[0], home[2]  # measured plate position at the last step
        self._trial: PlannedTrial | None = None
        self._garment: gm.GarmentGeometry | None = None
        self._state = gm.HELD
        self._reset_stats()
        self._update_geometry()

    # ---- trials -------------------------------------------------------------------

    def begin_trial(self, trial: PlannedTrial, seed: int) -> None:
        """Set the garment, clothing and motion for ``trial``; the sleeve is on the tool."""
        with self._lock:
            self._advance(self.clock.now())
            rng = random.Random(f"trialrunner.sim.trial:{self.rng_key}:{seed}:{trial.index}")
            self._trial = trial
            self._garment = None
            if trial.garment is not None:
                spec = self.garments.get(trial.garment)
                if spec is None:
                    known = ", ".join(sorted(self.garments)) or "none"
                    raise ValueError(
                        f"trial {trial.index}: garment {trial.garment!r} not given to SimWorld "
                        f"(known: {known})"
                    )
                self._garment = gm.GarmentGeometry.from_spec(trial.garment, spec, self._g)
            self._thickness = 0.0
            if trial.clothing is not None:
                cspec = self.clothing.get(trial.clothing)
                if cspec is None:
                    raise ValueError(
                        f"trial {trial.index}: clothing {trial.clothing!r} not given to SimWorld"
                    )
                self._thickness = cspec.thickness_cm * CM
            self._state = gm.HELD
            # the participant puts the fist back at the mark (with their error) once the
            # robot is clear of the arm; until then the arm stays where the last trial left it
            self._placement = self._placer.place(rng.gauss(0.0, 1.0), seed)
            b = self.constants.behaviour
            rate = {"random_tilt": b.sudden_rate_per_min, "static": b.sudden_static_rate_per_min}
            pulses = sudden_pulses(
                random.Random(f"trialrunner.sim.sudden:{self.rng_key}:{seed}:{trial.index}"),
                rate.get(trial.motion.profile, 0.0), b,
            )  # fmt: skip
            self.trial_key = f"{seed}:{trial.index}"
            self._motion = HandMotion(
                trial.motion,
                None,  # starts when the robot starts pulling along the arm
                rng,
                sway_m=self.body.sway_m,
                sway_period_s=self.body.sway_period_s,
                speed_fraction=self.body.tilt_speed_fraction,
                constants=self.constants.motion,
                pulses=pulses,
            )
            self.robot.kappa_trial = max(0.0, rng.gauss(1.0, self._sag_trial_sd))
            self._reset_stats()
            self._update_geometry()

    def end_trial(self) -> TrialTruth:
        """The physical result of the trial; the garment is taken off the tool."""
        with self._lock:
            self._advance(self.clock.now())
            progress = self._progress if self._state == gm.ENTERED else 0.0
            if self._state == gm.ENTERED:
                # a pull that ends short of the shoulder (pull_end_cm) is complete at its end
                end = self.body.arm_length_m
                if self._trial is not None and self._trial.pull_end_cm is not None:
                    end = min(end, self._trial.pull_end_cm * CM)
                full = progress >= end - self._g.shoulder_margin_m
                outcome = "success" if full else "caught"  # stopped with the sleeve on the arm
            elif self._state == gm.CAUGHT:
                outcome = "caught"
            else:
                outcome = "missed"  # passed above the arm, or never reached it
            truth = TrialTruth(
                outcome=outcome,
                garment=None if self._garment is None else self._garment.name,
                reached_fist=self._entry_t is not None,
                entry_t=self._entry_t,
                hem_offset_m=self._entry_u,
                sleeve_progress_m=progress,
                dressed_fraction=min(1.0, progress / self.body.arm_length_m),
                max_true_force_n=self._max_force,
                max_penetration_m=self._max_pen,
                contact_time_s=self._contact_s,
                min_distance_m=self._min_gap,
                duration_s=self._t - self._t0,
            )
            self._trial = None
            self._garment = None
            self._state = gm.HELD
            self._hold = self._hand  # the participant stops moving where the arm is
            self._motion = None
            self._thickness = 0.0
            return truth

    def _reset_stats(self) -> None:
        self._t0 = self._t
        self._entry_t: float | None = None
        self._entry_u: float | None = None
        self._progress = 0.0
        self._catch: tuple[float, float, float, float] | None = None
        self._armed = False
        self._max_force = 0.0
        self._max_pen = 0.0
        self._contact_s = 0.0
        self._min_gap = self._gap

    # ---- physics ------------------------------------------------------------------

    def advance_to(self, t: float) -> None:
        lock = self._lock
        lock.acquire()
        try:
            self._advance(t)
        finally:
            lock.release()

    def _advance(self, t: float) -> None:
        if t - self._t < MIN_STEP_S:  # the same instant (clocks' float drift): nothing to do
            return
        while self._t < t:
            dt = t - self._t
            if dt > MAX_STEP_S:
                dt = MAX_STEP_S
                self._t += dt
            else:
                self._t = t
            self.robot.advance(dt)
            self._update_geometry()
            if self._garment is not None and self._state in _EVOLVING:
                self._update_garment()
            gap = self._gap
            if gap < self._min_gap:
                self._min_gap = gap
            if gap < self._w_clear or self._pressed_s:  # touching, or just was
                if gap < 0.0:
                    self._contact_s += dt
                    if -gap > self._max_pen:
                        self._max_pen = -gap
                self._withdraw(dt)

    def _withdraw(self, dt: float) -> None:
        """A participant pressed on by the plate pulls the arm down and away."""
        if self._gap < -self._w_press:
            self._pressed_s += dt
        elif self._gap > self._w_clear:
            self._pressed_s = 0.0
        if self._pressed_s > self._w_reaction and self._drop < self._w_max:
            self._drop += self._w_speed * dt

    def _update_geometry(self) -> None:
        m = self._motion
        r = self.robot
        x, y, z = r.position()
        if self._placement is not None and z - self.fist_top > self._place_clearance:
            self._hold, self._placement = self._placement, None
            self._drop = 0.0
        if (
            m is not None
            and m.t0 is None
            and self._placement is None  # placed at the mark this trial
            and r.velocity()[0] > self._start_vx
        ):
            m.start(self._t)
            self.trial_key = f"{self.trial_key}:pull"  # the pull's noise: aligned to its start
        # (HandMotion.offset is 0.0 until the motion starts: not asked until then)
        self._hand = self._hold + (m.offset(self._t) if m is not None and m.t0 is not None else 0.0)
        self._x, self._z = x, z
        z_rel = z - self.fist_top + self._drop
        gap = self.arm.plate_distance(x - self.fist_x, z_rel, self._hand)
        side = y - self.fist_y  # a start offset sideways (/2 lateral_offset_cm)
        if side > 1e-6 or side < -1e-6:  # (abs(side) > 1e-6) the limb as a round section
            radius = self.arm.radius_at(min(max(x - self.fist_x, 0.0), self.arm.end))
            gap = math.hypot(gap + radius, side) - radius
        self._gap = gap - self._thickness

    def _update_garment(self) -> None:
        g = self._garment
        assert g is not None
        x, z = self._x, self._z
        s_open = x - self.fist_x
        state = self._state
        if state == gm.ENTERED:
            if s_open > self._progress:
                self._progress = s_open
            return
        if state != gm.HELD:
            return
        if s_open < 0.0:
            self._armed = True  # the opening is in front of the fist
            return
        if not self._armed:  # still coming back from behind the fist
            return
        fist_top = self.fist_top + self._hand - self._drop
        hem_z = z - g.hem_below_plate_m
        u = hem_z - fist_top
        self._entry_t, self._entry_u = self._t, u
        self._state = gm.classify_entry(u, self.body.fist_extent_m, self._g)
        # an opening centred beside the fist by more than half its width passes it by
        if abs(self.robot.position()[1] - self.fist_y) > 0.5 * g.opening_width_m:
            self._state = gm.MISSED
        if self._state == gm.CAUGHT:
            self._catch = (self.fist_x, hem_z, self._hand, g.hang_m)
        elif self._state == gm.ENTERED:
            self._progress = s_open

    # ---- forces -------------------------------------------------------------------

    def _interaction(self) -> tuple[float, float, float]:
        """Garment + contact force on the tool (N), without the held garment's weight."""
        fx = fy = fz = 0.0
        g = self._garment
        x, z = self._x, self._z
        if g is not None:
            if self._state == gm.ENTERED:
                engaged = min(self._progress, g.sleeve_length_m)
                mid = self._progress - 0.5 * engaged
                girth = 2.0 * math.pi * self.arm.radius_at(mid)
                fx -= gm.sleeve_drag_n(engaged, girth, g.circumference_m, self._g)
                fz += (
                    0.5 * self._g.held_weight_n * engaged / g.sleeve_length_m
                )  # the arm carries it
            elif self._state == gm.CAUGHT and self._catch is not None:
                cx, cz, h0, rest = self._catch
                grip_z = z - self._g.top_below_plate_m
                dx = cx - x
                dz = (cz + (self._hand - h0)) - grip_z
                tension = gm.catch_tension_n(dx, dz, rest, self._g)
                if tension > 0.0:
                    r = math.sqrt(dx * dx + dz * dz)
                    fx += tension * dx / r
                    fz += tension * dz / r
            elif self._state == gm.MISSED and x > self.fist_x:
                fx -= self._g.missed_drag_n
        if self._gap < 0.0:
            push = self._skin_k * -self._gap
            fz += push
            vx = self.robot.velocity()[0]
            if vx > 1e-4:
                fx -= self._skin_mu * push
            elif vx < -1e-4:
                fx += self._skin_mu * push
        return fx, fy, fz

    def sensor_wrench(self, t: float) -> tuple[float, float, float, float, float, float]:
        """Force (N) and torque (N·m) at the F/T sensor, robot frame, before bias and noise."""
        lock = self._lock  # acquire/release, not `with` (see _lock)
        lock.acquire()
        try:
            if t - self._t >= MIN_STEP_S:
                self._advance(t)
            if self._garment is None and not self._gap < 0.0:  # nothing on the tool (fast)
                fx = fy = fz = 0.0  # what _interaction() gives then (no force to record)
            else:
                fx, fy, fz = self._interaction()
                mag = math.sqrt(fx * fx + fy * fy + fz * fz)
                if mag > self._max_force:
                    self._max_force = mag
            # torques about the sensor: garment forces act at the gripper, contact at
            # the plate; one lever arm (the gripper's) is close enough for both.
            tx = self._lever * fy
            ty = -self._lever * fx
            ax, ay, az = self.robot.acceleration()
            held = self._g.held_weight_n if self._garment is not None else 0.0
            m = self._tool_mass
            return fx - m * ax, fy - m * ay, fz - m * (G + az) - held, tx, ty, 0.0
        finally:
            lock.release()

    # ---- device-facing queries ------------------------------------------------------

    def sensing_gap(self, t: float) -> float:
        """The capacitive plate's dielectric-weighted gap to the skin (m)."""
        lock = self._lock
        lock.acquire()
        try:
            if t - self._t >= MIN_STEP_S:
                self._advance(t)
            gap = self._gap
            # effective_gap(), inlined: the air gap plus the clothing's dielectric share
            return (gap if gap > 0.0 else 0.0) + self._thickness / self._eps_r
        finally:
            lock.release()

    def command(self, t: float, x: float, y: float, z: float) -> None:
        lock = self._lock
        lock.acquire()
        try:
            if t - self._t >= MIN_STEP_S:  # (else the same instant: _advance's own test)
                self._advance(t)
            self.robot.set_target(x, y, z)
        finally:
            lock.release()

    def halt(self, t: float) -> None:
        with self._lock:
            self._advance(t)
            self.robot.halt()

    def ee_position(self, t: float) -> tuple[float, float, float]:
        lock = self._lock
        lock.acquire()
        try:
            if t - self._t >= MIN_STEP_S:
                self._advance(t)
            return self.robot.position()
        finally:
            lock.release()

    # ---- ground truth -------------------------------------------------------------

    def truth(self) -> dict[str, float | str]:
        """The true state now: distances (m), heights (m), forces (N), garment state."""
        with self._lock:
            self._advance(self.clock.now())
            x, y, z = self.robot.position()
            s = x - self.fist_x
            # under the plate centre; beyond either end of the arm, at that end
            s = min(max(s, 0.0), self.arm.end)
            height = self.arm.height(s, self._hand) - self._drop
            fx, fy, fz = self._interaction()
            q = _TQ  # round(v * q) / q: v to TRUTH_DECIMALS decimals
            return {
                "t": self._t,
                "distance_m": round(self._gap * q) / q,
                "plate_x_m": round(x * q) / q,
                "plate_y_m": round(y * q) / q,
                "plate_z_m": round(z * q) / q,
                "arm_height_m": round((self.fist_top + height) * q) / q,
                "hand_offset_m": round(self._hand * q) / q,
                "fist_top_m": round((self.fist_top + self._hand - self._drop) * q) / q,
                "garment_state": "none" if self._garment is None else self._state,
                "sleeve_progress_m": round(self._progress * q) / q,
                "fx": round(fx * q) / q,
                "fy": round(fy * q) / q,
                "fz": round(fz * q) / q,
            }
