"""Speed of the sim rig alone: both sensors at 100 Hz over a moving robot (JSON figures).

Not a test (no timed assertions): run ``python tests/sim/bench_sim.py [sim_seconds]``
and read ``us_per_sample``: CPU time per published device sample, including the
SimClock's event handling, the world's physics and the sample objects, with a
subscriber that only counts. The robot pulls along the arm at 10 Hz as in a trial.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sim_harness import load_protocol

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.rig import Workcell
from trialrunner.sim.devices import (
    SimCapacitiveSensor,
    SimContext,
    SimForceTorqueSensor,
    SimRobot,
)
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.world import SimWorld
from trialrunner.types import Pose


def main() -> None:
    sim_s = float(sys.argv[1]) if len(sys.argv) > 1 else 600.0
    protocol = load_protocol()
    p = sample_participant(1, 1)
    trial = next(
        t for t in plan_session(protocol, p.entry.id, 1, 1).trials if t.block == "tilt-gown"
    )
    clock = SimClock()
    world = SimWorld(clock, p, Workcell(), 1, protocol.garments, protocol.clothing)
    ctx = SimContext(clock, world)
    robot = SimRobot("robot", {}, ctx)
    cap = SimCapacitiveSensor("cap", {"rate_hz": 100}, ctx)
    ft = SimForceTorqueSensor("ft", {"rate_hz": 100}, ctx)
    count = [0]

    def counter(_: object) -> None:
        count[0] += 1

    cap.subscribe(counter)
    ft.subscribe(counter)
    for d in (robot, cap, ft):
        d.open()
    x0, y0, z0 = robot.pose().position
    t0 = time.process_time()
    n = 0
    while clock.now() < sim_s:
        world.begin_trial(trial, n)
        robot.move_to(Pose((x0, y0, z0)))
        clock.sleep_until(clock.now() + 1.0)
        for k in range(150):  # a 15 s pull along the arm at 10 Hz, 6 cm above the fist
            robot.move_to(Pose((x0 + 0.005 * k, y0, z0 - 0.19)))
            clock.sleep_until(clock.now() + 0.1)
        world.end_trial()
        n += 1
    cpu = time.process_time() - t0
    for d in (robot, cap, ft):
        d.close()
    print(
        json.dumps(
            {
                "sim_seconds": round(clock.now(), 1),
                "samples": count[0],
                "cpu_seconds": round(cpu, 3),
                "us_per_sample": round(1e6 * cpu / count[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
