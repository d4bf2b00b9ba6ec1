"""Force-stop latency on the live path: over-limit F/T record → ``halt()`` at the robot.

The chain measured is the real one of a live session: the ATI RDT emulator streams
1 kHz records over UDP on 127.0.0.1; the real ``AtiRdtSensor`` reads them on its
thread; the engine's ``Streams.on_ft`` gives each sample to the ``SafetyMonitor``
first (which halts the robot in that call when |F| is over the limit) and then
records it with the real ``McapRecorder`` (recording on). A 10 Hz control loop runs
on the ``WallClock`` meanwhile, sending commands through the monitor's gate.

The monitor is configured as a live session's (``threaded_halt``: the halt runs on
the halter's thread, so a hanging halt cannot block the reader) and the safety
watchdog thread runs, as ``runtime.build_runtime`` does on the wall clock.

Each stop: the stop is acknowledged, the emulator adds +20 N to one record (the
limit is 10 N) and notes ``perf_counter_ns`` just before sending it; the bench robot
notes ``perf_counter_ns`` when ``halt()`` reaches it. Latency = halt − send.

Then two more hazards on the same chain (p50/p99 over ``--freezes`` / ``--blocks``):

* frozen F/T: the emulator repeats its last record (``freeze``); delay = halt − the
  freeze call (the window is ``watchdogs.frozen_ft_samples`` = 25 records, 25 ms
  at 1 kHz, plus the delivery);
* blocked ``move_to``: the control loop's command blocks in the adapter; delay =
  halt − the moment the adapter blocked (the bound is ``watchdogs.control_overrun_s``
  = 250 ms, checked every 5 ms by the watchdog thread).

Prints {"n", "p50_ms", "p99_ms", "max_ms", "missed", "ft_rate_hz", "lost_records",
"control_period_mean_ms", "control_period_sd_ms", "control_period_p99_ms",
"control_jitter_p99_ms", "recorded_messages", "frozen_ft_p50_ms", "frozen_ft_p99_ms",
"blocked_move_p50_ms", "blocked_move_p99_ms"}; the jitter is |period − 100 ms|.

With ``--live`` the same measurement runs twice in one invocation: first as above,
then with the live outputs of ``--foxglove`` and ``--lsl`` on the recorder's record
taps and a viewer connected in a process of its own (``bench/live_client.py``: a
Foxglove WebSocket client subscribed to every channel and pylsl inlets on the LSL
streams; ``--stall`` makes it stop reading). It prints both results and the ratios
(with / without) of the latency and control-period figures.

    python bench/force_stop_latency.py [--stops 1000] [--freezes 50] [--blocks 30] [--json]
                                       [--live [--stall]]
"""

from __future__ import annotations

import argparse
import itertools
import json
import random
import statistics
import tempfile
import threading
import time
from pathlib import Path

from live_viewer import LiveViewer  # bench/ runs as scripts

from trialrunner.clock import WallClock
from trialrunner.devices.base import RobotAdapter
from trialrunner.drivers.ati_rdt import AtiRdtSensor
from trialrunner.emulators.ati_rdt import AtiRdtEmulator
from trialrunner.engine.params import SensorModel
from trialrunner.engine.streams import Streams
from trialrunner.inputs.protocol.model import SafetySpec, SensorModelSpec
from trialrunner.recording.base import Recorder
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.safety import SafetyMonitor, SafetyWatchdog, WatchdogLimits
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import Pose

SPIKE = (0.0, 0.0, 20.0, 0.0, 0.0, 0.0)  # N: twice the paper's 10 N limit
CONTROL_HZ = 10.0


class BenchRobot(RobotAdapter):
    """A robot adapter that only notes when ``halt()`` reaches it."""

    def __init__(self) -> None:
        super().__init__("bench-robot")
        self.halts: list[int] = []
        self.commands = 0
        self.block = threading.Event()  # set: the next move_to blocks until released
        self.blocked_ns = 0
        self.release = threading.Event()

    def _open_device(self) -> None:
        pass

    def pose(self) -> Pose:
        return Pose((0.5, 0.0, 0.3))

    def _move_to(self, target: Pose) -> None:
        self.commands += 1
        if self.block.is_set():
            self.block.clear()
            self.blocked_ns = time.perf_counter_ns()
            self.release.wait(5.0)
            self.release.clear()

    def _halt(self) -> None:
        self.halts.append(time.perf_counter_ns())


class NoisyWrench:
    """(0.5, -0.2, 1.0) N plus ±0.02 N from a precomputed table, cycled."""

    def __init__(self) -> None:
        rng = random.Random(1)
        self._table = [
            (0.5 + rng.gauss(0, 0.02), -0.2 + rng.gauss(0, 0.02), 1.0 + rng.gauss(0, 0.02),
             rng.gauss(0, 0.002), rng.gauss(0, 0.002), rng.gauss(0, 0.002))
            for _ in range(997)
        ]  # fmt: skip
        self._i = 0

    def __call__(self, t: float) -> tuple[float, float, float, float, float, float]:
        self._i = (self._i + 1) % len(self._table)
        return self._table[self._i]


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def control_loop(clock: WallClock, monitor: SafetyMonitor, robot: BenchRobot,
                 stop: threading.Event, wakes: list[float]) -> None:  # fmt: skip
    period = 1.0 / CONTROL_HZ
    next_t = clock.now()
    while not stop.is_set():
        next_t += period
        clock.sleep_until(next_t)
        wakes.append(time.perf_counter())
        monitor.heartbeat()
        monitor.command(robot.pose().moved(dz=0.0))


def acknowledge(monitor: SafetyMonitor) -> None:
    stop = monitor.stopped
    if stop is not None:
        monitor.acknowledge(stop)


def halt_after(robot: BenchRobot, since_ns: int, timeout_s: float = 1.0) -> float | None:
    """ms from ``since_ns`` to the first halt after it, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        halt = next((h for h in reversed(robot.halts) if h >= since_ns), None)
        if halt is not None:
            earliest = min(h for h in robot.halts if h >= since_ns)
            return (earliest - since_ns) / 1e6
        time.sleep(0.0005)
    return None


def frozen_delays(emu: AtiRdtEmulator, monitor: SafetyMonitor, robot: BenchRobot,
                  n: int) -> list[float]:  # fmt: skip
    out = []
    for _ in range(n):
        acknowledge(monitor)
        time.sleep(0.05)  # fresh, varying records again
        start = time.perf_counter_ns()
        emu.freeze(0.2)
        delay = halt_after(robot, start)
        if delay is not None:
            out.append(delay)
        time.sleep(0.25)  # the freeze is over
    acknowledge(monitor)
    return out


def blocked_delays(monitor: SafetyMonitor, robot: BenchRobot, n: int) -> list[float]:
    out = []
    for _ in range(n):
        acknowledge(monitor)
        time.sleep(0.15)  # the loop ticks again
        robot.blocked_ns = 0
        robot.block.set()
        deadline = time.monotonic() + 1.0
        while robot.blocked_ns == 0 and time.monotonic() < deadline:
            time.sleep(0.0005)
        delay = halt_after(robot, robot.blocked_ns) if robot.blocked_ns else None
        robot.release.set()
        if delay is not None:
            out.append(delay)
    acknowledge(monitor)
    return out


def measure(
    stops: int, tmp: Path, freezes: int = 50, blocks: int = 30, viewer: LiveViewer | None = None
) -> dict[str, float | int]:
    clock = WallClock()
    robot = BenchRobot()
    limits = SafetyLimits.from_spec(SafetySpec(force_limit_n=10.0))  # the paper's limit
    monitor = SafetyMonitor(robot, limits, clock, max_speed_m_s=0.1,
                            watchdogs=WatchdogLimits(), threaded_halt=True)  # fmt: skip
    streams = Streams(monitor, SensorModel.from_spec(SensorModelSpec()), clock.to_ns)
    mcap = McapRecorder(tmp / "bench.mcap", to_ns=clock.to_ns,
                        metadata={"bench": {"name": "force_stop_latency"}})  # fmt: skip
    recorder: Recorder = mcap if viewer is None else viewer.tapped(mcap, clock)
    streams.begin(recorder, streams.model)
    latencies: list[float] = []
    missed = 0
    wakes: list[float] = []
    done = threading.Event()
    # a sensor's noise: a constant stream would be a frozen sensor (a cheap table, so
    # the emulator in this process costs what main's constant source did)
    with AtiRdtEmulator(NoisyWrench(), rate_hz=1000.0) as emu:
        params = {"host": "127.0.0.1", "port": emu.port, "rate_hz": 1000.0}
        with robot, AtiRdtSensor("ft", params, clock) as sensor, SafetyWatchdog(monitor):
            sensor.subscribe(streams.on_ft)
            loop = threading.Thread(target=control_loop,
                                    args=(clock, monitor, robot, done, wakes))  # fmt: skip
            loop.start()
            time.sleep(0.3)  # streaming settles
            for _ in range(stops):
                acknowledge(monitor)
                sent_before = len(emu.spike_sent_ns)
                emu.spike(SPIKE, records=1)
                deadline = time.monotonic() + 0.5
                while monitor.stopped is None and time.monotonic() < deadline:
                    time.sleep(0.0005)
                if monitor.stopped is None or len(emu.spike_sent_ns) <= sent_before:
                    missed += 1
                    continue
                sent = emu.spike_sent_ns[sent_before]
                latency = halt_after(robot, sent)  # the halter's thread may still be on it
                if latency is None:
                    missed += 1
                    continue
                latencies.append(latency)
                time.sleep(0.004)  # let the next records through before re-arming
            force_phase_wakes = len(wakes)  # the control-period figures are of this phase
            frozen = frozen_delays(emu, monitor, robot, freezes)
            blocked = blocked_delays(monitor, robot, blocks)
            done.set()
            robot.release.set()
            loop.join()
            rate = sensor.measured_rate_hz
            lost = sensor.stats().lost_records
    recorder.close()
    monitor.close()
    stats = mcap.stats
    live = {} if viewer is None else viewer.finish()
    periods = [(b - a) * 1000 for a, b in itertools.pairwise(wakes[:force_phase_wakes])]
    jitter = [abs(p - 1000 / CONTROL_HZ) for p in periods]
    return {
        "n": len(latencies),
        "p50_ms": round(percentile(latencies, 0.50), 3),
        "p99_ms": round(percentile(latencies, 0.99), 3),
        "max_ms": round(max(latencies), 3),
        "missed": missed,
        "ft_rate_hz": round(rate, 1),
        "lost_records": lost,
        "control_periods": len(periods),
        "control_period_mean_ms": round(statistics.fmean(periods), 3),
        "control_period_sd_ms": round(statistics.stdev(periods), 3),
        "control_period_p99_ms": round(percentile(periods, 0.99), 3),
        "control_jitter_p99_ms": round(percentile(jitter, 0.99), 3),
        "recorded_messages": stats.written,
        "dropped_messages": stats.dropped,
        "frozen_ft_n": len(frozen),
        "frozen_ft_p50_ms": round(percentile(frozen, 0.50), 3) if frozen else -1,
        "frozen_ft_p99_ms": round(percentile(frozen, 0.99), 3) if frozen else -1,
        "blocked_move_n": len(blocked),
        "blocked_move_p50_ms": round(percentile(blocked, 0.50), 3) if blocked else -1,
        "blocked_move_p99_ms": round(percentile(blocked, 0.99), 3) if blocked else -1,
        **live,
    }


RATIOS = ("p50_ms", "p99_ms", "control_period_sd_ms", "control_period_p99_ms",
          "control_jitter_p99_ms", "frozen_ft_p99_ms", "blocked_move_p99_ms")  # fmt: skip


def report(result: dict[str, float | int], label: str = "") -> None:
    tag = f"[{label}] " if label else ""
    print(f"{tag}force stops timed: {result['n']} (missed {result['missed']})")
    print(
        f"{tag}latency p50 {result['p50_ms']} ms, p99 {result['p99_ms']} ms, "
        f"max {result['max_ms']} ms"
    )
    print(f"{tag}F/T {result['ft_rate_hz']} Hz measured, {result['lost_records']} records lost")
    mean, sd = result["control_period_mean_ms"], result["control_period_sd_ms"]
    print(f"{tag}10 Hz control period: mean {mean} ms, SD {sd} ms, "
          f"p99 {result['control_period_p99_ms']} ms, "
          f"jitter p99 {result['control_jitter_p99_ms']} ms")  # fmt: skip
    print(f"{tag}frozen F/T → halt: p50 {result['frozen_ft_p50_ms']} ms, "
          f"p99 {result['frozen_ft_p99_ms']} ms (n {result['frozen_ft_n']})")  # fmt: skip
    print(f"{tag}blocked move_to → halt: p50 {result['blocked_move_p50_ms']} ms, "
          f"p99 {result['blocked_move_p99_ms']} ms (n {result['blocked_move_n']})")  # fmt: skip
    if "live_sent" in result:
        print(f"{tag}live outputs: {result['live_sent']} sent, "
              f"{result['live_dropped']} dropped; the viewer got "
              f"{result['viewer_foxglove_messages']} Foxglove messages and "
              f"{result['viewer_lsl_samples']} LSL samples")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stops", type=int, default=1000, help="force stops to time (≥ 1000)")
    ap.add_argument("--freezes", type=int, default=50, help="frozen-F/T stops to time")
    ap.add_argument("--blocks", type=int, default=30, help="blocked move_to stops to time")
    ap.add_argument("--json", action="store_true", help="one JSON object only")
    ap.add_argument("--live", action="store_true",
                    help="measure again with the live outputs and a connected viewer")  # fmt: skip
    ap.add_argument("--stall", action="store_true",
                    help="with --live: the viewer subscribes, then stops reading")  # fmt: skip
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        result = measure(args.stops, Path(tmp), args.freezes, args.blocks)
        live = None
        if args.live:
            (Path(tmp) / "live").mkdir()
            viewer = LiveViewer(stall=args.stall)
            live = measure(args.stops, Path(tmp) / "live", args.freezes, args.blocks, viewer)
    if live is None:
        if not args.json:
            report(result)
        print(json.dumps(result))
        return
    ratios = {k: round(float(live[k]) / float(result[k]), 2) for k in RATIOS if result[k] > 0}
    both = {"without": result, "with_live": live, "ratios": ratios}
    if not args.json:
        report(result, "no live outputs")
        report(live, "with a stalled viewer" if args.stall else "with a live viewer")
        print(f"with / without: {ratios}")
    print(json.dumps(both))


if __name__ == "__main__":
    main()
