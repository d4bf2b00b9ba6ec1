"""Fit the sudden arm movements to the paper's contacts in the arm-motion demos.

Runs only the three demos (gown tilt, long-sleeve, cardigan) for simulated
participants through the real engine (``validate_sim.run_job``), at each candidate
setting of the ``behaviour.sudden_*`` constants and each seed, and prints what the
paper reports: contacts per demo, participants with a contact, the longest contact
and the peak force of each (the F/T sensor's reading, from the simulated physics).
The paper (Erickson et al. 2018): the gown demo made 3 contacts with 2 of the 10
participants, 0.1-0.4 s, under 5 N (one under 0.5 N); the cardigan demo 2 contacts
shorter than 0.4 s, under 2 N.

    python bench/fit_sudden.py [--participants 10] [--seeds 0,1,2,3] [--workers 2]
        [--set behaviour.sudden_rate_per_min=3 ...]   # one candidate (default: shipped)

Each ``--set`` adds to the candidate (JSON values: ``[0.04,0.06]`` for a pair).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import validate_sim as v

from trialrunner.sim.constants import DEFAULT, parse_override

PAPER_LIMIT_N = {"tilt": 5.0, "long-sleeve": 5.0, "cardigan": 2.0}


def demos(overrides: dict[str, Any], seed: int, participants: int, workers: int) -> list[v.Row]:
    jobs = [v.Job(n, seed, tuple(overrides.items()), True, calibrate=False, only=("demo",))
            for n in range(1, participants + 1)]  # fmt: skip
    return v.run_study(jobs, workers)


def summary(rows: list[v.Row]) -> dict[str, dict[str, Any]]:
    out = {}
    for cond in v.DEMOS:
        rs = [r for r in rows if r.kind == "demo" and r.condition == cond]
        cs = [c for r in rs for c in r.contacts]
        out[cond] = {
            "trials": len(rs),
            "contacts": len(cs),
            "people": len({r.number for r in rs if r.contacts}),
            "longest_s": max((c[0] for c in cs), default=None),
            "peaks_n": sorted(round(c[1], 2) for c in cs),
            "force_stops": sum(r.stop == "force_limit" for r in rs),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=10)
    ap.add_argument("--seeds", default="0,1,2,3")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
    args = ap.parse_args()
    overrides = dict(parse_override(s) for s in args.set)
    DEFAULT.with_overrides(overrides)  # a bad name or value fails here, before any run
    shown = {k: DEFAULT.with_overrides(overrides).get(k) for k in
             ("behaviour.sudden_rate_per_min", "behaviour.sudden_amplitude_range_m",
              "behaviour.sudden_speed_range_m_s", "behaviour.sudden_hold_range_s",
              "behaviour.sudden_p_up")}  # fmt: skip
    print("candidate:", json.dumps(shown))
    total: dict[str, list[Any]] = {c: [] for c in v.DEMOS}
    for seed in (int(s) for s in args.seeds.split(",")):
        t0 = time.perf_counter()
        s = summary(demos(overrides, seed, args.participants, args.workers))
        print(f"seed {seed} ({time.perf_counter() - t0:.0f} s):")
        for cond, x in s.items():
            total[cond].append(x)
            print(f"  {cond:>12}: {x['contacts']} contacts in {x['trials']} trials, "
                  f"{x['people']} people, longest {v._fmt(x['longest_s'])} s, "
                  f"peaks {x['peaks_n']} N, force stops {x['force_stops']}")  # fmt: skip
    print("over the seeds:")
    for cond, xs in total.items():
        peaks = [p for x in xs for p in x["peaks_n"]]
        over = sum(p >= PAPER_LIMIT_N[cond] for p in peaks)
        longest = max((x["longest_s"] for x in xs if x["longest_s"] is not None), default=None)
        print(f"  {cond:>12}: {sum(x['contacts'] for x in xs) / len(xs):.1f} contacts per "
              f"run of {xs[0]['trials']} (per seed {[x['contacts'] for x in xs]}), "
              f"longest {v._fmt(longest)} s, peak {max(peaks, default=0):.2f} N, "
              f"{over} of {len(peaks)} at or over {PAPER_LIMIT_N[cond]:g} N")  # fmt: skip


if __name__ == "__main__":
    main()
