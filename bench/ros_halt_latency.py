"""Halt latency over rosbridge: over-limit F/T record → the halt arriving at the rosbridge server.

The chain is a live session's: the ATI RDT emulator streams 1 kHz records over UDP
on 127.0.0.1; the real ``AtiRdtSensor`` reads them on its thread; ``Streams.on_ft``
gives each to the ``SafetyMonitor``, configured as a live session's: over the limit
it hands the halt to its halter thread at once (``threaded_halt``); the robot is
the real ``rosbridge`` adapter (roslibpy, Twisted) connected over WebSocket to the
rosbridge emulator on 127.0.0.1 (``geometry_msgs/PoseStamped`` commands and a
``std_srvs/Trigger`` halt service). A 10 Hz control loop sends setpoints through the
gate meanwhile, as in a trial (paused around each timed stop, so that no setpoint
is taken for the hold).

Each stop: the stop is acknowledged, the RDT emulator adds +20 N to one record (the
limit is 10 N) and notes ``perf_counter_ns`` just before sending it; the rosbridge
emulator notes ``perf_counter_ns`` as each message arrives. Latency = the hold
setpoint's arrival − send (``service_*``: the halt-service call's arrival − send).

Prints {"n", "p50_ms", "p99_ms", "max_ms", "missed", "service_p50_ms", "service_p99_ms"}.

    python bench/ros_halt_latency.py [--stops 300] [--json]
"""

from __future__ import annotations

import argparse
import json
import threading
import time
from typing import Any

from trialrunner.clock import WallClock
from trialrunner.drivers.ati_rdt import AtiRdtSensor
from trialrunner.drivers.rosbridge import RosbridgeRobot
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.engine.params import SensorModel
from trialrunner.engine.streams import Streams
from trialrunner.inputs.protocol.model import SafetySpec, SensorModelSpec
from trialrunner.safety import SafetyMonitor, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits

SPIKE = (0.0, 0.0, 20.0, 0.0, 0.0, 0.0)  # N: twice the paper's 10 N limit
CONTROL_HZ = 10.0


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def control_loop(clock: WallClock, monitor: SafetyMonitor, robot: RosbridgeRobot,
                 stop: threading.Event, timing: threading.Event) -> None:  # fmt: skip
    next_t = clock.now()
    while not stop.is_set():
        next_t += 1.0 / CONTROL_HZ
        clock.sleep_until(next_t)
        if timing.is_set():  # a setpoint must not be taken for the hold being timed
            continue
        try:
            monitor.command(robot.pose())
        except Exception:  # a stale pose mid-bench: the next tick tries again
            continue


def first_after(server: RosbridgeEmulator, kind: str, sent_ns: int, timeout: float) -> int | None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        hit = next((r.perf_ns for r in server.received if r.kind == kind and r.perf_ns >= sent_ns),
                   None)  # fmt: skip
        if hit is not None:
            return hit
        time.sleep(0.0005)
    return None


def measure(stops: int) -> dict[str, Any]:
    clock = WallClock()
    limits = SafetyLimits.from_spec(SafetySpec(force_limit_n=10.0))
    hold: list[float] = []
    service: list[float] = []
    missed = 0
    done, timing = threading.Event(), threading.Event()
    setup = RosbridgeSetup(halt_service="/arm/halt")
    with (
        RosbridgeEmulator(setup) as server,
        AtiRdtEmulator(lambda t: (0.5, -0.2, 1.0, 0.0, 0.0, 0.0), rate_hz=1000.0) as box,
    ):
        robot = RosbridgeRobot("robot", {
            "url": server.url, "command_topic": setup.command_topic,
            "command_type": setup.command_type, "state_topic": setup.state_topic,
            "frame_id": setup.frame_id, "halt_service": setup.halt_service,
        })  # fmt: skip
        # as a live session's: the halt runs on the halter's thread, not the F/T reader's
        monitor = SafetyMonitor(robot, limits, clock, max_speed_m_s=0.1,
                                watchdogs=WatchdogLimits(), threaded_halt=True)  # fmt: skip
        streams = Streams(monitor, SensorModel.from_spec(SensorModelSpec()), clock.to_ns)
        params = {"host": "127.0.0.1", "port": box.port, "rate_hz": 1000.0}
        with robot, AtiRdtSensor("ft", params, clock) as sensor:
            sensor.subscribe(streams.on_ft)
            loop = threading.Thread(target=control_loop, args=(clock, monitor, robot, done, timing))
            loop.start()
            time.sleep(0.3)
            for _ in range(stops):
                if monitor.stopped is not None:
                    monitor.acknowledge(monitor.stopped)
                timing.set()
                time.sleep(0.002)  # a setpoint on its way arrives first
                before = len(box.spike_sent_ns)
                box.spike(SPIKE, records=1)
                deadline = time.monotonic() + 0.5
                while len(box.spike_sent_ns) <= before and time.monotonic() < deadline:
                    time.sleep(0.0005)
                if len(box.spike_sent_ns) <= before:
                    timing.clear()
                    missed += 1
                    continue
                sent = box.spike_sent_ns[before]
                got = first_after(server, "command", sent, 0.5)
                called = first_after(server, "halt_service", sent, 0.5)
                timing.clear()
                if got is None or called is None:
                    missed += 1
                    continue
                hold.append((got - sent) / 1e6)
                service.append((called - sent) / 1e6)
                time.sleep(0.01)
            done.set()
            loop.join()
            monitor.close()
    return {
        "n": len(hold),
        "p50_ms": round(percentile(hold, 0.50), 3),
        "p99_ms": round(percentile(hold, 0.99), 3),
        "max_ms": round(max(hold), 3),
        "missed": missed,
        "service_p50_ms": round(percentile(service, 0.50), 3),
        "service_p99_ms": round(percentile(service, 0.99), 3),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stops", type=int, default=300, help="halts to time")
    ap.add_argument("--json", action="store_true", help="one JSON object only")
    args = ap.parse_args()
    result = measure(args.stops)
    if args.json:
        print(json.dumps(result))
        return
    print(f"halts timed: {result['n']} (missed {result['missed']})")
    print(f"hold setpoint at the server: p50 {result['p50_ms']} ms, p99 {result['p99_ms']} ms, "
          f"max {result['max_ms']} ms")  # fmt: skip
    print(f"halt service call at the server: p50 {result['service_p50_ms']} ms, "
          f"p99 {result['service_p99_ms']} ms")  # fmt: skip
    print(json.dumps(result))


if __name__ == "__main__":
    main()
