"""``trialrunner devices``: the device backends installed and the ports this machine sees.

Backends are every driver a rig may name, per role, the built-in ones and a lab's
plugins (``trialrunner.devices`` entry points, ``devices/registry.py``).

Serial ports come from ``serial.tools.list_ports`` (device, USB VID:PID, description);
CAN channels from ``can.detect_available_configs`` (only interfaces whose drivers
are installed and that can enumerate themselves, e.g. socketcan, pcan, kvaser).
"""

from __future__ import annotations

import argparse
import json
import logging
from typing import Any

from rich.console import Console


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "devices",
        help="list device backends (plugins too), serial ports and CAN interfaces",
        description="List the device backends a rig can name (the built-in ones and installed "
        "plugins), the serial ports on this machine (with USB IDs) and the python-can "
        "interfaces that answer. Opens no device.",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object on stdout")
    parser.add_argument(
        "--can-interface",
        action="append",
        metavar="NAME",
        help="only probe this python-can interface (repeatable; default: all installed)",
    )
    parser.set_defaults(func=run)


def serial_ports() -> list[dict[str, Any]]:
    from serial.tools import list_ports

    ports = []
    for p in sorted(list_ports.comports(), key=lambda p: p.device):
        usb = f"{p.vid:04X}:{p.pid:04X}" if p.vid is not None and p.pid is not None else None
        ports.append(
            {
                "device": p.device,
                "usb": usb,
                "description": p.description if p.description != "n/a" else "",
                "serial_number": p.serial_number,
                "manufacturer": p.manufacturer,
            }
        )
    return ports


def can_channels(interfaces: list[str] | None) -> list[dict[str, Any]]:
    import can

    # python-can logs every backend whose vendor library is missing: not news here
    log = logging.getLogger("can")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        found = can.detect_available_configs(interfaces=interfaces)
    finally:
        log.setLevel(level)
    return [
        {"interface": str(c.get("interface")), "channel": str(c.get("channel"))}
        for c in found
        if c.get("interface") != "virtual"  # in-process only: not a device
    ]


def backends() -> dict[str, dict[str, str]]:
    """Every registered backend per role: name -> ``module:Class`` (plugins included)."""
    from trialrunner.devices.registry import BACKENDS, available

    return {role: dict(sorted(available(role).items())) for role in BACKENDS}


def run(args: argparse.Namespace) -> int:
    ports = serial_ports()
    channels = can_channels(args.can_interface)
    drivers = backends()
    if args.json:
        print(json.dumps({"backends": drivers, "serial": ports, "can": channels}))
        return 0
    console = Console(highlight=False)
    console.print("[bold]Device backends[/bold] (a rig's driver names)")
    for role, table in drivers.items():
        console.print(f"  {role:<13} {', '.join(table)}")
    console.print(f"[bold]Serial ports[/bold] ({len(ports)})")
    for p in ports:
        usb = p["usb"] or "-"
        console.print(f"  {p['device']:<24} {usb:<10} {p['description']}")
    if not ports:
        console.print("  none found")
    console.print(f"[bold]CAN interfaces[/bold] ({len(channels)})")
    for c in channels:
        console.print(f"  {c['interface']:<14} {c['channel']}")
    if not channels:
        console.print("  none found (socketcan needs 'ip link set can0 up type can bitrate …')")
    return 0
