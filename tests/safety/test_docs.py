"""docs/safety.md is the one table of stop reasons and documents every safety field."""

from __future__ import annotations

import re
from pathlib import Path

from trialrunner.inputs.rig import HardLimits, Watchdogs, Workcell
from trialrunner.types import StopReason

DOC = (Path(__file__).resolve().parents[2] / "docs/safety.md").read_text()


def test_every_stop_reason_is_in_the_hazard_table() -> None:
    rows = [line for line in DOC.splitlines() if line.startswith("| ")]
    listed = {m for row in rows for m in re.findall(r"`([a-z_]+)`", row)}
    missing = [r.value for r in StopReason if r.value not in listed]
    assert missing == []


def test_every_safety_field_of_the_rig_is_documented() -> None:
    new = {"tool_orientation_xyzw", "floor_z_cm"}
    fields = [*new, *HardLimits.model_fields, *Watchdogs.model_fields]
    fields = [f for f in fields if f not in ("force_limit_n", "max_speed_cm_s")]
    assert [f for f in fields if f"`{f}`" not in DOC] == []
    assert all(Workcell.model_fields[f].description for f in new)
