"""No setpoint after a latched stop (issue 22, item 1), on the path a real robot uses:
the real rosbridge adapter (roslibpy) against the rosbridge emulator over a WebSocket
on 127.0.0.1, the monitor's halter thread, and ``trip()`` raced against ``command()``
from two other threads (a sensor reader's and the watchdog's, as in a session)."""

from __future__ import annotations

import random
import threading
import time

from tests.robots.conftest import params_for
from trialrunner.clock import WallClock
from trialrunner.drivers.rosbridge import RosbridgeRobot
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.safety import SafetyMonitor, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import StopReason

ITERATIONS = 2000


def test_no_setpoint_is_admitted_or_reaches_the_arm_between_a_stop_and_its_ack() -> None:
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        clock = WallClock()
        robot = RosbridgeRobot("robot", params_for(em), clock)  # stamps on the session clock
        monitor = SafetyMonitor(
            robot, SafetyLimits.from_spec(SafetySpec()), clock, max_speed_m_s=0.1,
            watchdogs=WatchdogLimits(halt_timeout_s=1.0), threaded_halt=True,
        )  # fmt: skip
        admitted: list[float] = []  # session time of every setpoint the gate let through
        done = threading.Event()
        with robot:
            home = robot.pose()

            def commander() -> None:
                i = 0
                while not done.is_set():
                    i += 1
                    target = home.moved(dy=0.0005 * (i % 2))  # never still: never a hold
                    result = monitor.command(target)
                    if result.t is not None:
                        admitted.append(result.t)
                    time.sleep(0.0002)  # ~2 kHz, 20 × an engine's rate: the reactor runs too

            requests = [threading.Event(), threading.Event()]
            delays = [0.0, 0.0]

            def tripper(k: int) -> None:  # a reader or watchdog thread deciding a stop
                reason = (StopReason.FORCE_LIMIT, StopReason.STALE_FT)[k]
                while not done.is_set():
                    if not requests[k].wait(0.1):
                        continue
                    requests[k].clear()
                    time.sleep(delays[k])
                    monitor.trip(reason, clock.now(), "raced")

            threads = [threading.Thread(target=commander),
                       *(threading.Thread(target=tripper, args=(k,)) for k in (0, 1))]  # fmt: skip
            for t in threads:
                t.start()
            rng = random.Random(22)
            windows: list[tuple[float, float]] = []  # (decided, acknowledged) per stop
            slipped = 0  # setpoints that reached the server after a stop's halt, before its ack
            try:
                for _ in range(ITERATIONS):
                    first = len(em.received)  # the server's log of this stop starts here
                    k = rng.randrange(2)
                    delays[k] = rng.uniform(0.0, 0.002)
                    requests[k].set()
                    deadline = time.monotonic() + 2.0
                    while monitor.stopped is None and time.monotonic() < deadline:
                        time.sleep(0.0002)
                    assert monitor.stopped is not None, "the trip did not latch"
                    # as a session does: the halt (and any retry of it) ends before the ack
                    assert monitor.halt_settled(5.0)
                    stop = monitor.stopped  # (a halt that failed under load: halt_failed)
                    assert stop is not None
                    while time.monotonic() < deadline and not any(
                        r.kind == "halt_service" for r in em.received[first:]
                    ):
                        time.sleep(0.0002)
                    time.sleep(0.001)  # a setpoint that slipped through would arrive now
                    ack = clock.now()
                    log = em.received[first:]
                    calls = [i for i, r in enumerate(log) if r.kind == "halt_service"]
                    assert calls, "the halt never reached the server"
                    # after the halt only halts' holds (a retry's: its service call next)
                    tail = [r.kind for r in log[calls[0] + 1 :]]
                    slipped += sum(k == "command" and tail[i + 1 : i + 2] != ["halt_service"]
                                   for i, k in enumerate(tail))  # fmt: skip
                    windows.append((stop.extra["decided_t"], ack))
                    assert monitor.acknowledge(stop)
            finally:
                done.set()
                for t in threads:
                    t.join(5.0)
                monitor.close()
    assert len(windows) == ITERATIONS and len(admitted) > ITERATIONS  # it raced
    assert slipped == 0, f"{slipped} setpoints reached the arm after a stop's halt"
    late = [a for a in admitted for d, e in windows if d <= a <= e]
    assert late == [], f"{len(late)} setpoints admitted after a stop was decided"
