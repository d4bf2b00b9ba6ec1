"""The 3D scene and the safety state an attempt's recording derives (live/scene.py)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest

from tests.recording.schema_check import errors
from trialrunner.inputs.protocol.model import SafetySpec, WorkspaceSpec
from trialrunner.inputs.rig import Workcell
from trialrunner.live.scene import FOREARM_RADIUS_M, SceneRecorder
from trialrunner.recording.base import MemoryRecorder
from trialrunner.recording.topics import TOPICS, log_message, pose_in_frame
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import Pose, SafetyStop, StopReason


@dataclass
class View:
    limits: SafetyLimits
    origin: Pose | None = None
    stopped: SafetyStop | None = None


@dataclass
class Person:
    arm_length_cm: float = 60.0
    fist_height_cm: float = 80.0


def to_ns(t: float) -> int:
    return round(t * 1e9)


@pytest.fixture
def scene() -> tuple[SceneRecorder, MemoryRecorder, View]:
    inner = MemoryRecorder()
    spec = SafetySpec(force_limit_n=8.0, workspace=WorkspaceSpec(x_min_cm=-5, x_max_cm=90,
                      y_abs_max_cm=10, z_min_cm=-20, z_max_cm=30))  # fmt: skip
    view = View(SafetyLimits.from_spec(spec))
    workcell = Workcell(fist_x_cm=60, fist_y_cm=-50, lead_in_cm=5, floor_z_cm=0)
    return SceneRecorder(inner, view, workcell, Person(), to_ns), inner, view


def entities(inner: MemoryRecorder) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for _, update in inner.topic("/scene"):
        out.update({e["id"]: e for e in update["entities"]})
    return out


def test_the_scene_is_built_from_the_participant_the_tool_and_the_limits(
    scene: tuple[SceneRecorder, MemoryRecorder, View],
) -> None:
    rec, inner, view = scene
    rec.write("/trial", 0.0, {"marker": "start", "index": 3, "attempt": 2, "spec": {}})
    tfs = {m["child_frame_id"]: m for _, m in inner.topic("/tf")}
    assert tfs["base"]["parent_frame_id"] == "world"
    assert tfs["participant"]["translation"] == {"x": 0.6, "y": -0.5, "z": 0.8}  # fist top
    forearm = entities(inner)["forearm"]["cylinders"][0]
    assert forearm["size"]["z"] == pytest.approx(0.60)  # the measured arm length
    assert forearm["pose"]["position"]["z"] == pytest.approx(-FOREARM_RADIUS_M)
    (start_safety,) = [m for _, m in inner.topic("/safety")]
    assert start_safety["state"] == "armed" and start_safety["force_limit_n"] == 8.0
    assert (start_safety["index"], start_safety["attempt"]) == (3, 2)
    assert "workspace" not in start_safety  # no start pose yet

    view.origin = Pose((0.55, -0.5, 0.85))  # the engine set the start pose
    rec.write("/ee_pose", 0.1, pose_in_frame(to_ns(0.1), 0.55, -0.5, 0.85, 0, 0, 0, 1))
    box = entities(inner)["workspace"]["cubes"][0]
    assert box["size"] == pytest.approx({"x": 0.95, "y": 0.2, "z": 0.5})
    assert box["pose"]["position"] == pytest.approx({"x": 0.975, "y": -0.5, "z": 0.9})
    placed = inner.topic("/safety")[-1][1]
    expected = {"x_min": 0.5, "x_max": 1.45, "y_min": -0.6, "y_max": -0.4, "z_min": 0.65,
                "z_max": 1.15}  # fmt: skip
    assert placed["workspace"] == pytest.approx(expected)
    assert inner.topic("/tf")[-1][1]["child_frame_id"] == "tool"

    rec.write("/controller", 0.2, {"d_desired_m": 0.05, "dz_m": 0.0, "x_m": 0.75, "z_m": 0.85})
    sleeve = entities(inner)["sleeve"]["lines"][0]["points"]
    assert [p["x"] for p in sleeve] == pytest.approx([-0.05, 0.15])  # to the tool's x

    rec.write("/capacitance", 0.2, {"raw_counts": 600, "distance_m": 0.04})
    estimate = entities(inner)["estimate"]["cylinders"][0]["pose"]["position"]
    assert estimate["z"] == pytest.approx(0.85 - 0.04)  # the tool minus the estimate

    rec.write("/events", 0.3, log_message(to_ns(0.3), 3, "contact.start", "contact"))
    assert entities(inner)["contact-1"]["spheres"][0]["pose"]["position"]["x"] == 0.55

    view.stopped = SafetyStop(StopReason.FORCE_LIMIT, 0.4, "|F| = 9 N over the 8 N limit")
    rec.write("/events", 0.4, log_message(to_ns(0.4), 4, "safety.force_limit", "|F| = 9 N"))
    stopped = inner.topic("/safety")[-1][1]
    assert (stopped["state"], stopped["stop_reason"]) == ("stopped", "force_limit")
    rec.write("/trial", 0.5, {"marker": "end", "index": 3, "attempt": 2})
    assert inner.topic("/safety")[-1][1]["state"] == "stopped"  # latched until acknowledged

    for topic, _, message in inner.messages:  # every derived message is a valid one
        assert errors(message, TOPICS[topic].json_schema) == [], topic


def test_a_new_attempt_clears_the_last_ones_contacts(
    scene: tuple[SceneRecorder, MemoryRecorder, View],
) -> None:
    rec, inner, _ = scene
    rec.write("/trial", 0.0, {"marker": "start", "index": 1, "attempt": 1})
    first = inner.topic("/scene")[0][1]
    assert first["deletions"][0]["type"] == 1  # all
    assert {e["id"] for e in first["entities"]} == {"forearm", "fist", "tool", "sleeve"}
