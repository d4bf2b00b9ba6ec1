"""The shipped LabRecorder configuration requires exactly trialrunner's outlets."""

from __future__ import annotations

import re
from pathlib import Path

from trialrunner.live.lsl_outlets import CAPACITANCE_NAME, FT_NAME, MARKERS_NAME

CONFIG = Path(__file__).resolve().parents[2] / "docs" / "labrecorder.cfg"


def test_the_required_streams_are_the_three_outlets() -> None:
    lines = [ln for ln in CONFIG.read_text(encoding="utf-8").splitlines()
             if ln.startswith("RequiredStreams=")]  # fmt: skip
    assert len(lines) == 1
    # LabRecorder's syntax: "NAME (HOSTNAME)", comma separated, no spaces in the parentheses
    streams = re.findall(r'"([^"(]+) \(([^ )]+)\)"', lines[0])
    assert [name for name, _ in streams] == [MARKERS_NAME, CAPACITANCE_NAME, FT_NAME]
    assert {host for _, host in streams} == {"RIG-PC"}
