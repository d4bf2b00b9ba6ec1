"""Speed of the sim rig alone: both sensors at 100 Hz over a moving robot (JSON figures).

Not a test (no timed assertions): run ``python tests/sim/bench_sim.py`` and read
``us_per_sample``, the wall time per published device sample including the
SimClock's event handling, the world's physics and the sample objects.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sim_harness import Rig, load_protocol

from trialrunner.protocol.plan import plan_session
from trialrunner.sim.participants import sample_participant
from trialrunner.types import Pose


def main() -> None:
    sim_s = float(sys.argv[1]) if len(sys.argv) > 1 else 600.0
    protocol = load_protocol()
    p = sample_participant(1, 1)
    plan = plan_session(protocol, p.entry.id, 1, 1)
    rig = Rig(p, protocol, 1)
    count = [0]
    rig.cap.subscribe(lambda f: count.__setitem__(0, count[0] + 1))
    rig.ft.subscribe(lambda s: count.__setitem__(0, count[0] + 1))
    trial = next(t for t in plan.trials if t.block == "tilt-gown")
    world = rig.world
    t0 = time.process_time()
    x0, y0, z0 = rig.robot.pose().position
    step = 0
    while rig.clock.now() < sim_s:
        world.begin_trial(trial, step)
        for k in range(150):  # a 15 s pull along the arm at 10 Hz
            rig.robot.move_to(Pose((x0 + 0.005 * k, y0, z0 - 0.2)))
            rig.sleep(0.1)
        world.end_trial()
        rig.robot.move_to(Pose((x0, y0, z0)))
        rig.sleep(1.0)
        step += 1
    wall = time.process_time() - t0
    rig.close()
    print(
        json.dumps(
            {
                "sim_seconds": round(rig.clock.now(), 1),
                "samples": count[0],
                "wall_seconds": round(wall, 3),
                "us_per_sample": round(1e6 * wall / count[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
