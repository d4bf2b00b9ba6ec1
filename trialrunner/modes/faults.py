"""Running scheduled faults (``sim/faults.py``) through a dry run: devices, watchdog,
halter, disk, process.

``FaultInjector`` is what a dry run with ``--fault`` (and every campaign session)
adds to the ordinary dry run, and nothing else changes: the simulated devices get
the fault plan and the probe in their ``SimContext``; the runtime gets

- ``SimWatchdog``: the safety watchdog thread's checks (stale sensors, stale robot
  state, a silent control loop, a hanging halt) every 5 ms of *session* time, as
  clock events, so a fault the live watchdog catches is caught here, on the
  simulated clock, without a wall-clock bound;
- ``SimHalter``: the halt with the threaded halter's timeout, on the session clock
  (a halt that hangs is escalated to ``halt_failed`` after ``halt_timeout_s``);
- a stop listener that tells the probe;

the store gets a journal and recorders that fail while a ``session recorder`` or
``session disk-full`` fault is on (``RecorderError``, ``OSError(ENOSPC)``: what the
real ones raise); and ``session kill`` / ``interrupt`` / ``halt`` are clock events
that SIGKILL or SIGINT the process, or press the operator's halt key.

The acknowledgement is the dry run's simulated operator, except for ``halt_failed``:
on a live rig that stop needs the person at the terminal (the hardware emergency
stop), so a session with faults does what a live one must do: it ends there,
resumably, and says so.
"""

from __future__ import annotations

import errno
import logging
import os
import signal
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from trialrunner.clock import Clock, SimClock
from trialrunner.devices.base import RobotAdapter
from trialrunner.recording.base import NullRecorder, Recorder, RecorderError
from trialrunner.recording.journal import Journal
from trialrunner.recording.store import SessionStore
from trialrunner.safety.halt import Halter, HaltFailed
from trialrunner.safety.monitor import SafetyMonitor
from trialrunner.session.assembly import Runtime
from trialrunner.session.session import Acknowledge, simulated_operator
from trialrunner.session.spec import Operator
from trialrunner.sim.devices import SimContext
from trialrunner.sim.faults import SIM_WATCHDOG_S, WATCHDOG_S, Fault, FaultPlan
from trialrunner.sim.probe import PROBE, Probe
from trialrunner.sim.world import SimWorld
from trialrunner.types import SafetyStop, StopReason

log = logging.getLogger(__name__)
NEEDS_A_PERSON = frozenset({StopReason.HALT_FAILED})


class SimHalter(Halter):
    """Inline halts (deterministic) with the threaded halter's hang bound, on the
    session clock: ``check`` (the watchdog) escalates a halt running too long. A halt
    asked while one is in progress is covered by it (as the halter thread coalesces)."""

    def __init__(
        self,
        robot: RobotAdapter,
        retries: int,
        on_failed: HaltFailed,
        clock: Clock,
        timeout_s: float,
    ) -> None:
        super().__init__(robot, retries, on_failed)
        self.clock = clock
        self.timeout_s = timeout_s
        self._busy_since: float | None = None
        self._escalated = False

    def halt(self) -> None:
        if self._busy_since is not None:
            return
        self._busy_since = self.clock.now()
        try:
            ok = self._halt_with_retries()
        finally:
            self._busy_since = None
        if ok:
            self._escalated = False

    def check(self, now_mono: float) -> None:
        started = self._busy_since
        if started is None or self._escalated or now_mono - started <= self.timeout_s:
            return
        self._escalated = True
        self.on_failed(f"halt did not return within {now_mono - started:.3f} s (it hangs)")


class SimWatchdog:
    """The watchdog thread's checks as session-clock events every ``period_s``."""

    def __init__(self, clock: SimClock, monitor: SafetyMonitor, period_s: float = SIM_WATCHDOG_S):
        self.clock, self.monitor, self.period_s = clock, monitor, period_s
        self.checks = 0
        self._on = True
        # looked up once: the event runs once per tick of every campaign session
        self._sensors, self._liveness = monitor.check_watchdogs, monitor.check_liveness
        self._schedule, self._next = clock.schedule, self._event
        # between the engine's ticks (which check the sensors too): 5 ms after each
        clock.schedule(clock.now() + WATCHDOG_S, self._event)

    def _event(self, t: float) -> None:
        if not self._on:
            return
        self.checks += 1
        self._sensors(t)
        self._liveness(t)
        self._schedule(t + self.period_s, self._next)

    def close(self) -> None:
        self._on = False


class _Windows:
    """Whether a session-level fault (recorder, disk-full) is on at ``t``."""

    def __init__(self, faults: list[Fault], clock: Clock, probe: Probe) -> None:
        self.faults, self.clock, self.probe = faults, clock, probe
        self._told: set[str] = set()

    def on(self, command: str) -> bool:
        t = self.clock.now()
        for f in self.faults:
            if f.command == command and f.at_s <= t < f.at_s + f.duration_s():
                if f.text not in self._told:
                    self._told.add(f.text)
                    self.probe.event("fault_on", device="session", command=command, fault=f.text)
                return True
        return False


class FaultyRecorder(Recorder):
    """A recorder whose writes fail while a recorder or disk-full fault is on."""

    def __init__(self, inner: Recorder, windows: _Windows) -> None:
        self.inner, self.windows = inner, windows

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if self.windows.on("recorder"):
            raise RecorderError("write failed (injected recorder fault)")
        if self.windows.on("disk-full"):
            raise RecorderError("[Errno 28] No space left on device (injected)")
        self.inner.write(topic, t, message)

    def flush(self) -> None:
        self.inner.flush()

    def close(self) -> None:
        self.inner.close()


class FaultyJournal(Journal):
    """The journal, failing with ENOSPC while a disk-full fault is on."""

    windows: _Windows | None = None

    def append(self, event: str, *, time_ns: int | None = None, **fields: Any) -> dict[str, Any]:
        if self.windows is not None and self.windows.on("disk-full"):
            raise OSError(errno.ENOSPC, "No space left on device (injected)", str(self.path))
        return super().append(event, time_ns=time_ns, **fields)


class FaultStore(SessionStore):
    """The session store of a dry run with faults: recorders that can be made to fail;
    with ``journal_only`` (campaign sessions) the attempts' MCAP files are not written
    (the checks read the journal and the probe), everything else is as ever."""

    windows: _Windows | None = None
    journal_only = False

    def open_recorder(self, index: int, attempt: int, clock: Clock,
                      metadata: Mapping[str, Mapping[str, str]],
                      attachments: Any = None, **options: Any) -> Recorder:  # fmt: skip
        inner: Recorder = (
            NullRecorder()
            if self.journal_only
            else super().open_recorder(index, attempt, clock, metadata, attachments, **options)
        )
        return inner if self.windows is None else FaultyRecorder(inner, self.windows)

    def open_session_recorder(
        self, clock: Clock, metadata: Mapping[str, Mapping[str, str]]
    ) -> Recorder:
        inner = (
            NullRecorder() if self.journal_only else super().open_session_recorder(clock, metadata)
        )
        return inner if self.windows is None else FaultyRecorder(inner, self.windows)


class JournalOnlyStore(FaultStore):
    """A campaign session's store when it is resumed: journal-only as its first run."""

    journal_only = True


class FaultInjector:
    def __init__(self, faults: tuple[Fault, ...], clock: SimClock, *, journal_only: bool = False):
        self.faults = faults
        self.clock = clock
        self.journal_only = journal_only
        self.plan = FaultPlan(faults)
        self.probe = Probe(clock)
        self._windows = _Windows(self.plan.of("session"), clock, self.probe)
        self._watchdog: SimWatchdog | None = None

    def context(self, world: SimWorld) -> SimContext:
        return SimContext(self.clock, world, self.plan, self.probe)

    @property
    def store_class(self) -> type[SessionStore]:
        """The store class for ``create_store`` (recorders and journal that can fail)."""
        failing = any(f.command in ("recorder", "disk-full") for f in self.faults)
        windows = self._windows if failing else None
        journal_only = self.journal_only

        class _Store(FaultStore):
            pass

        _Store.windows, _Store.journal_only = windows, journal_only
        return _Store

    def attach_runtime(self, rt: Runtime) -> None:
        """The watchdog's checks, the halter's bound and the session faults, on the
        session clock; the probe hears every stop."""
        monitor, clock = rt.monitor, self.clock
        monitor.set_liveness_clock(clock.now)
        old = monitor.halter
        wd = monitor.watchdogs
        monitor.halter = SimHalter(old.robot, old.retries, old.on_failed, clock, wd.halt_timeout_s)
        monitor.add_listener(self._stopped)
        self._watchdog = SimWatchdog(clock, monitor)
        for f in self.plan.of("session"):
            if f.command in ("kill", "interrupt", "halt"):
                clock.schedule(f.at_s, self._session_event(f, rt))

    def attach_store(self, store: SessionStore) -> None:
        """The probe writes into the session folder; the journal can fail (disk-full)."""
        self.probe.attach(store.dir / PROBE)
        if any(f.command == "disk-full" for f in self.faults):
            journal = FaultyJournal(store.journal.path)
            journal.windows = self._windows
            store.journal.close()
            store.journal = journal
        self.probe.event("faults", faults=[f.text for f in self.faults])
        self.probe.flush()

    def acknowledge(self, base: Acknowledge) -> Acknowledge:
        def hook(stop: SafetyStop) -> str | None:
            if stop.reason in NEEDS_A_PERSON:
                self.probe.event("ack_refused", reason=str(stop.reason))
                self.probe.flush()
                return None
            by = base(stop)
            self.probe.event("ack", reason=str(stop.reason), by=by)
            self.probe.flush()
            return by

        return hook

    def spec_fields(self) -> dict[str, Any]:
        """The ``SessionSpec`` fields of a session under these faults (the devices'
        context is ``context``): the runtime and the store attached, the faulted
        operator, and this injector around the devices (closed after them: the probe
        hears the last halt)."""
        return {"on_open": self.attach_runtime, "store_class": self.store_class,
                "on_store": self.attach_store, "operator": FaultedOperator(self),
                "started_first": (self,)}  # fmt: skip

    def manifest(self) -> dict[str, Any]:
        """What the faults add to ``session.json`` (none: a resumed session's injector)."""
        return {"sim_faults": self.plan.texts} if self.faults else {}

    def __enter__(self) -> FaultInjector:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._watchdog is not None:
            self._watchdog.close()
        self.probe.event("end")
        self.probe.close()

    def _stopped(self, stop: SafetyStop) -> None:
        self.probe.event("stop", reason=str(stop.reason), stop_t_ns=self.clock.to_ns(stop.t),
                         detail=stop.detail)  # fmt: skip
        self.probe.flush()

    def _session_event(self, f: Fault, rt: Runtime) -> Any:
        def event(t: float) -> None:
            self.probe.event("fault_on", device="session", command=f.command, fault=f.text)
            self.probe.flush()
            if f.command == "kill":
                log.warning("injected fault: SIGKILL at %.3f s", t)
                os.kill(os.getpid(), signal.SIGKILL)
            elif f.command == "interrupt":
                signal.raise_signal(signal.SIGINT)
            else:
                rt.engine.abort("operator halt (injected)")

        return event


class FaultedOperator(Operator):
    """The simulated operator under faults: never clears a stop only a person may
    clear (``halt_failed``: the session ends there, resumably)."""

    def __init__(self, faults: FaultInjector) -> None:
        self._acknowledge = faults.acknowledge(simulated_operator)

    def acknowledge(self, stop: SafetyStop) -> str | None:
        return self._acknowledge(stop)


def probe_path(session_dir: Path) -> Path:
    return session_dir / PROBE
