"""A small closed-loop harness that drives the sim rig the way the engine does.

It mirrors the engine contract of the sim brief (not the engine's code): move to
the baseline pose through ≤ 2 cm / ≤ 10 cm/s steps, take the capacitive baseline
(mean of 50 frames) and the F/T tare there, descend to the start height, then at
10 Hz step +0.5 cm in x with the real control law (``trialrunner.engine.control``) on
the real distance estimate until x has covered lead-in + arm length; a force
stop halts the robot on the F/T sample where |tared F| > 10 N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from trialrunner.clock import SimClock
from trialrunner.engine.control import Baseline, make_law
from trialrunner.engine.params import ControllerParams, SensorModel
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.inputs.rig import Workcell
from trialrunner.safety.limits import SafetyLimits
from trialrunner.sim.devices import (
    SimCapacitiveSensor,
    SimContext,
    SimForceTorqueSensor,
    SimRobot,
)
from trialrunner.sim.participants import SimParticipant, sample_participant
from trialrunner.sim.world import SimWorld, TrialTruth
from trialrunner.types import CapacitanceFrame, ForceSample, Pose

REPO = Path(__file__).resolve().parents[2]
CM = 0.01


def load_protocol() -> Protocol:
    text = (REPO / "protocols" / "erickson2018-dressing.yaml").read_text()
    return Protocol.model_validate(yaml.safe_load(text))


@dataclass
class TrialResult:
    trial: PlannedTrial
    truth: TrialTruth
    force_stopped: bool
    peak_tared_force_n: float
    d_est_m: list[float] = field(default_factory=list)  # per control step, after settling
    contacts: list[tuple[float, float, float]] = field(default_factory=list)  # start, end, peak N
    start_z_error_m: float = 0.0  # largest dip below the commanded height (open loop)


class Rig:
    """SimClock + world + the three sim devices for one participant."""

    def __init__(self, participant: SimParticipant, protocol: Protocol, seed: int) -> None:
        self.protocol = protocol
        self.clock = SimClock()
        self.workcell = Workcell()
        self.world = SimWorld(
            self.clock, participant, self.workcell, seed, protocol.garments, protocol.clothing
        )
        ctx = SimContext(self.clock, self.world)
        self.robot = SimRobot("robot", {}, ctx)
        self.cap = SimCapacitiveSensor("cap", {"rate_hz": 100}, ctx)
        self.ft = SimForceTorqueSensor("ft", {"rate_hz": 100}, ctx)
        self.frame: CapacitanceFrame | None = None
        self.force: ForceSample | None = None
        self.tare = (0.0, 0.0, 0.0)
        self.limit = math.inf
        self.stopped = False
        self.peak = 0.0
        self.cap.subscribe(self._on_frame)
        self.ft.subscribe(self._on_force)
        self.frames: list[CapacitanceFrame] = []
        self.collect = False
        for d in (self.robot, self.cap, self.ft):
            d.open()

    def close(self) -> None:
        for d in (self.robot, self.cap, self.ft):
            d.close()

    def _on_frame(self, f: CapacitanceFrame) -> None:
        self.frame = f
        if self.collect:
            self.frames.append(f)

    def _on_force(self, s: ForceSample) -> None:
        self.force = s
        fx, fy, fz = (s.force[i] - self.tare[i] for i in range(3))
        mag = math.sqrt(fx * fx + fy * fy + fz * fz)
        self.peak = max(self.peak, mag)
        if mag > self.limit and not self.stopped:
            self.robot.halt()  # on the very sample, as the safety monitor does
            self.stopped = True

    def sleep(self, dt: float) -> None:
        self.clock.sleep_until(self.clock.now() + dt)

    def move_gated(self, x: float, y: float, z: float, speed: float = 0.10) -> None:
        """Straight-line move in 10 Hz steps of ≤ speed/10 and ≤ 2 cm in z."""
        p = self.robot.pose().position
        dist = math.dist(p, (x, y, z))
        n = max(1, math.ceil(dist / (speed * 0.1)), math.ceil(abs(z - p[2]) / 0.02))
        for i in range(1, n + 1):
            f = i / n
            target = (p[0] + f * (x - p[0]), p[1] + f * (y - p[1]), p[2] + f * (z - p[2]))
            if self.stopped:
                return
            self.robot.move_to(Pose(target))
            self.sleep(0.1)
        self.sleep(0.5)

    def baseline_and_tare(self, n: int) -> Baseline:
        b = Baseline(n)
        sums = [0.0, 0.0, 0.0]
        count = 0
        while True:
            self.sleep(0.01)
            assert self.frame is not None and self.force is not None
            done = b.add(self.frame.raw_counts)
            for i in range(3):
                sums[i] += self.force.force[i]
            count += 1
            if done:
                break
        self.tare = (sums[0] / count, sums[1] / count, sums[2] / count)
        return b


def run_trial(rig: Rig, trial: PlannedTrial, seed: int) -> TrialResult:
    world, wc = rig.world, rig.workcell
    model = SensorModel.from_spec(trial.sensor_model)
    ctrl = ControllerParams.from_spec(trial.controller)
    limits = SafetyLimits.from_spec(trial.safety)
    fx0 = world.fist_x - wc.lead_in_cm * CM
    y0 = world.fist_y
    top = world.fist_top
    world.begin_trial(trial, seed)
    rig.stopped, rig.limit, rig.peak = False, math.inf, 0.0
    rig.move_gated(fx0, y0, top + wc.clearance_cm * CM)
    baseline = rig.baseline_and_tare(model.baseline_samples)
    rig.limit = limits.force_limit_n
    rig.peak = 0.0
    z0 = top + trial.start_height_cm * CM
    rig.move_gated(fx0, y0, z0)
    law = make_law(trial.law or "fixed_height", ctrl)
    x, z = fx0, z0
    x_end = fx0 + (wc.lead_in_cm + world.participant.entry.arm_length_cm) * CM
    t_start = rig.clock.now()
    result_d: list[float] = []
    contacts: list[tuple[float, float, float]] = []
    in_contact: list[float] | None = None
    dip = 0.0
    while x < x_end - 1e-9 and not rig.stopped:
        rig.sleep(ctrl.period_s)
        assert rig.frame is not None
        dc = baseline.delta_c(rig.frame.raw_counts)
        d = model.distance_m(dc)
        now = rig.clock.now()
        if now - t_start >= ctrl.settling_s:
            result_d.append(d)
        if dc >= model.contact_delta_c:
            if in_contact is None:
                in_contact = [now, now, rig.peak]
            in_contact[1] = now
        elif in_contact is not None:
            contacts.append((in_contact[0], in_contact[1], in_contact[2]))
            in_contact = None
        if trial.law == "fixed_height" and now - t_start < 3.0:
            dip = max(dip, z - rig.robot.pose().z)
        step = law.step(d)
        x += step.dx_m
        dz = max(-limits.max_z_step_m, min(limits.max_z_step_m, step.dz_m))
        z += dz
        if rig.stopped:
            break
        rig.robot.move_to(Pose((x, y0, z)))
    if in_contact is not None:
        contacts.append((in_contact[0], in_contact[1], in_contact[2]))
    rig.robot.halt()
    truth = world.end_trial()
    peak = rig.peak
    stopped = rig.stopped
    rig.stopped, rig.limit = False, math.inf
    p = rig.robot.pose().position
    rig.move_gated(p[0], p[1], top + wc.clearance_cm * CM)
    return TrialResult(trial, truth, stopped, peak, result_d, contacts, dip)


def run_session(
    number: int, seed: int, blocks: set[str] | None = None, max_repetition: int = 100
) -> list[TrialResult]:
    """The planned session's trials (calibration aside), optionally only some blocks
    and the first ``max_repetition`` repetitions of each cell."""
    protocol = load_protocol()
    participant = sample_participant(number, seed)
    plan = plan_session(protocol, participant.entry.id, number, seed)
    rig = Rig(participant, protocol, seed)
    try:
        out = []
        for trial in plan.trials:
            if trial.kind == "calibration" or (blocks is not None and trial.block not in blocks):
                continue
            if trial.repetition > max_repetition:
                continue
            out.append(run_trial(rig, trial, seed * 1000 + trial.index))
        return out
    finally:
        rig.close()


def tracking_error_m(result: TrialResult, d_desired_m: float = 0.05) -> float:
    """Mean |estimated distance − desired| over the trial after settling."""
    d = result.d_est_m
    return sum(abs(v - d_desired_m) for v in d) / len(d)


def in_band_fraction(result: TrialResult, lo: float = 0.04, hi: float = 0.06) -> float:
    d = result.d_est_m
    return sum(1 for v in d if lo <= v <= hi) / len(d)
