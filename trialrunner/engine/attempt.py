"""One attempt of a planned trial, start to stop.

Dressing trials (practice, trial, demo):
  1. the scene is set (garment on, participant in posture);
  2. transit (through the gate, at the rig's speed) to the baseline pose: above the
     start point at the rig's clearance height, where nothing is in sensing range;
  3. take the capacitive baseline (mean of ``baseline_samples`` frames) and the F/T
     tare over the same window;
  4. descend to the start pose: ``start_height_cm`` above the top of the fist,
     ``lead_in_cm`` before it along the arm;
  5. at the controller rate step ``step_along_arm`` in x and, for the capacitive
     method, dz from the PD law, until x has covered lead-in + arm length;
  6. halt, then the outcome question (ground truth in a dry run).
Calibration sweeps: baseline above the location, descend at the sweep speed until
ΔC exceeds the contact threshold, rise ``rise_cm``, descend to contact again.

The loop ticks at ``log_rate_hz`` (the pose is logged every tick, the watchdogs
checked every tick); the control law runs on every k-th tick, k = log rate /
control rate, so the PD gains keep their per-step meaning, and its step is streamed
to the robot interpolated over those k ticks (a servo interface expects a steady
stream of setpoints, not a jump every control period).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

from trialrunner.clock import Clock
from trialrunner.devices.base import CapacitiveSensor, ForceTorqueSensor, RobotAdapter
from trialrunner.engine.control import make_law
from trialrunner.engine.params import ControllerParams, SensorModel
from trialrunner.engine.result import AttemptResult
from trialrunner.engine.scene import Answer, OutcomeSource, Scene
from trialrunner.engine.streams import Streams
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.model import SensorModelSpec, merge
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Workcell
from trialrunner.live.scene import SceneRecorder, safety_message
from trialrunner.recording.base import NullRecorder, Recorder
from trialrunner.recording.topics import DIAGNOSTICS, SAFETY, device_counters, pose_in_frame
from trialrunner.safety import SafetyMonitor
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import CM, ContactEvent, Pose, SafetyStop, StopReason, Vec3, new_tuple

SETTLE_S = 0.3  # let the compliant arm come to rest before a baseline or a start
TRANSIT_SPEED_M_S = 0.15  # moves between trials, near a seated person
TARE_S = 0.25  # F/T samples averaged for the tare before the transit
ARRIVE_TOL_M = 0.003
ARRIVE_TIMEOUT_S = 3.0
BASELINE_TIMEOUT_FACTOR = 4.0  # × the nominal time to collect the baseline frames


@dataclass(frozen=True, slots=True)
class EngineConfig:
    workcell: Workcell
    max_speed_m_s: float
    calibration: SensorModelSpec | None = None  # the rig's fit overrides the protocol's
    log_rate_hz: float = 100.0
    frame_id: str = "base"  # the robot's command frame (a rosbridge rig's frame_id)


class Engine:
    def __init__(
        self,
        clock: Clock,
        robot: RobotAdapter,
        capacitive: CapacitiveSensor,
        force_torque: ForceTorqueSensor,
        monitor: SafetyMonitor,
        config: EngineConfig,
        scene: Scene,
        outcomes: OutcomeSource,
    ) -> None:
        self.clock = clock
        self.robot = robot
        self.capacitive = capacitive
        self.force_torque = force_torque
        self.monitor = monitor
        self.config = config
        self.scene = scene
        self.outcomes = outcomes
        default_model = SensorModel.from_spec(SensorModelSpec())
        self.streams = Streams(monitor, default_model, clock.to_ns)
        capacitive.subscribe(self.streams.on_capacitance)
        capacitive.subscribe_errors(self.streams.on_capacitance_error)
        force_torque.subscribe(self.streams.on_ft)
        force_torque.subscribe_errors(self.streams.on_ft_error)
        monitor.add_listener(self._on_stop)
        self._t = 0.0
        self._dt = 1.0 / config.log_rate_hz
        self._tool = config.workcell.tool_orientation_xyzw  # every setpoint carries it
        self._cmd: Pose | None = None
        self._tick_pose = Pose((math.nan, math.nan, math.nan))  # the pose the last tick read
        self.phase = "idle"
        self._interrupts: set[str] = set()  # the details of interrupt(): the session's end
        self.on_phase: Callable[[str], None] | None = None

    # ---- operator ------------------------------------------------------------------
    def abort(self, detail: str = "operator halt") -> None:
        """Halt now (from any thread); the attempt ends as aborted."""
        self.monitor.trip(StopReason.OPERATOR, self.clock.now(), detail)

    def interrupt(self, detail: str) -> None:
        """Halt now (from any thread): the session is being interrupted (Ctrl-C, a
        hang-up). The attempt this stop ends is ``interrupted``, as one a crash cut
        off: no result (run again without using up ``max_attempts``, counted by no
        stopping rule, no answers asked for it); an earlier stop keeps its own outcome."""
        self._interrupts.add(detail)
        self.abort(detail)

    def publish_safety(self, state: str = "idle") -> None:
        """Record the safety state now (between attempts: after a stop is cleared)."""
        self.streams.write(SAFETY, self.clock.now(), safety_message(self.monitor, state))

    # ---- one attempt --------------------------------------------------------------------
    def run_attempt(
        self, trial: PlannedTrial, attempt: int, participant: Participant, recorder: Recorder
    ) -> AttemptResult:
        """One attempt under the trial's safety limits; afterwards (also on an error)
        the monitor holds the session's limits again, never this trial's."""
        try:
            return self._one_attempt(trial, attempt, participant, recorder)
        finally:
            self.monitor.release_limits()

    def _one_attempt(
        self, trial: PlannedTrial, attempt: int, participant: Participant, recorder: Recorder
    ) -> AttemptResult:
        model = SensorModel.from_spec(merge(trial.sensor_model, self.config.calibration))
        self.monitor.configure(SafetyLimits.from_spec(trial.safety))
        self.monitor.set_origin(None)
        # the 3D scene and the /safety state, derived from what the attempt records
        # (nothing to derive them for when nothing records: a campaign's journal-only run)
        if type(recorder) is not NullRecorder:
            recorder = SceneRecorder(
                recorder, self.monitor, self.config.workcell, participant, self.clock.to_ns
            )
        self.streams.begin(recorder, model)
        self._t = self.clock.now()
        started = self._t
        self._write_marker("start", trial, attempt)
        self._write_counters("start")
        self.monitor.watch(ft=True, capacitance=True)
        self._cmd = None
        self._tracking = _Tracking(0.0, self._t)
        w = self.config.workcell
        clear_z = w.fist_top_m(participant.fist_height_cm) + w.clearance_cm * CM
        # A robot left low by a stopped attempt rises clear before the scene changes.
        ready = self._retreat(clear_z)
        self.scene.begin_trial(trial, attempt)
        x0 = self._safe_x()
        if ready and self._tare_here():
            if trial.kind == "calibration":
                self._run_sweep(trial, participant, model)
            else:
                self._run_dressing(trial, participant)
        self.monitor.halt()
        self._cmd = None  # the arm holds where the halt left it: the retreat starts there
        self.monitor.idle()  # the operator's questions are not a silent control loop
        truth = self.scene.end_trial()
        x1 = self._safe_x()
        if self.monitor.stopped is None:  # a latched stop holds still until it is cleared
            self._retreat(clear_z)
            self.monitor.idle()
        self._set_phase("ended")
        ended = self.clock.now()
        contacts = self.streams.close_contacts(ended)
        stop = self.monitor.stopped
        answer = self._outcome(trial, attempt, stop, truth)
        result = AttemptResult(
            index=trial.index,
            attempt=attempt,
            outcome=answer.outcome,
            stop_reason=StopReason.COMPLETED if stop is None else stop.reason,
            answered_by=answer.answered_by,
            started_t=started,
            ended_t=ended,
            x_covered_m=max(0.0, x1 - x0),
            peak_force_n=self.streams.peak_force_n,
            contacts=contacts,
            tracking_error_mean_m=self._tracking.mean() if trial.law == "capacitive_pd" else None,
            stop=stop,
            truth_outcome=truth,
            note=answer.note,
        )
        self._write_counters("end")
        self._write_marker("end", trial, attempt, result)  # after the answer, in this file
        self.streams.detach()
        return result

    def _outcome(
        self, trial: PlannedTrial, attempt: int, stop: SafetyStop | None, truth: str | None
    ) -> Answer:
        if trial.kind == "calibration":
            return Answer("completed" if stop is None else "fault", "engine")
        if stop is not None and stop.reason is StopReason.OPERATOR:
            cut_off = stop.detail in self._interrupts  # by the session's interruption
            return Answer("interrupted" if cut_off else "aborted", "engine", stop.detail)
        if stop is not None and stop.reason is not StopReason.FORCE_LIMIT:
            return Answer("fault", "engine", stop.detail)
        suggestion = "caught" if stop is not None else None
        return self.outcomes.ask(trial, attempt, suggestion, truth)

    # ---- dressing --------------------------------------------------------------------
    def _run_dressing(self, trial: PlannedTrial, participant: Participant) -> None:
        w = self.config.workcell
        fist_x, fist_y = w.fist_x_cm * CM, w.fist_y_cm * CM
        fist_z = w.fist_top_m(participant.fist_height_cm)
        # /2 trial parameters: a sideways start offset and a pull that may end short of
        # the shoulder (a /1 trial has offset 0 and pulls the whole arm).
        y0 = fist_y + trial.lateral_offset_cm * CM
        start = Pose((fist_x - w.lead_in_cm * CM, y0, fist_z + trial.start_height_cm * CM))
        above = Pose((start.x, start.y, fist_z + w.clearance_cm * CM))
        if not self._prepare(above, start):
            return
        params = ControllerParams.from_spec(trial.controller)
        pull_cm = participant.arm_length_cm  # never past the shoulder, whatever is asked
        if trial.pull_end_cm is not None:
            pull_cm = min(pull_cm, trial.pull_end_cm)
        self._control_loop(trial, params, start, (w.lead_in_cm + pull_cm) * CM)

    def _prepare(self, above: Pose, start: Pose) -> bool:
        """Transit above the start, baseline and tare there, descend to the start pose."""
        self._set_phase("transit")
        if not self._travel(above):
            return False
        self.monitor.set_origin(start)
        if not self._hold(SETTLE_S):
            return False
        self._set_phase("baseline")
        if not self._take_baseline():
            return False
        self._set_phase("approach")
        return self._travel(start) and self._hold(SETTLE_S)

    def _control_loop(
        self, trial: PlannedTrial, params: ControllerParams, start: Pose, length_m: float
    ) -> None:
        self._set_phase("running")
        if trial.law is None:
            raise ValueError(f"trial {trial.index} has no control law")
        law = make_law(trial.law, params)
        k = max(1, round(self.config.log_rate_hz / params.rate_hz))
        dt = params.period_s / k
        self._tracking = _Tracking(params.settling_s, self._t)
        x_end = start.x + length_m
        cmd = origin = goal = self._cmd or start
        tick = 0
        while cmd.position[0] < x_end - 1e-9:  # (cmd.x: a property, every tick)
            if tick % k == 0:
                d = self.streams.live.distance_m
                step = law.step(d)
                # Continue from what the gate sent, not from what was asked: a clamped
                # step must not wind up into the next one.
                origin = cmd
                goal = cmd.moved(dx=min(step.dx_m, x_end - cmd.x), dz=step.dz_m)
                self._tracking.add(self._t, step.error_m)
                self.streams.write(
                    "/controller",
                    self._t,
                    {
                        "d_desired_m": params.d_desired_m,
                        "d_measured_m": d,
                        "error_m": step.error_m,
                        "dz_m": step.dz_m,
                        "x_m": goal.x,
                        "z_m": goal.z,
                    },
                )
                self._write_truth()
            # A servo expects a steady stream: the control step is streamed at the log
            # rate, interpolated over its k ticks, every setpoint through the gate.
            f = (tick % k + 1) / k
            o, g = origin.position, goal.position
            target = _new_pose(((o[0] + f * (g[0] - o[0]), o[1] + f * (g[1] - o[1]),
                                 o[2] + f * (g[2] - o[2])), _IDENTITY))  # fmt: skip
            if not self._send(target, "controller"):
                return
            cmd = self._cmd or target
            tick += 1
            if not self._tick(dt):
                return
        self._hold(SETTLE_S)

    # ---- calibration sweep ---------------------------------------------------------------
    def _run_sweep(self, trial: PlannedTrial, participant: Participant, model: SensorModel) -> None:
        sweep = trial.sweep
        assert sweep is not None and trial.location_cm is not None
        w = self.config.workcell
        x = w.fist_x_cm * CM + trial.location_cm * CM
        fist_z = w.fist_top_m(participant.fist_height_cm)
        start = Pose((x, w.fist_y_cm * CM, fist_z + sweep.start_height_cm * CM))
        above = Pose((x, start.y, fist_z + w.clearance_cm * CM))
        if not self._prepare(above, start):
            return
        speed = sweep.speed_cm_s * CM
        floor = start.z - (sweep.start_height_cm + sweep.rise_cm) * CM
        self._set_phase("sweep-down")
        if not self._descend_to_contact(speed, floor, sweep.contact_delta_c_counts):
            return
        contact = self._cmd or start
        self.streams.event(self._t, 2, "sweep.contact", f"contact at z = {contact.z:.4f} m")
        self._set_phase("sweep-up")
        if not self._travel(contact.moved(dz=sweep.rise_cm * CM), speed):
            return
        self._set_phase("sweep-down")
        self._descend_to_contact(speed, floor, sweep.contact_delta_c_counts)

    def _descend_to_contact(self, speed: float, floor_z: float, threshold: float) -> bool:
        cmd = self._cmd or self._safe_pose()
        while True:
            dc = self.streams.live.delta_c
            if dc is not None and dc > threshold:
                self.monitor.halt()
                self._cmd = None
                return self._hold(0.0)
            if cmd.z <= floor_z:
                self.monitor.trip(
                    StopReason.WORKSPACE, self._t, "no contact found within the sweep's range"
                )
                return False
            cmd = cmd.moved(dz=-speed * self._dt)
            self._write_truth()
            if not self._send(cmd, "sweep") or not self._tick(self._dt):
                return False

    # ---- motion primitives ----------------------------------------------------------------
    def _travel(self, target: Pose, speed: float | None = None) -> bool:
        """Straight line to ``target`` at ``speed`` (rig maximum by default), rising first
        when the target is higher, so transit never drags anything across the arm."""
        v = speed or min(self.config.max_speed_m_s, TRANSIT_SPEED_M_S)
        pos = self._cmd or self._safe_pose()
        if target.z > pos.z + 1e-6 and (
            abs(target.x - pos.x) > 1e-3 or abs(target.y - pos.y) > 1e-3
        ):
            if not self._line(pos, Pose((pos.x, pos.y, target.z), target.orientation), v):
                return False
            pos = self._cmd or pos
        if not self._line(pos, target, v):
            return False
        return self._arrive(target)

    def _line(self, a: Pose, b: Pose, speed: float) -> bool:
        dx, dy, dz = b.x - a.x, b.y - a.y, b.z - a.z
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        n = max(1, math.ceil(length / (speed * self._dt)))
        ax, ay, az = a.position
        for i in range(1, n + 1):
            f = i / n
            p = _new_pose(((ax + f * dx, ay + f * dy, az + f * dz), b.orientation))
            if not self._send(p, "transit") or not self._tick(self._dt):
                return False
        return True

    def _retreat(self, clear_z: float) -> bool:
        """Rise straight up to the clearance height (no-op when already there)."""
        pose = self._safe_pose()
        if self.monitor.stopped is not None or pose.z >= clear_z - ARRIVE_TOL_M:
            return self.monitor.stopped is None
        self._set_phase("retreat")
        return self._travel(Pose((pose.x, pose.y, clear_z), pose.orientation))

    def _arrive(self, target: Pose) -> bool:
        deadline = self._t + ARRIVE_TIMEOUT_S
        p = self._safe_pose()
        while self._t < deadline:
            if math.dist(p.position, target.position) < ARRIVE_TOL_M:
                return True
            if not self._tick(self._dt):
                return False
            p = self._tick_pose  # read by the tick, at this same instant
        return True  # a compliant arm may sag: the start error is part of the record

    def _hold(self, seconds: float) -> bool:
        end = self._t + seconds
        while self._t < end - 1e-9:
            if not self._tick(self._dt):
                return False
        return self.monitor.stopped is None

    def _tare_here(self) -> bool:
        """Tare the F/T where the robot stands before it moves: the sensor's offset
        (several N on a real sensor) must not count as force during the transit."""
        self._set_phase("tare")
        self.streams.start_tare()
        if not self._hold(TARE_S):
            return False
        if self.streams.tare_samples() == 0:
            self.monitor.trip(StopReason.STALE_FT, self._t, "no F/T samples to tare with")
            return False
        self.streams.finish_tare()
        self.streams.peak_force_n = 0.0  # the peak counts from the first tared sample
        return True

    def _take_baseline(self) -> bool:
        samples = self.streams.model.baseline_samples
        self.streams.start_baseline(samples)
        rate = max(self.capacitive.nominal_rate_hz, 1.0)
        deadline = self._t + BASELINE_TIMEOUT_FACTOR * samples / rate + 1.0
        while not self.streams.baseline_done():
            if self._t > deadline:
                self.monitor.trip(
                    StopReason.STALE_CAPACITANCE, self._t, "baseline frames did not arrive"
                )
                return False
            if not self._tick(self._dt):
                return False
        force, _ = self.streams.finish_tare()
        base = self.streams.baseline.value if self.streams.baseline else None
        self.streams.event(
            self._t,
            2,
            "baseline",
            f"baseline {base:.2f} counts; tare F = ({force[0]:.2f}, {force[1]:.2f}, "
            f"{force[2]:.2f}) N",
        )
        return True

    def _send(self, target: Pose, source: str) -> bool:
        # every setpoint carries the rig's tool orientation: never the measured one,
        # never the identity by default (a tool pointing down must stay pointing down)
        target = _new_pose((target.position, self._tool))  # Pose(position, tool), cheaply
        result = self.monitor.command(target)
        if result.sent is None:
            return False
        self._cmd = result.sent
        if not self.streams.recording:
            return True
        p = result.sent.position
        self.streams.write(
            "/command",
            self._t,
            {"x": p[0], "y": p[1], "z": p[2], "source": source, "clamped": result.clamped},
        )
        return True

    def _tick(self, dt: float) -> bool:
        """Advance the session clock one tick: watchdogs, then the pose record."""
        clock, monitor = self.clock, self.monitor
        t = self._t = next_tick(self._t, dt)
        clock.sleep_until(t)
        now = clock.now()
        if now > t:  # max(t, now): a blocking call overran the tick
            t = self._t = now
        monitor.heartbeat()
        monitor.check_watchdogs(t)
        # nothing to log the pose to: only what the following check needs
        p = self._tick_pose = self._log_pose() if self.streams.recording else self._safe_pose()
        monitor.check_following(p, t)
        return monitor.stopped is None

    def _log_pose(self) -> Pose:
        p = self._safe_pose()
        if not self.streams.recording:
            return p
        msg = pose_in_frame(
            self.clock.to_ns(self._t), *p.position, *p.orientation, self.config.frame_id
        )
        self.streams.write("/ee_pose", self._t, msg)
        return p

    def _safe_pose(self) -> Pose:
        try:
            return self.robot.pose()
        except Exception as exc:  # an adapter that cannot report its pose is a fault
            self.monitor.robot_failed(exc, self._t, "pose()")
            return self._cmd or Pose((math.nan, math.nan, math.nan))

    def _safe_x(self) -> float:
        x = self._safe_pose().x
        return 0.0 if math.isnan(x) else x

    def _write_truth(self) -> None:
        if not self.streams.recording:  # nothing records it: do not build it
            self.scene.settle()
            return
        truth = self.scene.truth()
        if truth is not None:
            self.streams.write("/sim/truth", self._t, truth)

    def _write_counters(self, marker: str) -> None:
        devices = {"robot": self.robot, "capacitive": self.capacitive,
                   "force_torque": self.force_torque}  # fmt: skip
        counters = {role: d.counters() for role, d in devices.items()}
        self.streams.write(DIAGNOSTICS, self.clock.now(), device_counters(marker, counters))

    def _write_marker(
        self, marker: str, trial: PlannedTrial, attempt: int, result: AttemptResult | None = None
    ) -> None:
        msg: dict[str, object] = {
            "marker": marker,
            "index": trial.index,
            "attempt": attempt,
            "spec": trial.spec(),
            "outcome": None if result is None else result.outcome,
            "stop_reason": None if result is None else str(result.stop_reason),
            "answered_by": None if result is None else result.answered_by,
        }
        if result is not None:
            msg["result"] = result.to_json()
            msg["contacts"] = [_contact_json(c) for c in result.contacts]
        self.streams.write("/trial", self.clock.now(), msg)

    def _on_stop(self, stop: SafetyStop) -> None:
        level = 3 if stop.reason is StopReason.OPERATOR else 4
        self.streams.event(stop.t, level, f"safety.{stop.reason}", stop.detail)

    def _set_phase(self, phase: str) -> None:
        self.phase = phase
        if self.on_phase is not None:
            self.on_phase(phase)

    _tracking: _Tracking


class _Tracking:
    """In-engine tracking error for the operator's display (analysis recomputes)."""

    def __init__(self, settling_s: float, t0: float) -> None:
        self._from = t0 + settling_s
        self._sum = 0.0
        self._n = 0

    def add(self, t: float, error: float | None) -> None:
        if error is not None and t >= self._from - 1e-9:  # float time: keep the boundary step
            self._sum += abs(error)
            self._n += 1

    def mean(self) -> float | None:
        return self._sum / self._n if self._n else None


# Pose(position, orientation), cheaply (``types.new_tuple``): the setpoint every tick sends
_Fields = tuple[Vec3, tuple[float, float, float, float]]
_new_pose: Callable[[_Fields], Pose] = partial(new_tuple, Pose)
_IDENTITY = Pose._field_defaults["orientation"]  # Pose((x, y, z))'s orientation


def next_tick(t: float, dt: float) -> float:
    """``t + dt`` on the nanosecond grid. Log times and stamps are whole nanoseconds,
    and a plain float sum of ticks drifts off that grid over a session (by a
    nanosecond after some 70,000 ticks of the paper's study: ``…849999999`` ns stamps,
    and a tick then sorts before the sensor samples of its own instant).

    Computed as ``round(x * 1e9) / 1e9`` when ``x * 1e9`` is within a quarter of a
    nanosecond of its integer (every tick: ``t`` is on the grid): then ``round(x, 9)``
    rounds to that same integer, and both return the float nearest n·10⁻⁹, at half
    the cost; anywhere near a half nanosecond ``round(x, 9)`` decides."""
    x = t + dt
    if -_EXACT_S < x < _EXACT_S:  # (not NaN nor infinite)
        ns = x * 1e9
        n = round(ns)
        if abs(ns - n) < 0.25:
            return n / 1e9
    return round(x, 9)


# Below 1e6 s (1e15 ns < 2**50): x * 1e9 is off the exact product by at most 1/8 ns,
# so within 1/4 of n it is exactly within 3/8, and n is the nearest integer either way
# (and exact as a float, so n / 1e9 is one correct rounding).
_EXACT_S = 1e6


def _contact_json(c: ContactEvent) -> dict[str, float]:
    return {"start_t": c.start_t, "end_t": c.end_t, "duration_s": c.duration_s,
            "peak_force_n": c.peak_force_n}  # fmt: skip
