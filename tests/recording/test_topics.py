"""The topic contract: schema names, Foxglove conformance, helper messages."""

from __future__ import annotations

import sys
from typing import Any

import pytest

from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.live.scene import entity, frame_transform, safety_message, scene_update
from trialrunner.recording import topics
from trialrunner.recording.topics import TOPICS, LogLevel, log_message, pose_in_frame, topic_spec
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import Pose

from .schema_check import KEYWORDS, errors, keywords


class _Monitor:
    """What ``safety_message`` reads of the safety monitor: limits, origin, stop."""

    limits = SafetyLimits.from_spec(SafetySpec())
    origin = Pose((0.55, -0.5, 0.83))
    stopped = None


# Field sets of foxglove-sdk schemas/jsonschema/{PoseInFrame,Log}.json (without the
# optional message_id / lineage fields, which trialrunner never sends).
FOXGLOVE_POSE_IN_FRAME = {
    "required": ["timestamp", "frame_id", "pose"],
    "pose": ["position", "orientation"],
    "position": ["x", "y", "z"],
    "orientation": ["x", "y", "z", "w"],
}
FOXGLOVE_LOG_REQUIRED = ["timestamp", "level", "message", "name", "file", "line"]

SAMPLES: dict[str, dict[str, Any]] = {
    topics.MEASURES: {
        "session": 1,
        "block": "right-arm",
        "index": 3,
        "attempt": 1,
        "step": "after_trial",
        "measure": "comfort",
        "item": "comfort",
        "item_type": "likert",
        "value_kind": "number",
        "number": 5.0,
        "text": "",
        "answered_by": "simulator",
    },
    topics.CAPACITANCE: {
        "raw_counts": 612,
        "baseline_counts": 640.5,
        "delta_c": 28.5,
        "distance_m": 0.0254,
    },
    topics.FT: {
        "fx": 0.1,
        "fy": -0.2,
        "fz": 1.5,
        "tx": 0.01,
        "ty": 0.0,
        "tz": -0.02,
        "raw": {"fx": 1.4, "fy": -1.1, "fz": -5.0, "tx": 0.05, "ty": 0.01, "tz": -0.03},
        "status": 0,
        "sequence": 1234,
    },
    topics.EE_POSE: pose_in_frame(1_500_000_000, 0.4, 0.0, 0.25, 0.0, 0.0, 0.0, 1.0),
    topics.COMMAND: {"x": 0.405, "y": 0.0, "z": 0.25, "source": "controller", "clamped": False},
    topics.CONTROLLER: {
        "d_desired_m": 0.05,
        "d_measured_m": 0.062,
        "error_m": -0.012,
        "dz_m": -0.0036,
        "x_m": 0.405,
        "z_m": 0.25,
    },
    topics.EVENTS: log_message(2_000_000_000, LogLevel.ERROR, "safety.force_limit", "|F| 10.4 N"),
    topics.TRIAL: {
        "marker": "end",
        "index": 7,
        "attempt": 2,
        "spec": {"method": "capacitive"},
        "outcome": "success",
        "stop_reason": "completed",
        "answered_by": "operator",
        "duration_s": 14.2,
        "result": {
            "index": 7,
            "attempt": 2,
            "outcome": "success",
            "stop_reason": "completed",
            "answered_by": "operator",
            "duration_s": 14.2,
            "x_covered_m": 0.7,
            "peak_force_n": 2.5,
            "contact_count": 1,
            "tracking_error_mean_m": 0.002,
        },
        "contacts": [{"start_t": 3.0, "end_t": 3.5, "duration_s": 0.5, "peak_force_n": 2.5}],
    },
    topics.SAFETY: safety_message(_Monitor(), "armed", 7, 2),
    topics.TF: frame_transform(1_500_000_000, "base", "tool", (0.4, 0.0, 0.25)),
    topics.SCENE: scene_update(entity(1_500_000_000, "participant", "fist"), clear_ns=0),
    topics.LSL_CLOCK: {
        "session_t_s": 3.0,
        "lsl_t_s": 81234.5,
        "pace": 1.0,
        "log_time_ns": 1_700_000_003_000_000_000,
    },
    topics.SIM_TRUTH: {"true_distance_m": 0.049, "garment": "gown", "fx_true": 0.0},
    topics.DIAGNOSTICS: topics.device_counters(
        "end", {"capacitive": {"malformed_lines": 2, "reconnects": 1}, "robot": {}}
    ),
}


def test_every_topic_has_a_sample_and_a_titled_schema() -> None:
    assert set(SAMPLES) | {topics.RECORDER} == set(TOPICS)
    for topic, spec in TOPICS.items():
        assert spec.json_schema["title"] == spec.schema_name, topic
        assert keywords(spec.json_schema) <= KEYWORDS, topic


@pytest.mark.parametrize("topic", sorted(SAMPLES))
def test_samples_conform_to_their_schema(topic: str) -> None:
    assert errors(SAMPLES[topic], TOPICS[topic].json_schema) == []


@pytest.mark.parametrize("topic", sorted(set(SAMPLES) - {topics.SIM_TRUTH}))
def test_a_missing_field_breaks_conformance(topic: str) -> None:
    message = dict(SAMPLES[topic])
    message.pop(sorted(TOPICS[topic].json_schema["required"])[0])
    assert errors(message, TOPICS[topic].json_schema)


def test_closed_schemas_reject_unknown_fields_and_trial_accepts_them() -> None:
    assert errors({**SAMPLES[topics.FT], "extra": 1.0}, TOPICS[topics.FT].json_schema)
    assert errors(SAMPLES[topics.TRIAL], TOPICS[topics.TRIAL].json_schema) == []
    bad_marker = {**SAMPLES[topics.TRIAL], "marker": "middle"}
    assert errors(bad_marker, TOPICS[topics.TRIAL].json_schema)


def test_foxglove_names_only_on_exact_foxglove_schemas() -> None:
    foxglove = {t for t, s in TOPICS.items() if s.schema_name.startswith("foxglove.")}
    assert foxglove == {topics.EE_POSE, topics.EVENTS, topics.TF, topics.SCENE}
    pose = TOPICS[topics.EE_POSE].json_schema
    assert pose["required"] == FOXGLOVE_POSE_IN_FRAME["required"]
    assert set(pose["properties"]) == set(FOXGLOVE_POSE_IN_FRAME["required"])
    inner = pose["properties"]["pose"]
    assert inner["required"] == FOXGLOVE_POSE_IN_FRAME["pose"]
    assert inner["properties"]["position"]["required"] == FOXGLOVE_POSE_IN_FRAME["position"]
    assert inner["properties"]["orientation"]["required"] == FOXGLOVE_POSE_IN_FRAME["orientation"]
    log = TOPICS[topics.EVENTS].json_schema
    assert log["required"] == FOXGLOVE_LOG_REQUIRED
    assert set(log["properties"]) == set(FOXGLOVE_LOG_REQUIRED)
    levels = {o["title"]: o["const"] for o in log["properties"]["level"]["oneOf"]}
    assert levels == {"UNKNOWN": 0, "DEBUG": 1, "INFO": 2, "WARNING": 3, "ERROR": 4, "FATAL": 5}


def test_helpers_split_the_timestamp_exactly() -> None:
    t_ns = 1_765_000_000_123_456_789
    pose = pose_in_frame(t_ns, 1.0, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0, frame_id="torso_lift_link")
    assert pose["timestamp"] == {"sec": 1_765_000_000, "nsec": 123_456_789}
    assert pose["frame_id"] == "torso_lift_link"
    assert pose["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}
    line_logged = sys._getframe().f_lineno + 1
    log = log_message(t_ns, LogLevel.WARNING, "contact.start", "contact")
    assert log["timestamp"] == pose["timestamp"]
    assert log["level"] == 3 and type(log["level"]) is int
    assert (log["name"], log["message"]) == ("trialrunner", "contact.start: contact")
    assert topics.event_kind(log) == "contact.start"
    assert (log["file"], log["line"]) == ("tests/recording/test_topics.py", line_logged)
    assert errors(log, TOPICS[topics.EVENTS].json_schema) == []


def test_sim_topics_share_the_truth_schema_and_unknown_topics_are_unknown() -> None:
    assert topic_spec("/sim/garment") is TOPICS[topics.SIM_TRUTH]
    assert topic_spec("/ft") is TOPICS[topics.FT]
    assert topic_spec("/sim/") is None
    assert topic_spec("/force") is None
