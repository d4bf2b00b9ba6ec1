"""``trialrunner emulate DEVICE``: a device emulator, or a whole rehearsal, in the foreground.

For demos, rehearsals (``rigs/emulated.yaml``) and bring-up without hardware. The
sensor emulators (Touch Board, ATI RDT, ATI CAN, Net F/T CAN) and the rosbridge
robot server each speak the device's real bytes on the real transport and print
where to connect; ``emulate session`` rehearses a whole protocol against them.

Faults are injected on demand: type a command (``help`` lists them) on stdin, or
schedule them with ``--fault "SECONDS COMMAND"`` (repeatable), e.g. ``--fault "5
disconnect 2"``. An emulator runs until Ctrl-C or ``--seconds``.

The ``virtual`` python-can interface is in-process only: to reach an ``ati-can``
emulator from another process use a shared bus, e.g. ``--interface socketcan
--channel vcan0`` (``ip link add vcan0 type vcan``) or ``--interface udp_multicast
--channel 239.74.163.2`` (needs the ``msgpack`` package).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from functools import partial
from pathlib import Path
from typing import Any

from trialrunner.cli.helptext import fault_help, plain, session_fault_help
from trialrunner.cli.verdict import session_verdict, terminal_prompt
from trialrunner.errors import InputError
from trialrunner.live.outputs import add_arguments, options_from

EXIT_OK = 0


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "emulate",
        help="emulate the lab's devices or rehearse a whole session against them",
        description=plain(__doc__),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="emulator", metavar="DEVICE")
    sub.required = True

    def device(name: str, summary: str, detail: str) -> argparse.ArgumentParser:
        p: argparse.ArgumentParser = sub.add_parser(
            name, help=summary, description=f"{summary}. {detail}"
        )
        p.more_help = fault_help(name)  # type: ignore[attr-defined]
        return p

    tb = device(
        "touchboard",
        "Touch Board DataStream on a pty (or TCP)",
        "Prints the serial URL to connect to (a pty path, or socket://127.0.0.1:PORT); the "
        "touchboard driver reads it exactly as the real board over USB.",
    )
    tb.add_argument("--link", type=Path, help="make this symlink point at the pty")
    tb.add_argument("--tcp", type=int, metavar="PORT", help="serve socket://127.0.0.1:PORT")
    tb.add_argument("--rate-hz", type=float, default=50.0, help="frames per second")
    tb.add_argument("--electrode", type=int, default=0, help="the wired electrode (0–12)")
    _common(tb)

    rdt = device(
        "ati-rdt",
        "Net F/T RDT server on UDP 127.0.0.1",
        "Answers RDT requests (start/stop streaming) and streams 36-byte records.",
    )
    rdt.add_argument("--port", type=int, default=49152, help="UDP port (0: any free)")
    rdt.add_argument("--rate-hz", type=float, default=1000.0, help="records per second")
    _counts(rdt)
    _common(rdt)

    cn = device(
        "ati-can",
        "Net CAN OEM board on a python-can bus",
        "Answers the board's request frames on the bus (see the module help for shared buses).",
    )
    cn.add_argument("--interface", default="virtual", help="python-can interface")
    cn.add_argument("--channel", required=True, help="bus channel (e.g. vcan0)")
    cn.add_argument("--base-id", type=lambda s: int(s, 0), default=0x20, help="7-bit base ID")
    _common(cn)

    nf = device(
        "netft-can",
        "Net F/T box CAN protocol (assumed layout)",
        "The frame layout is partly assumed: check it against the box's manual.",
    )
    nf.add_argument("--interface", default="virtual", help="python-can interface")
    nf.add_argument("--channel", required=True, help="bus channel (e.g. vcan0)")
    nf.add_argument("--base-id", type=lambda s: int(s, 0), default=0x1B0, help="11-bit base ID")
    _counts(nf)
    _common(nf)

    rb = device(
        "rosbridge",
        "rosbridge v2 WebSocket server backed by the simulated arm",
        "Serves the topics and services a rosbridge robot adapter uses, on 127.0.0.1.",
    )
    rb.add_argument(
        "--port",
        type=int,
        help="TCP port on 127.0.0.1 (0: any free; default: the rig's URL's, else 9090)",
    )
    rb.add_argument("--rig", type=Path,
                    help="serve the topics this rig's rosbridge robot names")  # fmt: skip
    _common(rb)

    rehearse = (
        "rehearse a protocol in real time: emulated sensors and the sim robot, or "
        "(robot-in-the-loop) a real robot with simulated sensors"
    )
    se = sub.add_parser(
        "session",
        help=rehearse,
        description=f"{rehearse[0].upper()}{rehearse[1:]}. The real drivers read the "
        "emulators' bytes; a simulated operator answers and acknowledges. Progress goes to "
        "stderr; the session folder is printed at the end.",
    )
    se.more_help = session_fault_help
    se.add_argument("protocol", nargs="?", type=Path, metavar="PROTOCOL", help="protocol file")
    # The form before the other commands' positional protocol; still accepted.
    se.add_argument("--protocol", dest="protocol_option", type=Path, help=argparse.SUPPRESS)
    se.add_argument("--rig", type=Path, default=Path("rigs/emulated.yaml"), help="rehearsal rig")
    se.add_argument("--out", type=Path, help="data folder (default: a new folder in runs/)")
    who = se.add_mutually_exclusive_group()
    who.add_argument("--participant", metavar="ID", help="the simulated participant (SIM01 …)")
    who.add_argument("--number", type=int, help="simulated participant number (default 1)")
    se.add_argument("--seed", type=int, default=0, help="simulation seed")
    se.add_argument("--trials", type=int, help="only the first N planned trials")
    se.add_argument("--attempts", type=int, help="stop after N attempts")
    se.add_argument("--session", type=int, default=1, metavar="N",
                    help="which of the participant's sessions (format /2 designs with "
                    "several; default 1)")  # fmt: skip
    se.add_argument("--fault", action="append", default=[], metavar='"T DEVICE COMMAND"',
                    help="e.g. '8 touchboard disconnect 1' (session s; repeatable)")  # fmt: skip
    add_arguments(se.add_argument_group("live outputs"))
    se.set_defaults(func=run_session)


def _counts(p: argparse.ArgumentParser) -> None:
    """The box's calibration scale, as its configuration page shows it."""
    p.add_argument("--counts-per-force", type=float, default=1_000_000,
                   help="counts per N the box reports (default 1000000)")  # fmt: skip
    p.add_argument("--counts-per-torque", type=float, default=1_000_000,
                   help="counts per N·m the box reports (default 1000000)")  # fmt: skip


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, help="stop after this long")
    p.add_argument("--fault", action="append", default=[], metavar='"T COMMAND"',
                   help="inject COMMAND at T seconds (repeatable)")  # fmt: skip
    p.add_argument("--seed", type=int, default=0, help="seed of the synthetic signal")
    p.set_defaults(func=run)


def _schedule(items: list[str]) -> list[tuple[float, str]]:
    out = []
    for item in items:
        when, _, command = item.strip().partition(" ")
        try:
            t = float(when)
        except ValueError:
            raise InputError(f"--fault {item!r}: expected 'SECONDS COMMAND'") from None
        if t < 0 or not command.strip():
            raise InputError(f"--fault {item!r}: expected 'SECONDS COMMAND'")
        out.append((t, command.strip()))
    return sorted(out)


def _build(args: argparse.Namespace) -> Any:
    from trialrunner.emulators.ati_can import AtiCanEmulator
    from trialrunner.emulators.ati_rdt import AtiRdtEmulator
    from trialrunner.emulators.netft_can import NetFtCanEmulator
    from trialrunner.emulators.touchboard import TouchBoardEmulator

    try:
        if args.emulator == "rosbridge":
            from trialrunner.emulators.rosbridge import RosbridgeEmulator, setup_for_rig, url_port

            setup, port = None, args.port
            if args.rig is not None:
                setup, url = setup_for_rig(args.rig)
                if port is None:
                    port = url_port(url)
            return RosbridgeEmulator(setup, port=9090 if port is None else port)
        if args.emulator == "touchboard":
            if args.link is not None and args.tcp is not None:
                raise InputError("--link is for the pty; --tcp serves a socket instead")
            return TouchBoardEmulator(
                electrode=args.electrode, rate_hz=args.rate_hz, seed=args.seed, link=args.link,
                transport="tcp" if args.tcp is not None else "pty", tcp_port=args.tcp or 0,
            )  # fmt: skip
        if args.emulator == "ati-rdt":
            return AtiRdtEmulator(
                port=args.port, rate_hz=args.rate_hz, seed=args.seed,
                counts_per_force=args.counts_per_force, counts_per_torque=args.counts_per_torque,
            )  # fmt: skip
        if args.emulator == "netft-can":
            return NetFtCanEmulator(
                interface=args.interface, channel=args.channel, base_id=args.base_id,
                counts_per_force=args.counts_per_force, counts_per_torque=args.counts_per_torque,
                seed=args.seed,
            )  # fmt: skip
        return AtiCanEmulator(
            interface=args.interface, channel=args.channel, base_id=args.base_id, seed=args.seed
        )
    except (ValueError, OSError) as exc:
        raise InputError(f"emulate {args.emulator}: {exc}") from None


def _where(emulator: Any, args: argparse.Namespace) -> str:
    if args.emulator == "touchboard":
        return f"touchboard DataStream on {emulator.port}"
    if args.emulator == "rosbridge":
        s = emulator.setup
        halt = f", halt service {s.halt_service}" if s.halt_service else ""
        return (
            f"rosbridge on {emulator.url}: commands {s.command_topic} ({s.command_type}), "
            f"state {s.state_topic} in {s.frame_id}{halt}"
        )
    if args.emulator == "ati-rdt":
        return f"ati-rdt on udp://{emulator.address} (counts/force {args.counts_per_force:g})"
    return f"{args.emulator} base 0x{args.base_id:02x} on {args.interface}:{args.channel}"


def run(args: argparse.Namespace) -> int:
    from trialrunner.emulators.faults import BY_DEVICE, apply_fault, usage

    if args.seconds is not None and args.seconds <= 0:
        raise InputError("--seconds must be positive")
    schedule = _schedule(args.fault)
    known = BY_DEVICE[args.emulator]
    for _, command in schedule:  # reject a bad schedule before opening anything
        name = command.split()[0].lower()
        if name not in known:
            raise InputError(
                f"--fault {command!r}: unknown fault {name!r}; one of: {', '.join(known)}"
            )
    emulator = _build(args)
    lock = threading.Lock()

    def inject(command: str) -> None:
        with lock:
            try:
                done = apply_fault(emulator, command)
            except ValueError as exc:
                sys.stderr.write(f"{exc}\n")
                return
        sys.stderr.write(f"[{time.monotonic() - t0:7.2f} s] fault: {done}\n")

    try:
        emulator.start()
    except OSError as exc:
        raise InputError(f"emulate {args.emulator}: {exc}") from None
    t0 = time.monotonic()
    print(_where(emulator, args), flush=True)
    if getattr(args, "interface", None) == "virtual":
        sys.stderr.write(
            "note: a 'virtual' bus is only visible inside this process; for another process "
            "use socketcan (vcan0) or udp_multicast\n"
        )
    sys.stderr.write("type a fault command ('help' lists them), Ctrl-C to stop\n")
    reader = threading.Thread(
        target=_read_commands, args=(inject, lambda: usage(emulator)), daemon=True
    )
    reader.start()
    try:
        end = t0 + args.seconds if args.seconds else None
        while end is None or time.monotonic() < end:
            now = time.monotonic() - t0
            while schedule and schedule[0][0] <= now:
                inject(schedule.pop(0)[1])
            time.sleep(0.01)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.stop()
    return EXIT_OK


def _read_commands(inject: Any, help_text: Any) -> None:
    """Fault commands typed on stdin; end of input just ends the reading."""
    with contextlib.suppress(ValueError, OSError):  # stdin closed under us
        for line in sys.stdin:
            command = line.strip()
            if command in ("help", "?"):
                sys.stderr.write(help_text() + "\n")
            elif command:
                inject(command)


def _say(line: str) -> None:
    sys.stderr.write(line + "\n")


def run_session(args: argparse.Namespace) -> int:
    """Exit 0 only when the plan ran (``cli/verdict.py``), 1 otherwise with the reason."""
    from trialrunner.cli.output import check_output_dir
    from trialrunner.modes.emulated_rehearsal import RehearsalJob, run_rehearsal

    _resolve_session_arguments(args)
    check_output_dir(args.out)  # before any emulator or device starts
    for name in ("number", "trials", "attempts", "session"):
        value = getattr(args, name)
        if value is not None and value < 1:
            raise InputError(f"--{name} must be at least 1")
    from trialrunner.inputs.fault_spec import parse_timed

    faults = []
    for item in args.fault:
        try:
            faults.append(parse_timed(item))
        except ValueError as exc:
            raise InputError(f"--fault {exc}") from None
    if _robot_in_the_loop(args.rig):
        return _run_robot_rehearsal(args, faults)
    job = RehearsalJob(
        protocol=args.protocol, rig=args.rig, out=args.out, number=args.number, seed=args.seed,
        trials=args.trials, attempts=args.attempts, faults=tuple(faults),
        live=options_from(args), session=args.session,
    )  # fmt: skip
    from trialrunner.cli.progress import Reporter

    sys.stderr.write("rehearsal: real time, emulated Touch Board and ATI RDT, simulated robot\n")
    with Reporter("rehearsal", 0, "trials done") as progress:
        say = partial(progress.console.print, markup=False, highlight=False, soft_wrap=True)
        folder = run_rehearsal(job, progress.update, announce=say)
    code, verdict = session_verdict(folder)
    sys.stderr.write(f"rehearsal {'complete' if code == 0 else 'NOT complete'}: "
                     f"{progress.done} of {progress.total} trials done; {verdict}\n")  # fmt: skip
    print(folder)
    return code


def _resolve_session_arguments(args: argparse.Namespace) -> None:
    """PROTOCOL (or the older --protocol), --participant SIMnn or --number, and the
    default --out, as ``dry-run`` takes them."""
    from trialrunner.cli.output import new_run_dir
    from trialrunner.sim.participants import parse_sim_id

    if args.protocol is not None and args.protocol_option is not None:
        raise InputError("give the protocol once: PROTOCOL or --protocol, not both")
    args.protocol = args.protocol or args.protocol_option
    if args.protocol is None:
        raise InputError("emulate session: a PROTOCOL file is required")
    if args.participant is not None:
        try:
            args.number = parse_sim_id(args.participant)
        except ValueError as exc:
            raise InputError(f"--participant: {exc}") from None
    elif args.number is None:
        args.number = 1
    args.out = args.out or new_run_dir("rehearsal")


def _robot_in_the_loop(rig_path: Path) -> bool:
    from trialrunner.inputs.loader import load_rig
    from trialrunner.inputs.rig_kinds import is_robot_in_the_loop

    return is_robot_in_the_loop(load_rig(rig_path).rig)


def _run_robot_rehearsal(args: argparse.Namespace, faults: list[Any]) -> int:
    from trialrunner.devices.base import DeviceError
    from trialrunner.modes.robot_rehearsal import LoopJob, run_robot_rehearsal

    if faults:
        raise InputError(
            "--fault: a robot-in-the-loop rehearsal has no emulators to inject into; "
            "inject at the robot (e.g. the prompt of `trialrunner emulate rosbridge`)"
        )
    job = LoopJob(
        protocol=args.protocol, rig=args.rig, out=args.out, number=args.number, seed=args.seed,
        trials=args.trials, attempts=args.attempts, live=options_from(args),
        session=args.session,
    )  # fmt: skip
    sys.stderr.write(
        "REHEARSAL (robot in the loop): the real robot moves; simulated participant and "
        "sensors, wall clock. Keep a hand on the emergency stop.\n"
    )
    try:
        folder = run_robot_rehearsal(job, announce=_say, prompt=terminal_prompt)
    except DeviceError as exc:
        sys.stderr.write(f"rehearsal: the robot could not be opened: {exc}\nNothing was written.\n")
        return 1
    code, verdict = session_verdict(folder)
    sys.stderr.write(f"rehearsal {'complete' if code == 0 else 'NOT complete'}: {verdict}\n")
    print(folder)
    return code
