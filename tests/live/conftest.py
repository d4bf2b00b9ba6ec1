"""Fixtures for the live-output tests.

liblsl is configured, before anything else uses it, to stay on this machine
(``lsl_outlets.loopback_config``: machine-scope discovery on the loopback, a free
discovery port, OS-chosen data ports, a session ID of its own), so these tests
neither reach the network nor see a lab's streams. Subprocesses get the same
settings through a file named by ``LSLAPICFG``.
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import pylsl

from trialrunner.live.lsl_outlets import loopback_config


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


LSL_CONFIG = loopback_config(_free_udp_port(), f"trialrunner-tests-{os.getpid()}")

pylsl.set_config_content(LSL_CONFIG)
# …and the file for anything that reads liblsl's configuration the way liblsl does
# (subprocesses; ``live/liblsl_log.py`` in a CLI call made in this process)
_CONFIG_FILE = Path(tempfile.mkdtemp(prefix="trialrunner-lsl-")) / "lsl_api.cfg"
_CONFIG_FILE.write_text(LSL_CONFIG, encoding="utf-8")
os.environ["LSLAPICFG"] = str(_CONFIG_FILE)


def read_lines(stream: Any, into: list[str]) -> None:
    """A subprocess's stderr, line by line, into ``into`` (run it on a thread)."""
    for line in stream:
        into.append(line.rstrip("\n"))


def wait_for_live_port(lines: list[str], proc: subprocess.Popen[str], timeout: float) -> int:
    """The port of the ``live view: ws://127.0.0.1:PORT`` line the process announces."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for line in lines:
            found = re.search(r"live view: ws://127\.0\.0\.1:(\d+)", line)
            if found:
                return int(found.group(1))
        if proc.poll() is not None:
            break
        time.sleep(0.05)
    raise AssertionError("no live view line:\n" + "\n".join(lines))


def end_process(proc: subprocess.Popen[str], reader: threading.Thread) -> None:
    """Kill the process if it is still running, then close its stderr reader."""
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    reader.join(timeout=10)
    assert proc.stderr is not None
    proc.stderr.close()
