"""The fault command language: ``DEVICE COMMAND [ARGS]`` words and their usage.

One language for every place a fault is typed or scheduled: ``trialrunner emulate
... `` at its prompt, ``emulate session --fault`` and ``dry-run --fault`` /
``campaign``. ``USAGE`` lists each emulator's commands with their arguments;
``emulators/faults.py`` maps them onto the emulators' injection methods and
``sim/faults.py`` onto the simulated rig's. Both import this module, neither the
other: the words live here, below both.
"""

from __future__ import annotations

USAGE: dict[str, dict[str, str]] = {
    "touchboard": {
        "garbage": "[BYTES=24]  random bytes inside the next frame",
        "text": "[TEXT]  a line of other text (default: the MPR121 error)",
        "overlong": "[BYTES=400]  an over-long line",
        "drop": "N  leave out the next N lines",
        "spike": "COUNTS [FRAMES=1]  lower FDAT by COUNTS",
        "freeze": "SECONDS  repeat the last value",
        "pause": "SECONDS  send nothing, port open",
        "disconnect": "SECONDS  unplug, then come back",
    },
    "ati-rdt": {
        "disconnect": "SECONDS  send nothing, forget the stream",
        "gap": "N  skip N sequence numbers",
        "status": "[WORD=0x80000000] [RECORDS=1]  a status-word error",
        "freeze": "SECONDS  repeat the last values",
        "spike": "FZ_N [RECORDS=1]  add FZ_N newtons along z",
        "garbage": "[PACKETS=1]  malformed packets",
        "duplicate": "[PACKETS=1]  send the last packet again",
    },
    "ati-can": {
        "disconnect": "SECONDS  answer nothing",
        "status": "[WORD=0x8040] [POLLS=1]  a status-word error",
        "freeze": "SECONDS  repeat the last gauges",
        "spike": "FZ_N [POLLS=1]  add FZ_N newtons along z",
        "garbage": "[FRAMES=1]  wrong-length frames",
        "half": "[POLLS=1]  answer only the first frame",
    },
    "netft-can": {
        "disconnect": "SECONDS  answer nothing",
        "freeze": "SECONDS  repeat the last values",
        "spike": "FZ_N [POLLS=1]  add FZ_N newtons along z",
        "garbage": "[FRAMES=1]  wrong-length frames",
        "missing": "[POLLS=1]  leave one axis out",
    },
    "rosbridge": {
        "drop": "[SECONDS=0]  cut every connection (no close frame), refuse new ones for SECONDS",
        "freeze": "SECONDS  repeat the last state message",
        "silence": "SECONDS  publish no state",
        "slow": "SECONDS [HZ=5]  publish the state at only HZ",
        "ignore": "SECONDS  drop every command (the arm stops following)",
        "refuse": "SECONDS  the halt service answers success: false",
        "hang": "SECONDS  the halt service does not answer",
    },
}


def parse_timed(item: str) -> tuple[float, str, str]:
    """A scheduled fault, ``"SECONDS DEVICE COMMAND [ARGS]"`` (``emulate session
    --fault``, ``dry-run --fault``) → (seconds, device, command with its arguments);
    ``ValueError`` on anything else."""
    words = item.split(maxsplit=2)
    try:
        t = float(words[0])
    except (ValueError, IndexError):
        raise ValueError(f"{item!r}: expected 'SECONDS DEVICE COMMAND'") from None
    if len(words) < 3 or not t >= 0:
        raise ValueError(f"{item!r}: expected 'SECONDS DEVICE COMMAND'")
    return t, words[1], words[2]
