"""``trialrunner robot check|jog``: bring up a real arm (docs/robots.md).

``check`` connects to the rig's robot, watches its measured pose for a second and
moves nothing; it prints the pose, the state rate and every problem found (the
tool's orientation against the rig's, the workcell against the workspace), exit 1
if anything is off. ``jog`` makes one small vertical move (at most 5 cm, 2 cm/s)
through the safety monitor after asking for confirmation (``--yes`` skips it).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError

EXIT_OK, EXIT_FAILED = 0, 1


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "robot",
        help="bring up a real arm: check it, jog it",
        description="Bring up a rig's real arm before a session: check its connection and "
        "state without moving it, then one small move through the safety gate.",
    )
    sub = parser.add_subparsers(dest="robot_command", metavar="ACTION")
    sub.required = True
    ck = sub.add_parser(
        "check",
        help="connect and report the arm's state; moves nothing",
        description="Connect to the rig's robot and report its tool pose, state rate, "
        "frame and command interface, with every problem found. Sends no motion command. "
        "Exit 0 if the arm is ready, 1 otherwise.",
    )
    ck.add_argument("--rig", type=Path, required=True, help="rig file")
    ck.add_argument("--json", action="store_true", help="one JSON object on stdout")
    ck.set_defaults(func=run_check)
    jg = sub.add_parser(
        "jog",
        help="one small vertical move through the safety gate",
        description="Move the tool straight up or down by --dz-cm (at most 5 cm either way) "
        "at 2 cm/s or the rig's speed limit if lower, every setpoint through the safety "
        "monitor; asks to confirm the start and target poses first (--yes skips it; off a "
        "terminal, --yes is required).",
    )
    jg.add_argument("--rig", type=Path, required=True, help="rig file")
    jg.add_argument("--dz-cm", type=float, required=True, help="how far up (+) or down (-), cm")
    jg.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    jg.add_argument("--json", action="store_true", help="one JSON object on stdout")
    jg.set_defaults(func=run_jog)


def _pose_text(p: Any) -> str:
    x, y, z = p.position
    return f"({x:.4f}, {y:.4f}, {z:.4f}) m, q = [{', '.join(f'{c:.3f}' for c in p.orientation)}]"


def run_check(args: argparse.Namespace) -> int:
    from trialrunner.inputs.loader import load_rig
    from trialrunner.modes.bringup import check

    rig = load_rig(args.rig)
    report = check(rig)
    if args.json:
        print(json.dumps(report.to_json()))
    else:
        print(f"robot {rig.rig.robot.driver} ({rig.rig.id}): "
              f"{'connected' if report.connected else 'NOT connected'}")  # fmt: skip
        if report.pose is not None:
            print(f"  tool pose in {report.frame_id}: {_pose_text(report.pose)}")
        if report.state_rate_hz is not None:
            print(f"  state rate: {report.state_rate_hz:.1f} Hz")
        for problem in report.problems:
            print(f"  problem: {problem}")
        print("  ok: nothing moved" if report.ok else "  NOT ok: fix the above before jogging")
    return EXIT_OK if report.ok else EXIT_FAILED


def run_jog(args: argparse.Namespace) -> int:
    from trialrunner.devices.base import DeviceError
    from trialrunner.inputs.loader import load_rig
    from trialrunner.modes.bringup import JOG_MAX_CM, check, jog

    dz = args.dz_cm
    if not math.isfinite(dz) or dz == 0 or abs(dz) > JOG_MAX_CM:
        raise InputError(
            f"--dz-cm {dz:g}: must be non-zero and at most {JOG_MAX_CM:g} cm either way"
        )
    rig = load_rig(args.rig)
    report = check(rig)
    if not report.ok:
        for problem in report.problems:
            sys.stderr.write(f"robot check: {problem}\n")
        sys.stderr.write("jog refused: `trialrunner robot check` must pass first\n")
        return EXIT_FAILED
    if not args.yes and not sys.stdin.isatty():
        sys.stderr.write("jog refused: confirm at a terminal, or pass --yes\n")
        return EXIT_FAILED

    def confirm(start: Any, target: Any) -> bool:
        sys.stderr.write(f"from {_pose_text(start)}\n  to {_pose_text(target)}\n")
        if args.yes:
            return True
        sys.stderr.write(
            f"Move the robot {dz:+g} cm in z? Keep a hand on the emergency stop. [y/N] "
        )
        sys.stderr.flush()
        return sys.stdin.readline().strip().lower() in ("y", "yes")

    try:
        result = jog(rig, dz, confirm)
    except DeviceError as exc:
        sys.stderr.write(f"jog: {exc}\n")
        return EXIT_FAILED
    if result is None:
        sys.stderr.write("not confirmed: nothing moved\n")
        return EXIT_FAILED
    end = result.end
    if args.json:
        out = {"ok": result.ok, "stop": result.stop, "dz_cm": dz,
               "start_z": result.start.z, "target_z": result.target.z,
               "end_z": None if end is None else end.z, "miss_m": result.miss_m,
               "tolerance_m": result.tolerance_m}  # fmt: skip
        print(json.dumps(out))
    else:
        print(f"arrived at {_pose_text(end)}" if end is not None else "no pose after the move")
        if result.stop is not None:
            print(f"stopped: {result.stop}")
        elif not result.ok:
            miss_mm = (result.miss_m or 0.0) * 1000
            print(
                f"did not settle within {result.tolerance_m * 1000:g} mm of the target "
                f"({miss_mm:.2f} mm off): the arm is not following its setpoints, or its "
                "position_resolution_m is finer than it settles"
            )
    return EXIT_OK if result.ok else EXIT_FAILED
