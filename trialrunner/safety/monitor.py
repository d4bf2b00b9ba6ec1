"""The safety monitor: the only path to the robot, and the force stop on the data path.

Every motion command goes through ``SafetyMonitor.command`` (the gate): it is
refused while a stop is latched; its orientation must be the rig's tool
orientation (within ``max_tool_tilt_deg``, turning no faster than the angular-rate
bound, and the robot's measured orientation must agree before the first command);
it is clamped to the speed and per-step limits, checked against the rig's box and
the trial's workspace, and only then passed to the adapter. Every force/torque
sample goes through ``on_ft`` the moment it arrives (in the reader's thread on real
hardware): if the tared |F| exceeds the limit the robot is halted *in that call*,
the stop latches, and only an acknowledgement clears it (``acknowledge``, called
by ``session.Session.acknowledge``). Frozen and stale data, sensor and robot
faults, following error, a silent control loop and recorder failures trip the same
latch.

Threading: a stop is decided and latched *before* the halt is requested, under the
same short lock (``_trip_lock``) at which the gate admits a setpoint: a setpoint
admitted at all was admitted before the stop's decision (``decided_t``), and none
is admitted from that instant until the acknowledgement. ``trip`` never waits for
the gate's command lock and never waits for the halt itself (``halt.py``: on real
time a halter thread runs it, bounded and escalated), so a force stop cannot queue
behind a slow command and a hanging halt cannot block a sensor thread. The halter
waits for a setpoint already admitted to be handed to the adapter (a publish takes
microseconds; up to ``SEND_WAIT_S`` from its admission, so a ``move_to`` blocked for
longer delays no halt), so the halt reaches the robot after it; a send that outlasts
the wait is followed by a second halt, so the halt always wins.
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from trialrunner.clock import Clock
from trialrunner.devices.base import RobotAdapter, RobotConnectionError, RobotFault
from trialrunner.safety.envelope import Envelope, Quat, angle_between
from trialrunner.safety.frozen import FrozenRun
from trialrunner.safety.halt import Halter, InlineHalter, ThreadedHalter
from trialrunner.safety.limits import SafetyLimits, Workspace
from trialrunner.types import (
    CapacitanceFrame,
    ForceSample,
    Pose,
    SafetyStop,
    StopReason,
    Vec3,
    new_tuple,
)

log = logging.getLogger(__name__)
StopListener = Callable[[SafetyStop], None]
MIN_STEP_S, MAX_STEP_S = 0.01, 0.2
SEND_WAIT_S = 0.1  # a send admitted less than this long ago is waited for by the halt
# The watchdog thread runs every 5 ms: silent for 10 periods, this process was not
# scheduled (an overloaded machine), so data it did not read is not the device's fault.
HOST_STALL_S = 0.05
STALL_SHARE = 0.5  # a gap explains missing data it covers at least half of
STATE_RATE_WINDOW_S = 1.0  # the robot's state rate is counted over this window
CLOCK_SLACK_S = 0.05  # a state stamped this far ahead of the session clock is not on it


def ahead_of_clock(stamped: float, now: float) -> str:
    return (
        f"the robot adapter's state_time() is {stamped - now:.3f} s ahead of the session "
        "clock: it must be on the session clock (the context's), not time.monotonic()"
    )


class Tared(NamedTuple):  # one per force sample
    force: Vec3
    torque: Vec3
    magnitude_n: float


class GateResult(NamedTuple):  # one per setpoint
    """What the gate sent (None if refused), whether it was clamped, and when it was
    admitted (session clock; None if refused)."""

    sent: Pose | None
    clamped: bool
    t: float | None = None


@dataclass(frozen=True, slots=True)
class WatchdogLimits:
    """The rig's ``watchdogs`` section, in the monitor's units (see ``rig.Watchdogs``)."""

    frozen_ft_samples: int = 25
    frozen_capacitance_frames: int = 180
    stale_robot_state_s: float = 0.5
    control_overrun_s: float = 0.25
    halt_timeout_s: float = 0.2
    halt_retries: int = 2
    min_robot_state_hz: float = 20.0

    @classmethod
    def from_rig(cls, rig: object) -> WatchdogLimits:
        from trialrunner.inputs.rig import Rig

        assert isinstance(rig, Rig)
        w = rig.watchdogs
        return cls(
            frozen_ft_samples=w.frozen_ft_samples,
            frozen_capacitance_frames=w.frozen_capacitance_frames,
            stale_robot_state_s=w.stale_robot_state_s,
            control_overrun_s=w.control_overrun_s,
            halt_timeout_s=w.halt_timeout_s,
            halt_retries=w.halt_retries,
            min_robot_state_hz=w.min_robot_state_hz,
        )


class SafetyMonitor:
    def __init__(
        self,
        robot: RobotAdapter,
        limits: SafetyLimits,
        clock: Clock,
        *,
        max_speed_m_s: float,
        envelope: Envelope | None = None,
        watchdogs: WatchdogLimits | None = None,
        threaded_halt: bool = False,
        on_stop: StopListener | None = None,
        max_force_n: float = math.inf,
    ) -> None:
        if not max_force_n > 0:
            raise ValueError(f"the rig's hard force maximum must be positive, not {max_force_n}")
        self._robot = robot
        self._clock = clock
        self.max_force_n = max_force_n  # the rig's hard maximum: no limit set here exceeds it
        self.session_limits = limits  # between attempts, whatever the last trial asked
        self.limits = limits
        self._force_limit_n = min(limits.force_limit_n, max_force_n)
        self.max_speed_m_s = max_speed_m_s  # the rig's hard maximum
        self.envelope = envelope or Envelope()
        self.watchdogs = watchdogs or WatchdogLimits()
        wd = self.watchdogs
        self.halter: Halter = (
            ThreadedHalter(robot, wd.halt_retries, self._halt_failed, wd.halt_timeout_s)
            if threaded_halt
            else InlineHalter(robot, wd.halt_retries, self._halt_failed)
        )
        self.halter.before_halt = self._wait_for_send
        self._last_command_t: float | None = None
        self._listeners: list[StopListener] = [on_stop] if on_stop else []
        self._stop: SafetyStop | None = None
        self._trip_lock = threading.Lock()  # the latch and the gate's admission; never the halt
        self._send_done = threading.Condition(self._trip_lock)
        self._sending: int | None = None  # thread handing an admitted setpoint to the adapter
        self._halts_waiting = 0  # halts waiting for that send (``_wait_for_send``)
        self._late_send = False  # a halt stopped waiting for that send: halt again after it
        self._send_started = 0.0  # monotonic time that send was admitted
        self._command_lock = threading.Lock()
        self._bias_f: Vec3 = (0.0, 0.0, 0.0)
        self._bias_t: Vec3 = (0.0, 0.0, 0.0)
        self._bias_known = False  # no tare yet: forces count from the first sample
        self._origin: Pose | None = None
        self._last_target: Pose | None = None
        self._last_ft_t: float | None = None
        self._last_cap_t: float | None = None
        self._watch_ft = False
        self._watch_cap = False
        self._frozen_ft = FrozenRun(wd.frozen_ft_samples)
        self._frozen_cap = FrozenRun(wd.frozen_capacitance_frames)
        self._error_since: float | None = None  # following error over the bound since
        self._beat: float | None = None  # monotonic time of the control loop's last tick
        self._liveness_clock: Callable[[], float] = time.monotonic
        self._sched_t: float | None = None  # session time the watchdog thread last ran
        self._state_seen: float | None = None  # the robot's last state stamp, as seen
        self._state_arrivals: collections.deque[float] = collections.deque()
        self._rate_since: float | None = None  # when the rate's window began
        self._stall: tuple[float, float] | None = None  # the latest gap in its runs
        # an adapter that counts its state arrivals itself (looked up once: every tick)
        self._counted_rate = getattr(robot, "state_rate_hz", None)
        # the last setpoint orientation's angles (``_angles``)
        self._known_angles: tuple[Quat, Envelope, float, float] | None = None

    # ---- configuration -------------------------------------------------
    def add_listener(self, listener: StopListener) -> None:
        self._listeners.append(listener)

    def configure(self, limits: SafetyLimits) -> None:
        """The limits of one attempt (a block may lower the force limit); the force
        limit enforced is never above the rig's hard maximum, whatever was asked."""
        self.limits = limits
        self._force_limit_n = min(limits.force_limit_n, self.max_force_n)

    def release_limits(self) -> None:
        """Back to the session's limits (after an attempt: nothing carries over)."""
        self.configure(self.session_limits)

    @property
    def force_limit_n(self) -> float:
        """The force limit in force now (N)."""
        return self._force_limit_n

    def set_bias(self, force: Vec3, torque: Vec3) -> None:
        """The F/T tare, taken on the host (the sensor has no device bias)."""
        self._bias_f, self._bias_t = force, torque
        self._bias_known = True

    def rebase_force(self) -> None:
        """A tare begins where the arm holds still, clear of the person: until it ends
        (``set_bias``), forces count from its first sample, not from the last tare (a
        gown hung on the tool since is no force on anyone; a push during it still is)."""
        self._bias_known = False

    def set_origin(self, origin: Pose | None) -> None:
        """The trial's workspace applies relative to ``origin`` (its start pose); the
        rig's box applies always."""
        self._origin = origin

    def watch(self, *, ft: bool, capacitance: bool) -> None:
        """Arm the stale-data watchdogs, counting from now."""
        now = self._clock.now()
        if ft and not self._watch_ft:
            self._last_ft_t = max(self._last_ft_t or now, now)
        if capacitance and not self._watch_cap:
            self._last_cap_t = max(self._last_cap_t or now, now)
        self._watch_ft, self._watch_cap = ft, capacitance

    def close(self) -> None:
        self.halter.close()

    def halt_settled(self, timeout_s: float) -> bool:
        """Wait until no halt is in progress (done, or failed and escalated)."""
        return self.halter.settled(timeout_s)

    # ---- state ------------------------------------------------------------
    def now(self) -> float:
        return self._clock.now()

    @property
    def stopped(self) -> SafetyStop | None:
        return self._stop

    @property
    def origin(self) -> Pose | None:
        """The start pose the trial's workspace is relative to (None until set)."""
        return self._origin

    @property
    def halt_errors(self) -> list[Exception]:
        return self.halter.errors

    def acknowledge(self, stop: SafetyStop) -> bool:
        """Clear the latched ``stop``: the only way a stop is ever cleared. Called by
        the session once someone acknowledged it (the operator's key; in a dry run the
        simulated operator). A stale acknowledgement (of another stop) clears nothing."""
        with self._trip_lock:
            if self._stop is not stop:
                return False
            self._stop = None
            self._last_target = None
            self._last_command_t = None
            self._error_since = None
        self._frozen_ft.rearm()  # a sensor still frozen stops again at its next sample
        self._frozen_cap.rearm()
        return True

    # ---- the data path ------------------------------------------------------
    def on_ft(self, sample: ForceSample) -> Tared:
        """Check one force sample as it arrives; halt at once if over the limit."""
        self._last_ft_t = sample.t
        if not self._bias_known:
            self._provisional_bias(sample)
        t, force, torque, status, _ = sample
        (bx, by, bz), (cx, cy, cz) = self._bias_f, self._bias_t
        fx, fy, fz = force
        fx, fy, fz = fx - bx, fy - by, fz - bz
        tx, ty, tz = torque
        f, tq = (fx, fy, fz), (tx - cx, ty - cy, tz - cz)
        mag = math.sqrt(fx * fx + fy * fy + fz * fz)
        limit = self._force_limit_n
        if mag > limit or not math.isfinite(mag):
            self.trip(
                StopReason.FORCE_LIMIT,
                sample.t,
                f"|F| = {mag:.2f} N over the {limit:g} N limit",
                value=mag,
            )
        if status != 0:
            self.trip(StopReason.FT_FAULT, t, f"F/T status word 0x{status:08x}")
        run = self._frozen_ft.see((force, torque))
        if run is not None:
            msg = f"F/T frozen: {run} identical samples in all six channels"
            self.trip(StopReason.FROZEN_FT, t, msg, value=float(run))
        tared: Tared = new_tuple(Tared, (f, tq, mag))
        return tared

    def _provisional_bias(self, sample: ForceSample) -> None:
        """Until the first tare, the first finite sample stands in for it: a sensor's
        untared offset (several N on an ATI Mini45) is no force on anyone. Checked raw,
        it stops every trial of a study whose limit is below the offset (the offset
        can never be tared away), or lets a push along the offset go past the limit."""
        if all(math.isfinite(v) for v in (*sample.force, *sample.torque)):
            self._bias_f, self._bias_t = sample.force, sample.torque
            self._bias_known = True

    def on_capacitance(self, frame: CapacitanceFrame) -> None:
        self._last_cap_t = frame.t
        run = self._frozen_cap.see(frame.raw_counts)
        if run is not None:
            msg = f"capacitance frozen: {run} identical frames ({frame.raw_counts} counts)"
            self.trip(StopReason.FROZEN_CAPACITANCE, frame.t, msg, value=float(run))

    def on_capacitance_time(self, t: float) -> None:
        self._last_cap_t = t

    def check_watchdogs(self, now: float) -> None:
        """Sensor freshness (called every engine tick and by the watchdog thread)."""
        lim = self.limits
        last_ft, last_cap = self._last_ft_t, self._last_cap_t
        if self._watch_ft and last_ft is not None:
            age = now - last_ft
            if age > lim.stale_ft_s:
                msg = f"no F/T sample for {age:.3f} s"
                self.trip_missing(StopReason.STALE_FT, now, msg, age, age)
        if self._watch_cap and last_cap is not None:
            age = now - last_cap
            if age > lim.stale_capacitance_s:
                msg = f"no capacitance frame for {age:.3f} s"
                self.trip_missing(StopReason.STALE_CAPACITANCE, now, msg, age, age)

    # ---- the host itself -------------------------------------------------------------
    def scheduled(self, now: float) -> None:
        """The watchdog thread ran at ``now`` (session clock). A gap since its last run
        longer than ``HOST_STALL_S`` means this process was not scheduled."""
        last, self._sched_t = self._sched_t, now
        if last is not None and now - last > HOST_STALL_S:
            self._stall = (last, now)
            log.warning("this process was not scheduled for %.3f s", now - last)

    def host_stall(
        self, now: float, window_s: float, least_s: float = HOST_STALL_S
    ) -> float | None:
        """How long this process was not scheduled within the last ``window_s``, if at
        least ``least_s`` (None: it ran on time, the gap was too short to explain what
        was missed, or no watchdog thread watches it, as in a dry run)."""
        last = self._sched_t
        if last is None:
            return None
        late = now - last
        if late > HOST_STALL_S:  # the watchdog is late right now
            return late if late >= least_s else None
        stall = self._stall
        if stall is not None and stall[1] >= now - window_s - HOST_STALL_S:
            gap = stall[1] - stall[0]
            return gap if gap >= least_s else None
        return None

    def trip_missing(
        self, reason: StopReason, t: float, detail: str, value: float | None, window_s: float
    ) -> None:
        """Trip a detector of *missing* data (stale, silent, overrun): if this process
        itself was not scheduled for at least half of the ``window_s`` the data was
        missing for, nothing says the device failed: the stop is ``host_stall`` (the
        cause kept in the detail). A shorter gap does not explain it: the device's."""
        gap = self.host_stall(t, window_s, max(HOST_STALL_S, STALL_SHARE * window_s))
        if gap is None:
            self.trip(reason, t, detail, value)
            return
        text = (
            f"this process was not scheduled for {gap:.3f} s: the machine is overloaded "
            f"(close other programs; then {reason}: {detail})"
        )
        self.trip(StopReason.HOST_STALL, t, text, gap)

    def fresh(self, which: str, now: float) -> bool:
        """Whether ``which`` ("ft", "capacitance") delivers data now: recent, not frozen."""
        if which == "ft":
            last, bound, run = self._last_ft_t, self.limits.stale_ft_s, self._frozen_ft
        else:
            last, bound, run = self._last_cap_t, self.limits.stale_capacitance_s, self._frozen_cap
        return last is not None and now - last <= bound and not run.frozen

    # ---- the control loop's liveness and the robot's state ---------------------
    def heartbeat(self) -> None:
        """The control loop ticked (the engine, every tick of an attempt)."""
        self._beat = self._liveness_clock()

    def set_liveness_clock(self, now: Callable[[], float]) -> None:
        """What ``heartbeat`` and ``check_liveness(now_mono)`` measure the loop's
        silence on: real time by default; the session clock where the simulated rig's
        watchdog calls ``check_liveness`` on the simulated clock (``modes/faults.py``)."""
        self._liveness_clock = now

    def idle(self) -> None:
        """The control loop is between attempts: its silence is not an overrun."""
        self._beat = None

    def check_liveness(self, now_mono: float) -> None:
        """Called by the watchdog thread: a silent control loop, a stale robot state."""
        beat, wd = self._beat, self.watchdogs
        if beat is not None and now_mono - beat > wd.control_overrun_s:
            silent = now_mono - beat
            self._beat = None  # one trip per overrun
            self.trip_missing(
                StopReason.CONTROL_OVERRUN,
                self._clock.now(),
                f"the control loop has not ticked for {silent:.3f} s (a blocking command?)",
                silent,
                silent,
            )
        stamped = self._robot.state_time()
        now = self._clock.now()
        rate = self._state_rate(stamped, now)
        if beat is not None and stamped is not None:
            age = now - stamped
            if age < -CLOCK_SLACK_S:  # not on the session clock: it would never look stale
                self.trip(StopReason.ADAPTER_ERROR, now, ahead_of_clock(stamped, now))
            elif age > wd.stale_robot_state_s:
                msg = f"no robot state for {age:.3f} s"
                self.trip_missing(StopReason.ROBOT_CONNECTION, now, msg, age, age)
            elif rate is not None and rate < wd.min_robot_state_hz:
                least = wd.min_robot_state_hz
                msg = (f"the robot's state arrives at {rate:.1f} Hz, below the rig's "
                       f"watchdogs.min_robot_state_hz {least:g}")  # fmt: skip
                window = STATE_RATE_WINDOW_S
                self.trip_missing(StopReason.ROBOT_CONNECTION, now, msg, rate, window)
        self.halter.check(now_mono)

    def _state_rate(self, stamped: float | None, now: float) -> float | None:
        """New robot states per second over the last ``STATE_RATE_WINDOW_S`` (None until
        a whole window was watched, and for adapters that do not stamp their state)."""
        arrivals = self._state_arrivals
        if stamped is None:
            arrivals.clear()
            self._state_seen = self._rate_since = None
            return None
        if self._rate_since is None:
            self._rate_since = now
        if stamped != self._state_seen:
            self._state_seen = stamped
            arrivals.append(now)
        since = now - STATE_RATE_WINDOW_S
        while arrivals and arrivals[0] < since:
            arrivals.popleft()
        if now - self._rate_since < STATE_RATE_WINDOW_S:
            return None
        counted = self._counted_rate
        if counted is not None and callable(counted):  # the adapter counts each arrival itself
            try:
                return float(counted(STATE_RATE_WINDOW_S))
            except TypeError:  # a state_rate_hz() without a window: poll instead
                pass
        return len(arrivals) / STATE_RATE_WINDOW_S

    def check_following(self, measured: Pose, t: float) -> None:
        """Commanded vs measured position (every engine tick): an arm that stops
        following (collision, protective stop, controller off) halts."""
        target = self._last_target
        env = self.envelope
        if target is None or self._stop is not None:
            self._error_since = None
            return
        error = math.dist(measured.position, target.position)
        if error <= env.max_following_error_m:  # NaN (no pose) counts as over
            self._error_since = None
            return
        since = self._error_since
        if since is None:
            self._error_since = t
        elif t - since >= env.following_error_s:
            self.trip(
                StopReason.FOLLOWING_ERROR,
                t,
                f"following error {error * 100:.1f} cm over the "
                f"{env.max_following_error_m * 100:g} cm bound for {t - since:.2f} s",
                value=error,
            )

    # ---- the stop -------------------------------------------------------------
    def trip(self, reason: StopReason, t: float, detail: str, value: float | None = None) -> None:
        """Decide and latch the stop (atomically with the gate: no setpoint is admitted
        from here on), then request the halt, then tell the listeners. Only the first
        stop is kept; every trip requests a halt. ``t`` is when the hazard was seen;
        ``extra["decided_t"]`` when the stop latched (both on the session clock)."""
        stop: SafetyStop | None = None
        with self._trip_lock:
            if self._stop is None:
                stop = SafetyStop(reason, t, detail, value, {"decided_t": self._clock.now()})
                self._stop = stop
        self.halter.halt()
        if stop is not None:
            self._tell(stop)

    def robot_failed(self, exc: Exception, t: float, call: str) -> None:
        """An adapter call outside the gate raised (the engine's ``pose()``): trip with
        the stop reason of its type (robot_fault, robot_connection, adapter_error)."""
        self.trip(*_robot_failure(exc), t, f"{call} failed: {exc!r}")

    def halt(self) -> None:
        """Hold still without latching a stop (the normal end of a motion, and the end
        of every attempt). Returns once the halt completed, or failed (escalated:
        ``halt_failed`` latched, so the next motion is refused and the attempt's record
        says so), so the next motion's setpoints never overtake it."""
        self.halter.halt()
        budget = self._halt_budget_s()
        if not self.halter.settled(budget, self._halt_escalated):
            # Still running after the whole budget of its retries, and nothing escalated
            # it (the watchdog thread late on a loaded host, or not running): a halt that
            # has not returned is a halt that failed. Else the next motion would go out
            # while the arm may still be moving.
            self._halt_failed(f"halt did not finish within {budget:.2f} s (it hangs)")
        self._last_target = None
        self._error_since = None

    def _halt_escalated(self) -> bool:
        stop = self._stop
        return stop is not None and stop.reason is StopReason.HALT_FAILED

    def _halt_budget_s(self) -> float:
        """Long enough for a halt and its retries to finish or be escalated."""
        wd = self.watchdogs
        return wd.halt_timeout_s * (wd.halt_retries + 2) + 0.1

    def _wait_for_send(self) -> None:
        """Before a halt reaches the adapter: let a setpoint the gate already admitted
        be handed over first (bounded), so the halt is what the robot gets last."""
        me = threading.get_ident()
        with self._send_done:
            if self._sending is None or self._sending == me:
                return
            # a send admitted long ago is blocked in the adapter: the halt does not wait
            left = self._send_started + SEND_WAIT_S - time.monotonic()
            if left <= 0:
                self._late_send = True  # the sender halts again once its send returns
                return
            self._halts_waiting += 1  # under the lock: the sender sees it and notifies
            try:
                sent = self._send_done.wait_for(lambda: self._sending is None, left)
            finally:
                self._halts_waiting -= 1
            if not sent:
                self._late_send = True

    def _halt_failed(self, detail: str) -> None:
        """The halt raised every retry or hangs: the software cannot stop the robot. The
        latched stop becomes ``halt_failed`` (its cause kept in the detail)."""
        t = self._clock.now()
        with self._trip_lock:
            prior = self._stop
            if prior is not None and prior.reason is StopReason.HALT_FAILED:
                return
            cause = "" if prior is None else f" (stopping for {prior.reason}: {prior.detail})"
            stop = SafetyStop(
                StopReason.HALT_FAILED,
                t,
                f"{detail}{cause}; USE THE HARDWARE EMERGENCY STOP",
                extra={"decided_t": t}
                if prior is None
                else {"cause_t": prior.t, "decided_t": prior.extra.get("decided_t", t)},
            )
            self._stop = stop
        self._tell(stop)

    def _tell(self, stop: SafetyStop) -> None:
        for listener in self._listeners:
            try:
                listener(stop)
            except Exception:  # a listener (display, record) must not undo the latch
                continue

    # ---- the gate -----------------------------------------------------------------
    def command(self, target: Pose) -> GateResult:
        """Send ``target`` to the robot if safe; clamp it to the step limits."""
        if self._stop is not None:
            return GateResult(None, False)
        # the gate's locks are taken with acquire/release, not `with`: the same lock
        # over the same code, at half the cost (every setpoint, three locks each)
        lock = self._command_lock
        lock.acquire()
        try:
            first = self._last_target is None
            start = self._last_target or self._robot_pose()
            if start is None:
                return GateResult(None, False)
            now = self._clock.now()
            if not self._orientation_ok(start, target, now, measured=first):
                return GateResult(None, False)
            sent, clamped = self._clamp(start, target, self._allowed_step(now))
            if not self._inside(sent, now):
                return GateResult(None, clamped)
            admitted = self._admit()
            if admitted is None:  # a stop was decided while this setpoint was checked
                return GateResult(None, clamped)
            try:
                self._robot.move_to(sent)
            except Exception as exc:  # any adapter failure halts: ask questions after
                self._sent()
                self.trip(*_robot_failure(exc), self._clock.now(), f"move_to failed: {exc!r}")
                return GateResult(None, clamped)
            if self._sent():  # a halt did not wait for this send: make sure the halt wins
                self.halter.halt()
            self._last_target = sent
            self._last_command_t = now
        finally:
            lock.release()
        result: GateResult = new_tuple(GateResult, (sent, clamped, admitted))
        return result

    def _admit(self) -> float | None:
        """Admit one setpoint unless a stop is latched: the same lock as the latch."""
        lock = self._trip_lock
        lock.acquire()
        try:
            if self._stop is not None:
                return None
            self._sending = threading.get_ident()
            self._send_started = time.monotonic()
            return self._clock.now()
        finally:
            lock.release()

    def _sent(self) -> bool:
        """The admitted setpoint is with the adapter; True if a halt went ahead of it."""
        lock = self._trip_lock  # the condition's lock (a plain lock: one per setpoint)
        lock.acquire()
        try:
            self._sending = None
            late, self._late_send = self._late_send, False
            if self._halts_waiting:  # none but a halter thread's halt ever waits
                self._send_done.notify_all()
        finally:
            lock.release()
        return late

    def _angles(self, start: Pose, target: Pose, env: Envelope) -> tuple[float, float]:
        """``angle_between(target.orientation, env.tool)`` and ``angle_between(start
        .orientation, target.orientation)``, each the same number: every setpoint
        carries the same orientation tuple, so its angles are kept with it (an
        immutable tuple of floats, checked by identity, with the envelope's)."""
        o = target.orientation
        known = self._known_angles
        if known is None or known[0] is not o or known[1] is not env:
            tilt = angle_between(o, env.tool)
            if type(o) is not tuple or any(type(v) is not float for v in o):
                return tilt, angle_between(start.orientation, o)  # nothing to keep
            known = self._known_angles = (o, env, tilt, angle_between(o, o))
        so = start.orientation
        return known[2], known[3] if so is o else angle_between(so, o)

    def _orientation_ok(self, start: Pose, target: Pose, now: float, *, measured: bool) -> bool:
        env = self.envelope
        tilt, turn = self._angles(start, target, env)
        if not tilt <= env.max_tilt_rad:
            self.trip(
                StopReason.ORIENTATION,
                now,
                f"setpoint orientation {math.degrees(tilt):.1f}° from the tool orientation "
                f"(limit {math.degrees(env.max_tilt_rad):g}°)",
                value=math.degrees(tilt),
            )
            return False
        if measured and not turn <= env.max_tilt_rad:
            self.trip(
                StopReason.ORIENTATION,
                now,
                f"the robot's tool is {math.degrees(turn):.1f}° from the rig's tool orientation "
                "(workcell.tool_orientation_xyzw): commanding it would rotate the tool",
                value=math.degrees(turn),
            )
            return False
        last = self._last_command_t
        dt = MAX_STEP_S if last is None else now - last
        if last is not None and dt < MIN_STEP_S:  # max(now - last, MIN_STEP_S), spelt out
            dt = MIN_STEP_S
        if not measured and turn / dt > env.max_angular_speed_rad_s:
            self.trip(
                StopReason.ORIENTATION,
                now,
                f"setpoint turns the tool at {math.degrees(turn / dt):.1f}°/s (limit "
                f"{math.degrees(env.max_angular_speed_rad_s):g}°/s)",
                value=math.degrees(turn / dt),
            )
            return False
        return True

    def _inside(self, sent: Pose, now: float) -> bool:
        box = self.envelope.box
        if box is not None and not box.contains(sent):
            self.trip(StopReason.WORKSPACE, now, box.where(sent))
            return False
        if self._origin is not None and not _inside(self.limits.workspace, self._origin, sent):
            self.trip(StopReason.WORKSPACE, now, _where(self._origin, sent))
            return False
        return True

    def _robot_pose(self) -> Pose | None:
        try:
            return self._robot.pose()
        except Exception as exc:
            self.trip(*_robot_failure(exc), self._clock.now(), f"pose() failed: {exc!r}")
            return None

    def _allowed_step(self, now: float) -> float:
        """The rig's speed limit as a step: speed × time since the last command,
        bounded to [10 ms, 200 ms] so a long pause cannot license a jump."""
        last = self._last_command_t
        if last is None:
            return self.max_speed_m_s * MAX_STEP_S
        dt = now - last  # min(max(dt, MIN_STEP_S), MAX_STEP_S), without two builtin calls
        dt = MIN_STEP_S if dt < MIN_STEP_S else dt
        return self.max_speed_m_s * (MAX_STEP_S if dt > MAX_STEP_S else dt)

    def _clamp(self, start: Pose, target: Pose, max_step: float) -> tuple[Pose, bool]:
        sx, sy, sz = start.position
        tx, ty, tz = target.position
        dx = tx - sx
        dy = ty - sy
        dz = tz - sz
        clamped = False
        zmax = self.limits.max_z_step_m
        if dz > zmax or -dz > zmax:  # abs(dz) > zmax
            dz = math.copysign(zmax, dz)
            clamped = True
        step = math.sqrt(dx * dx + dy * dy + dz * dz)
        if step > max_step:
            scale = max_step / step
            dx, dy, dz = dx * scale, dy * scale, dz * scale
            clamped = True
        if not clamped:
            return target, False
        return Pose((sx + dx, sy + dy, sz + dz), target.orientation), True


def _robot_failure(exc: Exception) -> tuple[StopReason]:
    """The stop reason for an adapter's exception: the robot's own fault, its lost
    connection, or anything else the adapter raised."""
    if isinstance(exc, RobotFault):
        return (StopReason.ROBOT_FAULT,)
    if isinstance(exc, RobotConnectionError):
        return (StopReason.ROBOT_CONNECTION,)
    return (StopReason.ADAPTER_ERROR,)


def _inside(w: Workspace, origin: Pose, p: Pose) -> bool:
    (x, y, z), (ox, oy, oz) = p.position, origin.position
    dx, dy, dz = x - ox, y - oy, z - oz
    return w.x_min <= dx <= w.x_max and abs(dy) <= w.y_abs_max and w.z_min <= dz <= w.z_max


def _where(origin: Pose, p: Pose) -> str:
    dx, dy, dz = p.x - origin.x, p.y - origin.y, p.z - origin.z
    return f"target outside the workspace: dx={dx:+.3f} dy={dy:+.3f} dz={dz:+.3f} m from start"
