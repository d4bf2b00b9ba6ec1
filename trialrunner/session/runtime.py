"""The opened rig: devices, safety monitor and engine, and the ``Session`` built on them.

``build_runtime`` opens the rig's devices (each role's backend, with its context),
wires the safety monitor and the engine to them and refuses a protocol that asks
more than the rig's hard maxima; ``Runtime.session`` builds the ``Session`` with the
runtime's record taps and a device-fault recovery that waits for fresh data.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from typing import Any

from trialrunner.clock import Clock, SimClock
from trialrunner.devices.base import CapacitiveSensor, DeviceError, ForceTorqueSensor, RobotAdapter
from trialrunner.devices.registry import Role, backend_class
from trialrunner.engine import Engine, EngineConfig, OutcomeSource, Scene
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, require_fits_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan
from trialrunner.inputs.rig import Watchdogs
from trialrunner.recording.base import RecordTap
from trialrunner.recording.store import SessionStore
from trialrunner.safety import Envelope, SafetyMonitor, SafetyWatchdog, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits
from trialrunner.session.robot_recovery import recover_robot, require_state_rate, wait_for_host
from trialrunner.session.session import Acknowledge, Session, SessionHooks
from trialrunner.types import CM, SafetyStop, StopReason

log = logging.getLogger(__name__)


@dataclass
class Runtime:
    clock: Clock
    robot: RobotAdapter
    capacitive: CapacitiveSensor
    force_torque: ForceTorqueSensor
    monitor: SafetyMonitor
    engine: Engine
    _stack: ExitStack = field(repr=False)
    taps: tuple[RecordTap, ...] = ()
    watchdog: SafetyWatchdog | None = None
    watchdogs: Watchdogs = field(default_factory=Watchdogs)

    def wait_for_recovery(self, stop: SafetyStop) -> float | None:
        """After a device fault: wait until the faulted sensor delivers fresh data
        (recent and not frozen) for ``watchdogs.device_recovery_s`` without a break,
        reopening it when it stays silent; the seconds waited, or None after
        ``watchdogs.device_wait_s``. The robot is halted and latched meanwhile."""
        if stop.reason in (StopReason.ROBOT_CONNECTION, StopReason.HALT_FAILED):  # after the ack
            return recover_robot(self.robot, self.monitor, self.clock, self.watchdogs)
        if stop.reason is StopReason.HOST_STALL:
            return wait_for_host(self.monitor, self.clock, self.watchdogs, ("ft", "capacitance"))
        which = _faulted(stop.reason)
        if which is None:
            return 0.0
        device: Any = self.force_torque if which == "ft" else self.capacitive
        clock, monitor, wd = self.clock, self.monitor, self.watchdogs
        started = clock.now()
        good_since: float | None = None
        silent_since: float | None = None
        while (now := clock.now()) - started < wd.device_wait_s:
            if monitor.fresh(which, now):
                good_since = now if good_since is None else good_since
                silent_since = None
                if now - good_since >= wd.device_recovery_s:
                    return now - started
            else:
                good_since = None
                silent_since = now if silent_since is None else silent_since
                if now - silent_since >= REOPEN_AFTER_S:
                    _reopen(device)
                    silent_since = clock.now()
            clock.sleep_until(now + RECOVERY_POLL_S)
        return None

    def session(
        self,
        store: SessionStore,
        plan: Plan,
        participant: Participant,
        metadata: dict[str, dict[str, str]],
        *,
        hooks: SessionHooks | None = None,
        acknowledge: Acknowledge | None = None,
        taps: Sequence[RecordTap] = (),
    ) -> Session:
        """The session on this runtime's engine: the runtime's taps, then ``taps``;
        a device fault waits for the device to recover (``wait_for_recovery``)."""
        return Session(
            store, self.engine, plan, participant, metadata, hooks=hooks,
            acknowledge=acknowledge, recover=self.wait_for_recovery, taps=(*self.taps, *taps),
        )  # fmt: skip

    def close(self) -> None:
        """Halt and close every device (idempotent)."""
        self.robot.halt()
        self._stack.close()  # the watchdog and halter stop last: devices close halted

    def __enter__(self) -> Runtime:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


REOPEN_AFTER_S = 1.0  # a sensor silent this long while recovering is closed and reopened
RECOVERY_POLL_S = 0.05
_FT_FAULTS = {StopReason.STALE_FT, StopReason.FROZEN_FT, StopReason.FT_FAULT}
_CAP_FAULTS = {
    StopReason.STALE_CAPACITANCE,
    StopReason.FROZEN_CAPACITANCE,
    StopReason.CAPACITANCE_FAULT,
}


def _faulted(reason: StopReason) -> str | None:
    if reason in _FT_FAULTS:
        return "ft"
    if reason in _CAP_FAULTS:
        return "capacitance"
    return None


def _reopen(device: Any) -> None:
    """Close and open a sensor again (a pulled cable, a box that forgot the stream);
    a failure is logged and tried again later."""
    try:
        device.close()
        device.open()
    except (DeviceError, OSError) as exc:
        log.warning("reopening %s failed: %s", getattr(device, "name", device), exc)


def open_device(role: Role, rig: LoadedRig, context: object | None) -> Any:
    """Construct the rig's backend for ``role`` (opened by the caller's ``ExitStack``)."""
    spec = getattr(rig.rig, role)
    return backend_class(role, spec.driver)(role, dict(spec.params), context)


def build_runtime(
    loaded: LoadedProtocol,
    rig: LoadedRig,
    clock: Clock,
    scene: Scene,
    outcomes: OutcomeSource,
    context: object | None = None,
    *,
    contexts: Mapping[Role, object] | None = None,
    taps: Sequence[RecordTap] = (),
) -> Runtime:
    """Open the rig's devices and wire the monitor and engine to them.

    ``context`` is what every device gets (the clock by default: real drivers stamp
    on the session clock; a ``SimContext`` for simulated devices); ``contexts``
    overrides it per role. ``taps`` see every message any session on this runtime
    records. Refuses (``InputError``) a protocol that asks more than the rig's hard
    maxima."""
    require_fits_rig(loaded, rig)
    context = clock if context is None else context
    per_role = dict(contexts or {})

    def device(role: Role) -> Any:
        return stack.enter_context(open_device(role, rig, per_role.get(role, context)))

    stack = ExitStack()
    try:
        robot = device("robot")
        real_time = not isinstance(clock, SimClock)
        # every session with a real arm: a slow state refuses the start (issue 22); the
        # simulated robot's state is the simulation's own, stamped only under faults
        if real_time and rig.rig.robot.driver != "sim":
            require_state_rate(robot, clock, rig.rig.watchdogs.min_robot_state_hz)
        capacitive = device("capacitive")
        force_torque = device("force_torque")
        speed = rig.rig.limits.max_speed_cm_s * CM
        monitor = SafetyMonitor(
            robot,
            SafetyLimits.from_spec(loaded.protocol.safety),
            clock,
            max_speed_m_s=speed,
            envelope=Envelope.from_rig(rig.rig),
            watchdogs=WatchdogLimits.from_rig(rig.rig),
            threaded_halt=real_time,  # a dry run halts inline: deterministic
            max_force_n=rig.rig.limits.force_limit_n,  # enforced by the monitor itself
        )
        stack.callback(monitor.close)
        config = EngineConfig(
            workcell=rig.rig.workcell, max_speed_m_s=speed, calibration=rig.rig.calibration,
            frame_id=str(rig.rig.robot.params.get("frame_id", "base")),  # /ee_pose's frame
        )  # fmt: skip
        engine = Engine(clock, robot, capacitive, force_torque, monitor, config, scene, outcomes)
        watchdog = stack.enter_context(SafetyWatchdog(monitor)) if real_time else None
    except BaseException:
        stack.close()
        raise
    return Runtime(
        clock, robot, capacitive, force_torque, monitor, engine, stack, tuple(taps), watchdog,
        rig.rig.watchdogs,
    )  # fmt: skip
