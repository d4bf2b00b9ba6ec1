"""``trialrunner sensor stream``: live samples from a real sensor, for bring-up and checks.

Pick the sensor from a rig file (``--rig``; both sensors unless ``--role``) or name
one directly (``--touchboard PORT``, ``--ati-rdt HOST[:PORT]``, ``--ati-can CHANNEL``).
``--json`` prints one object per sample: ``{"t", "raw", "delta_c", "distance_cm", "in_range"}``
for capacitance — ΔC and the distance (rig calibration, else the paper's model)
once a baseline of the model's ``baseline_samples`` frames exists, null before —
and ``{"t", "fx", "fy", "fz", "tx", "ty", "tz"}`` in N and N·m for force/torque,
untared unless ``--tare`` (then relative to the mean of the first 50 samples).
Without ``--json`` a status line per sensor is printed about ten times a second.
The measured rate and the driver's counters go to stderr at the end.
"""

from __future__ import annotations

import argparse
import json
import queue
import sys
import time
from dataclasses import asdict, dataclass, field
from typing import Any

from trialrunner.clock import WallClock
from trialrunner.devices.base import DeviceError, StreamingSensor
from trialrunner.devices.registry import Role, backend_class
from trialrunner.drivers._common import DriverParamsError
from trialrunner.engine.params import SensorModel
from trialrunner.errors import InputError, Problem
from trialrunner.inputs.protocol.model import SensorModelSpec
from trialrunner.types import CapacitanceFrame, ForceSample

TARE_SAMPLES = 50
PRINT_PERIOD_S = 0.1
EXIT_OK, EXIT_FAILED = 0, 1

# CLI option for each driver parameter, so a bad value names what the user typed
OPTION_OF = {
    "port": "--touchboard",
    "electrode": "--electrode",
    "baudrate": "--baudrate",
    "host": "--ati-rdt",
    "counts_per_force": "--counts-per-force",
    "counts_per_torque": "--counts-per-torque",
    "channel": "--ati-can",
    "interface": "--interface",
    "bitrate": "--bitrate",
    "base_id": "--base-id",
    "rate_hz": "--rate-hz",
}


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "sensor",
        help="stream live samples from a sensor",
        description="Read a real sensor (or an emulator) through its driver, for bring-up "
        "and cabling checks; records nothing.",
    )
    sub = parser.add_subparsers(dest="sensor_command", metavar="ACTION")
    sub.required = True
    stream = sub.add_parser(
        "stream",
        help="print live samples and the measured rate",
        description="Print live samples of a Touch Board, an ATI Net F/T (RDT over UDP) or "
        "an ATI Net CAN sensor, or of a rig's sensors, with the measured sample rate; for "
        "capacitance also the distance the rig's model reads from it (marked when out of "
        "the sensing range). Runs until Ctrl-C or --seconds.",
    )
    which = stream.add_mutually_exclusive_group(required=True)
    which.add_argument("--rig", metavar="RIG", help="the sensors of a rig file")
    which.add_argument("--touchboard", metavar="PORT", help="Touch Board: device or pyserial URL")
    which.add_argument("--ati-rdt", metavar="HOST[:PORT]", help="Net F/T / Axia over UDP")
    which.add_argument("--ati-can", metavar="CHANNEL", help="Net CAN OEM on a CAN channel")
    stream.add_argument("--role", choices=["capacitive", "force_torque"], help="with --rig")
    stream.add_argument("--electrode", type=int, default=0, help="Touch Board electrode (0–12)")
    stream.add_argument("--baudrate", type=int, default=115200, help="Touch Board baud rate")
    stream.add_argument("--counts-per-force", type=float, help="RDT counts per N (box config)")
    stream.add_argument("--counts-per-torque", type=float, help="RDT counts per N·m")
    stream.add_argument("--interface", default="socketcan", help="python-can interface")
    stream.add_argument("--bitrate", type=int, default=250000, help="CAN bit rate")
    stream.add_argument("--base-id", type=lambda s: int(s, 0), default=0x20, help="CAN base ID")
    stream.add_argument("--rate-hz", type=float, help="CAN polling / nominal rate")
    stream.add_argument("--seconds", type=float, help="stop after this long (default: Ctrl-C)")
    stream.add_argument("--tare", action="store_true", help="F/T relative to the first samples")
    stream.add_argument("--json", action="store_true", help="one JSON object per sample")
    stream.set_defaults(func=run)


@dataclass
class Target:
    role: Role
    driver: str
    params: dict[str, Any]
    where: tuple[str, Any] | None = None  # (rig file, its document) to locate bad params
    model: SensorModel = field(default_factory=lambda: SensorModel.from_spec(SensorModelSpec()))


def targets(args: argparse.Namespace) -> list[Target]:
    if args.rig:
        return _rig_targets(args)
    if args.role:
        raise InputError("--role goes with --rig")
    if args.touchboard:
        params = {"port": args.touchboard, "electrode": args.electrode, "baudrate": args.baudrate}
        if args.rate_hz:
            params["nominal_rate_hz"] = args.rate_hz
        return [Target("capacitive", "touchboard", params)]
    if args.ati_rdt:
        host, _, port = (
            args.ati_rdt.rpartition(":") if ":" in args.ati_rdt else (args.ati_rdt, "", "")
        )
        needed = {"--counts-per-force": args.counts_per_force,
                  "--counts-per-torque": args.counts_per_torque}  # fmt: skip
        missing = [option for option, value in needed.items() if value is None]
        if missing:
            raise InputError(
                f"--ati-rdt needs {' and '.join(missing)} (from the box's config page)"
            )
        params = {"host": host, "counts_per_force": args.counts_per_force,
                  "counts_per_torque": args.counts_per_torque}  # fmt: skip
        if port:
            if not port.isdigit():
                raise InputError(f"--ati-rdt: port {port!r} is not a number")
            params["port"] = int(port)
        if args.rate_hz:
            params["rate_hz"] = args.rate_hz
        return [Target("force_torque", "ati-rdt", params)]
    params = {"channel": args.ati_can, "interface": args.interface, "bitrate": args.bitrate,
              "base_id": args.base_id}  # fmt: skip
    if args.rate_hz:
        params["rate_hz"] = args.rate_hz
    return [Target("force_torque", "ati-can", params)]


def _rig_targets(args: argparse.Namespace) -> list[Target]:
    from trialrunner.inputs.loader import load_rig

    loaded = load_rig(args.rig)
    rig = loaded.rig
    model = SensorModel.from_spec(rig.calibration or SensorModelSpec())
    roles: list[Role] = [args.role] if args.role else ["capacitive", "force_torque"]
    out = []
    for role in roles:
        spec = getattr(rig, role)
        if spec.driver == "sim":
            line, col = loaded.document.locate((role, "driver"))
            msg = "the 'sim' driver has no live samples to stream (use a real sensor's driver)"
            raise InputError([Problem(str(loaded.path), line, col, f"{role}.driver", msg)])
        where = (str(loaded.path), loaded.document)
        out.append(Target(role, spec.driver, dict(spec.params), where, model))
    return out


def _bad_params(target: Target, exc: DriverParamsError) -> InputError:
    if target.where is None:
        lines = [f"{OPTION_OF.get(path.split('.')[0], path)}: {msg}" for path, msg in exc.problems]
        return InputError("; ".join(lines))
    file, doc = target.where
    problems = []
    for path, msg in exc.problems:
        loc = (target.role, "params", *path.split("."))
        line, col = doc.locate(loc)
        problems.append(Problem(file, line, col, f"{target.role}.params.{path}", msg))
    return InputError(problems)


class Printer:
    """Turns samples into output lines, in the main thread (readers only enqueue)."""

    def __init__(self, model: SensorModel, tare: bool, as_json: bool) -> None:
        self.model = model
        self.tare = tare
        self.as_json = as_json
        self._baseline: list[int] = []
        self._bias: list[tuple[float, ...]] = []
        self.last: dict[str, str] = {}

    def capacitance(self, f: CapacitanceFrame) -> str:
        n = self.model.baseline_samples
        if len(self._baseline) < n:
            self._baseline.append(f.raw_counts)
        delta_c = distance_cm = None
        if len(self._baseline) == n:
            delta_c = sum(self._baseline) / n - f.raw_counts
            distance_cm = self.model.distance_m(delta_c) * 100.0
        range_cm = self.model.range_m * 100.0
        in_range = None if distance_cm is None else distance_cm <= range_cm
        if self.as_json:
            row = {"t": f.t, "raw": f.raw_counts, "delta_c": delta_c,
                   "distance_cm": distance_cm, "in_range": in_range}  # fmt: skip
            return json.dumps(row)
        if delta_c is None or distance_cm is None:
            return f"t={f.t:10.3f}  raw={f.raw_counts:4d}  baseline {len(self._baseline)}/{n}"
        # Past the sensing range the model's distance means nothing: say so, as the console does.
        shown = (
            f"{distance_cm:5.1f} cm" if in_range else f"> {range_cm:.0f} cm (out of sensing range)"
        )
        return f"t={f.t:10.3f}  raw={f.raw_counts:4d}  ΔC={delta_c:7.1f}  d={shown}"

    def force(self, s: ForceSample) -> str | None:
        values = (*s.force, *s.torque)
        if self.tare:
            if len(self._bias) < TARE_SAMPLES:
                self._bias.append(values)
                return None  # nothing to show until the tare exists
            bias = [sum(col) / len(self._bias) for col in zip(*self._bias, strict=True)]
            values = tuple(v - b for v, b in zip(values, bias, strict=True))
        if self.as_json:
            return json.dumps(
                {"t": s.t, **dict(zip(("fx", "fy", "fz", "tx", "ty", "tz"), values, strict=True))}
            )
        f, t = values[:3], values[3:]
        return (f"t={s.t:10.3f}  F=({f[0]:7.3f} {f[1]:7.3f} {f[2]:7.3f}) N  "
                f"T=({t[0]:7.4f} {t[1]:7.4f} {t[2]:7.4f}) N·m")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    if args.seconds is not None and args.seconds <= 0:
        raise InputError("--seconds must be positive")
    chosen = targets(args)
    clock = WallClock()  # t in the output: seconds since the stream started
    inbox: queue.Queue[tuple[str, Any]] = queue.Queue()
    sensors: list[tuple[Target, StreamingSensor[Any]]] = []
    for target in chosen:
        try:
            sensor = backend_class(target.role, target.driver)(target.role, target.params, clock)
        except DriverParamsError as exc:
            raise _bad_params(target, exc) from None
        key = target.role
        sensor.subscribe(lambda s, k=key: inbox.put((k, s)))
        sensor.subscribe_errors(lambda e, k=key: inbox.put((f"{k}!", e)))
        sensors.append((target, sensor))
    try:
        for target, sensor in sensors:
            sensor.open()
            sys.stderr.write(f"{target.role}: {target.driver} open ({_describe(sensor)})\n")
        counts = _pump(inbox, sensors, args)
    except DeviceError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return EXIT_FAILED
    finally:
        for _, sensor in sensors:
            sensor.close()
    for target, sensor in sensors:
        stats = getattr(sensor, "stats", None)
        extra = json.dumps(asdict(stats())) if callable(stats) else ""
        n = counts.get(target.role, 0)
        sys.stderr.write(f"{target.role}: {n} samples, {_rate(sensor):.1f} Hz measured {extra}\n")
    return EXIT_OK if all(counts.get(t.role, 0) for t, _ in sensors) else EXIT_FAILED


def _describe(sensor: StreamingSensor[Any]) -> str:
    cal = getattr(sensor, "calibration", None)
    if cal is not None:
        return f"firmware {cal.firmware}, units {cal.force_units}/{cal.torque_units}"
    return f"nominal {sensor.nominal_rate_hz:g} Hz"


def _rate(sensor: StreamingSensor[Any]) -> float:
    return float(getattr(sensor, "measured_rate_hz", 0.0))


def _pump(
    inbox: queue.Queue[tuple[str, Any]],
    sensors: list[tuple[Target, StreamingSensor[Any]]],
    args: argparse.Namespace,
) -> dict[str, int]:
    printers: dict[str, Printer] = {
        t.role: Printer(t.model, args.tare, args.json) for t, _ in sensors
    }
    counts: dict[str, int] = {}
    latest: dict[str, str] = {}
    end = time.monotonic() + args.seconds if args.seconds else None
    next_print = time.monotonic()
    out = sys.stdout
    try:
        while end is None or time.monotonic() < end:
            try:
                key, item = inbox.get(timeout=0.05)
            except queue.Empty:
                key, item = "", None
            if key.endswith("!"):
                sys.stderr.write(f"{key[:-1]}: {item}\n")
            elif key:
                counts[key] = counts.get(key, 0) + 1
                p = printers[key]
                line = p.capacitance(item) if key == "capacitive" else p.force(item)
                if line is not None and args.json:
                    out.write(line + "\n")
                elif line is not None:
                    latest[key] = line
            if not args.json and time.monotonic() >= next_print and latest:
                next_print = time.monotonic() + PRINT_PERIOD_S
                rates: dict[str, float] = {t.role: _rate(s) for t, s in sensors}
                for role, line in latest.items():
                    out.write(f"{role:<12} {line}  ({rates[role]:6.1f} Hz)\n")
                out.flush()
                latest.clear()
    except KeyboardInterrupt:
        pass  # Ctrl-C ends the stream; the devices are closed by the caller
    out.flush()
    return counts
