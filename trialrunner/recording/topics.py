"""The topic contract: every topic a trial recording carries and its JSON Schema.

Analysis scripts are written against these names and fields, so they change only
with a new major version. Units are SI (m, N, N·m); axes as in REP 103 (x along the
arm toward the shoulder, z up).

Two topics use Foxglove's well-known schemas, because their messages are exactly
those schemas (checked against foxglove-sdk ``schemas/jsonschema/PoseInFrame.json``
and ``Log.json``; the optional ``message_id`` / ``lineage`` fields are never sent):
``/ee_pose`` is ``foxglove.PoseInFrame`` and ``/events`` is ``foxglove.Log``. Every
other schema has a ``trialrunner.*`` name so no viewer mistakes it for a Foxglove type.

Every schema is one Foxglove's JSON-schema parser accepts (``parseJsonSchema`` in
foxglove/studio ``packages/mcap-support``; ``tests/recording/test_foxglove_schemas.py``
ports its rules): every field has exactly one ``type`` (no ``["number", "null"]``),
an enum of text says ``"type": "string"``, every object lists its ``properties``. So a
value that is not known (a distance before the baseline, a NaN) is *left out* of
the message rather than written as null: such fields are optional, and the
recorder removes unknown values before encoding (:func:`known_values`). A message on
a Foxglove topic with an unknown value is not written at all (an unknown pose is no
``foxglove.PoseInFrame``); the recorder counts it as ``withheld``.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path
from typing import Any

from trialrunner.recording.schema_of import model_schema

CAPACITANCE = "/capacitance"
FT = "/ft"
EE_POSE = "/ee_pose"
COMMAND = "/command"
CONTROLLER = "/controller"
EVENTS = "/events"
TRIAL = "/trial"
SIM_TRUTH = "/sim/truth"
RECORDER = "/recorder"  # written by the recorder itself when it closes
MEASURES = "/measures"  # participant measures (measures.mcap in the session folder)
DIAGNOSTICS = "/diagnostics"  # the devices' link counters at an attempt's start and end
SAFETY = "/safety"  # the safety state and the limits in force (trial start, stops, end)
TF = "/tf"  # foxglove.FrameTransform: world → base → tool, base → participant
SCENE = "/scene"  # foxglove.SceneUpdate: arm, fist, tool, sleeve, workspace, contacts
LSL_CLOCK = "/lsl_clock"  # session time ↔ LSL clock, written when --lsl is on
SIM_PREFIX = "/sim/"  # any /sim/<name> topic carries simulator ground truth
WELL_KNOWN = frozenset(
    {EE_POSE, EVENTS, TF, SCENE}
)  # Foxglove's own schemas: no field may be missing
LOG_NODE = "trialrunner"  # foxglove.Log.name: the node that logged

JSON_SCHEMA_DRAFT = "https://json-schema.org/draft/2020-12/schema"


class LogLevel(IntEnum):
    """``foxglove.LogLevel`` values."""

    UNKNOWN = 0
    DEBUG = 1
    INFO = 2
    WARNING = 3
    ERROR = 4
    FATAL = 5


@dataclass(frozen=True, slots=True)
class TopicSpec:
    schema_name: str
    json_schema: dict[str, Any]


def _number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": description}


def _optional_number(description: str) -> dict[str, Any]:
    return {"type": "number", "description": f"{description}; left out while unknown"}


def _object(
    title: str,
    properties: dict[str, Any],
    *,
    additional: bool | dict[str, Any] = False,
    optional: frozenset[str] = frozenset(),
) -> dict[str, Any]:
    return {
        "$schema": JSON_SCHEMA_DRAFT,
        "title": title,
        "type": "object",
        "properties": properties,
        "required": sorted(set(properties) - optional),
        "additionalProperties": additional,
    }


_TIME = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _wrench(
    title: str, extra: dict[str, Any] | None = None, optional: frozenset[str] = frozenset()
) -> dict[str, Any]:
    properties: dict[str, Any] = {
        "fx": _number("force along x (N)"),
        "fy": _number("force along y (N)"),
        "fz": _number("force along z (N)"),
        "tx": _number("torque about x (N·m)"),
        "ty": _number("torque about y (N·m)"),
        "tz": _number("torque about z (N·m)"),
    }
    properties.update(extra or {})
    return _object(title, properties, optional=optional)


_POSE_IN_FRAME: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME, "description": "Timestamp of pose"},
        "frame_id": {
            "type": "string",
            "description": "Frame of reference for pose position and orientation",
        },
        "pose": {
            "title": "foxglove.Pose",
            "description": "Pose in 3D space",
            "type": "object",
            "properties": {
                "position": {
                    "title": "foxglove.Vector3",
                    "type": "object",
                    "properties": {axis: {"type": "number"} for axis in "xyz"},
                    "required": ["x", "y", "z"],
                },
                "orientation": {
                    "title": "foxglove.Quaternion",
                    "type": "object",
                    "properties": {axis: {"type": "number"} for axis in "xyzw"},
                    "required": ["x", "y", "z", "w"],
                },
            },
            "required": ["position", "orientation"],
        },
    },
    "required": ["timestamp", "frame_id", "pose"],
}

_LOG: dict[str, Any] = {
    "title": "foxglove.Log",
    "description": "A log message",
    "type": "object",
    "properties": {
        "timestamp": {**_TIME, "description": "Timestamp of log message"},
        "level": {
            "title": "foxglove.LogLevel",
            "description": "Log level",
            "oneOf": [{"title": level.name, "const": int(level)} for level in LogLevel],
        },
        "message": {"type": "string", "description": "Log message"},
        "name": {"type": "string", "description": "Name of the node that logged"},
        "file": {"type": "string", "description": "Filename"},
        "line": {"type": "integer", "minimum": 0, "description": "Line number in the file"},
    },
    "required": ["timestamp", "level", "message", "name", "file", "line"],
}

_SIM_TRUTH = {
    "$schema": JSON_SCHEMA_DRAFT,
    "title": "trialrunner.SimTruth",
    "description": "Simulator ground truth (dry runs only): true distance, arm, garment, forces",
    "type": "object",
    "properties": {},
    "additionalProperties": {"description": "a number, text or boolean (unknown: left out)"},
}

_SCHEMA_DIR = Path(__file__).resolve().parent / "foxglove_schemas"


def _foxglove_schema(name: str) -> dict[str, Any]:
    """One of Foxglove's own JSON Schemas, as foxglove-sdk ships it (MIT licence,
    ``schemas/jsonschema/<name>.json`` of commit ca8a1ce, kept in ``foxglove_schemas/``)."""
    schema: dict[str, Any] = json.loads((_SCHEMA_DIR / f"{name}.json").read_text("utf-8"))
    return schema


def _trial_spec_schema() -> dict[str, Any]:
    """The resolved trial (``PlannedTrial.spec()``): its plan fields, then the nested
    protocol sections typed from their pydantic models. A field Foxglove cannot type
    (motion waypoints: pairs; a /2 trial's factors: free keys) is not declared, but
    stays in the message."""
    from trialrunner.inputs.protocol.model import (
        CalibrationBlock,
        ControllerSpec,
        MotionSpec,
        RepeatPolicy,
        SafetySpec,
        SensorModelSpec,
    )

    def text(description: str) -> dict[str, Any]:
        return {"type": "string", "description": description}

    properties: dict[str, Any] = {
        "index": {"type": "integer", "description": "1-based position in the session"},
        "block": text("the protocol block"),
        "kind": text("practice, trial, demo or calibration"),
        "method": text("the method (left out for a calibration sweep)"),
        "law": text("fixed_height or capacitive_pd (left out for a sweep)"),
        "start_height_cm": _number("start height above the fist (cm)"),
        "condition": text("the condition"),
        "repetition": {"type": "integer", "description": "1-based repetition"},
        "recorded": {"type": "boolean", "description": "counts toward the analysis"},
        "garment": text("the garment"),
        "clothing": text("what is worn under it"),
        "location_cm": _number("calibration: where along the arm (cm)"),
        "instructions": text("what the participant is told"),
        "session": {"type": "integer", "description": "format /2: the session number"},
        "group": text("format /2: the participant's group"),
        "lateral_offset_cm": _number("format /2: sideways start offset (cm)"),
        "pull_end_cm": _number("format /2: where the pull ends along the limb (cm)"),
        "limb": text("format /2: the limb"),
        "side": text("format /2: the side"),
        "task": text("format /2: the task"),
        "after_trial": {
            "type": "array",
            "items": {"type": "string"},
            "description": "format /2: measures asked after the trial",
        },
        "motion": model_schema(MotionSpec, "trialrunner.MotionSpec"),
        "controller": model_schema(ControllerSpec, "trialrunner.ControllerSpec"),
        "safety": model_schema(SafetySpec, "trialrunner.SafetySpec"),
        "sensor_model": model_schema(SensorModelSpec, "trialrunner.SensorModelSpec"),
        "repeat": model_schema(RepeatPolicy, "trialrunner.RepeatPolicy"),
        "sweep": model_schema(CalibrationBlock, "trialrunner.CalibrationBlock"),
    }
    return {
        "type": "object",
        "title": "trialrunner.TrialSpec",
        "description": "the resolved trial",
        "properties": properties,
        "additionalProperties": True,
    }


_RESULT = {
    "type": "object",
    "title": "trialrunner.AttemptResult",
    "description": "the attempt's result (end marker)",
    "properties": {
        "index": {"type": "integer", "minimum": 1},
        "attempt": {"type": "integer", "minimum": 1},
        "outcome": {"type": "string"},
        "stop_reason": {"type": "string"},
        "answered_by": {"type": "string"},
        "duration_s": _number("start marker to end (s)"),
        "x_covered_m": _number("distance covered along the arm (m)"),
        "peak_force_n": _number("largest tared |F| (N)"),
        "contact_count": {"type": "integer", "minimum": 0},
        "tracking_error_mean_m": _optional_number("mean |distance error| after settling (m)"),
        "stop_detail": {"type": "string", "description": "what stopped it; left out if none"},
        "truth_outcome": {"type": "string", "description": "dry runs: the simulator's result"},
        "note": {
            "type": "string",
            "description": "why the answer is what it is, when said "
            "(a success confirmed against a stop, an aborted attempt's halt)",
        },
    },
    "additionalProperties": False,
}

_CONTACT = {
    "type": "object",
    "title": "trialrunner.Contact",
    "properties": {
        "start_t": _number("session time the contact began (s)"),
        "end_t": _number("session time it ended (s)"),
        "duration_s": _number("how long it lasted (s)"),
        "peak_force_n": _number("largest tared |F| during it (N)"),
    },
    "additionalProperties": False,
}

_TRIAL_MARKER = _object(
    "trialrunner.TrialMarker",
    {
        "marker": {"type": "string", "enum": ["start", "end"]},
        "index": {"type": "integer", "minimum": 1},
        "attempt": {"type": "integer", "minimum": 1},
        "spec": _trial_spec_schema(),
        "outcome": {"type": "string", "description": "end marker"},
        "stop_reason": {"type": "string", "description": "end marker"},
        "answered_by": {"type": "string", "description": "end marker"},
        "result": _RESULT,
        "contacts": {"type": "array", "items": _CONTACT, "description": "end marker"},
    },
    additional=True,
    optional=frozenset({"spec", "outcome", "stop_reason", "answered_by", "result", "contacts"}),
)

_WORKSPACE = {
    "type": "object",
    "title": "trialrunner.WorkspaceBox",
    "description": "the trial's workspace in the base frame (m); left out until the start "
    "pose it is relative to is known",
    "properties": {
        k: _number(f"{k} in the base frame (m)")
        for k in ("x_min", "x_max", "y_min", "y_max", "z_min", "z_max")
    },
}

_SAFETY_STATE = _object(
    "trialrunner.SafetyState",
    {
        "state": {
            "type": "string",
            "enum": ["armed", "stopped", "idle"],
            "description": "armed: an attempt runs under these limits; stopped: a stop is "
            "latched (until acknowledged); idle: between attempts, nothing latched",
        },
        "index": {"type": "integer", "minimum": 0, "description": "the trial (0: none yet)"},
        "attempt": {"type": "integer", "minimum": 0, "description": "its attempt (0: none)"},
        "stop_reason": {"type": "string", "description": "the latched stop ('' if none)"},
        "stop_detail": {"type": "string", "description": "what tripped it ('' if none)"},
        "force_limit_n": _number("tared |F| that stops the robot (N)"),
        "stale_ft_s": _number("F/T silence that stops it (s)"),
        "stale_capacitance_s": _number("capacitive silence that stops it (s)"),
        "max_z_step_m": _number("largest vertical step per command (m)"),
        "workspace": _WORKSPACE,
    },
    optional=frozenset({"workspace"}),
)

TOPICS: dict[str, TopicSpec] = {
    CAPACITANCE: TopicSpec(
        "trialrunner.Capacitance",
        _object(
            "trialrunner.Capacitance",
            {
                "raw_counts": {"type": "integer", "description": "filtered reading (FDAT)"},
                "baseline_counts": _optional_number("host baseline, once taken"),
                "delta_c": _optional_number("baseline − raw, clipped at ≥ −3.5"),
                "distance_m": _optional_number("sensor-model distance (m)"),
            },
            optional=frozenset({"baseline_counts", "delta_c", "distance_m"}),
        ),
    ),
    # one message per sample: the tared wrench with the sample as it came (a second
    # topic for the raw values cost an index entry and a record per sample, a fifth
    # of a recording's bytes)
    FT: TopicSpec(
        "trialrunner.Wrench",
        _wrench(
            "trialrunner.Wrench",
            {
                "raw": {k: v for k, v in _wrench("trialrunner.RawWrench").items() if k != "$schema"}
                | {"description": "the sample as the sensor sent it, before the tare"},
                "status": {"type": "integer", "description": "device status word (0 = ok)"},
                "sequence": {
                    "type": "integer",
                    "description": "device counter; left out when the device has none",
                },
            },
            optional=frozenset({"sequence"}),
        ),
    ),
    EE_POSE: TopicSpec("foxglove.PoseInFrame", _POSE_IN_FRAME),
    COMMAND: TopicSpec(
        "trialrunner.Command",
        _object(
            "trialrunner.Command",
            {
                "x": _number("target x (m)"),
                "y": _number("target y (m)"),
                "z": _number("target z (m)"),
                "source": {"type": "string", "description": "who issued it"},
                "clamped": {"type": "boolean", "description": "changed by the safety gate"},
            },
        ),
    ),
    CONTROLLER: TopicSpec(
        "trialrunner.ControllerStep",
        _object(
            "trialrunner.ControllerStep",
            {
                "d_desired_m": _number("distance set point (m)"),
                "d_measured_m": _optional_number("measured distance (m)"),
                "error_m": _optional_number("d_desired − d_measured (m)"),
                "dz_m": _number("vertical step commanded (m)"),
                "x_m": _number("position along the arm (m)"),
                "z_m": _number("height (m)"),
            },
            optional=frozenset({"d_measured_m", "error_m"}),
        ),
    ),
    EVENTS: TopicSpec("foxglove.Log", _LOG),
    TRIAL: TopicSpec("trialrunner.TrialMarker", _TRIAL_MARKER),
    DIAGNOSTICS: TopicSpec(
        "trialrunner.DeviceCounters",
        _object(
            "trialrunner.DeviceCounters",
            {
                "marker": {
                    "type": "string",
                    "enum": ["start", "end"],
                    "description": "at the attempt's start or its end",
                },
                "counters": {
                    "type": "array",
                    "description": "each device's counters since it was opened; "
                    "end minus start is this attempt's",
                    "items": {
                        "type": "object",
                        "properties": {
                            "device": {"type": "string", "description": "role, e.g. capacitive"},
                            "name": {"type": "string", "description": "e.g. malformed_lines"},
                            "value": {"type": "integer", "minimum": 0},
                        },
                        "required": ["device", "name", "value"],
                        "additionalProperties": False,
                    },
                },
            },
        ),
    ),
    SIM_TRUTH: TopicSpec("trialrunner.SimTruth", _SIM_TRUTH),
    # Every field always present with one type (no nulls), as Foxglove reads best:
    # "" / 0 where a field does not apply (a session-level measure has no block).
    MEASURES: TopicSpec(
        "trialrunner.MeasureAnswer",
        _object(
            "trialrunner.MeasureAnswer",
            {
                "session": {"type": "integer", "minimum": 1, "description": "session number"},
                "block": {"type": "string", "description": "block asked after ('' if none)"},
                "index": {"type": "integer", "minimum": 0, "description": "trial (0: none)"},
                "attempt": {"type": "integer", "minimum": 0, "description": "attempt (0: none)"},
                "step": {"type": "string", "description": "the step or 'after_trial'"},
                "measure": {"type": "string", "description": "measure name in the protocol"},
                "item": {"type": "string", "description": "item (a TLX subscale, or the name)"},
                "item_type": {"type": "string", "enum": ["likert", "choice", "number", "text"]},
                "value_kind": {"type": "string", "enum": ["number", "text"]},
                "number": {"type": "number", "description": "the answer if numeric, else 0"},
                "text": {"type": "string", "description": "the answer if text, else ''"},
                "answered_by": {"type": "string", "enum": ["participant", "simulator"]},
            },
        ),
    ),
    SAFETY: TopicSpec("trialrunner.SafetyState", _SAFETY_STATE),
    TF: TopicSpec("foxglove.FrameTransform", _foxglove_schema("FrameTransform")),
    SCENE: TopicSpec("foxglove.SceneUpdate", _foxglove_schema("SceneUpdate")),
    LSL_CLOCK: TopicSpec(
        "trialrunner.LslClock",
        _object(
            "trialrunner.LslClock",
            {
                "session_t_s": _number("session time (s): the log time's clock"),
                "lsl_t_s": _number("the LSL clock (pylsl.local_clock(), s) at session_t_s"),
                "pace": _number("session seconds per LSL second (1 live; a paced dry run's X)"),
                "log_time_ns": {
                    "type": "integer",
                    "description": "session_t_s as an MCAP log time (ns)",
                },
            },
        ),
    ),
    RECORDER: TopicSpec(
        "trialrunner.RecorderStats",
        _object(
            "trialrunner.RecorderStats",
            {
                "enqueued": {"type": "integer"},
                "written": {"type": "integer"},
                "dropped": {"type": "integer"},
                "withheld": {
                    "type": "integer",
                    "description": "messages on a Foxglove topic not written: a value unknown",
                },
            },
        ),
    ),
}


def topic_spec(topic: str) -> TopicSpec | None:
    """The spec of a known topic; any ``/sim/<name>`` is simulator truth."""
    spec = TOPICS.get(topic)
    if spec is None and topic.startswith(SIM_PREFIX) and len(topic) > len(SIM_PREFIX):
        return TOPICS[SIM_TRUTH]
    return spec


def _stamp(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def pose_in_frame(
    t_ns: int,
    x: float,
    y: float,
    z: float,
    qx: float,
    qy: float,
    qz: float,
    qw: float,
    frame_id: str = "base",
) -> dict[str, Any]:
    """A ``foxglove.PoseInFrame`` message."""
    return {
        "timestamp": _stamp(t_ns),
        "frame_id": frame_id,
        "pose": {
            "position": {"x": x, "y": y, "z": z},
            "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
        },
    }


_PACKAGE_ROOT = Path(__file__).resolve().parents[2]
_HELPER_FILES = (
    str(Path(__file__).resolve()),
    str(_PACKAGE_ROOT / "trialrunner/engine/streams.py"),
)


def _call_site() -> tuple[str, int]:
    """The file (relative to the checkout) and line that logged, past the helpers."""
    frame = sys._getframe(1)
    while frame.f_back is not None and frame.f_code.co_filename in _HELPER_FILES:
        frame = frame.f_back
    path = Path(frame.f_code.co_filename)
    try:
        shown = str(path.relative_to(_PACKAGE_ROOT))
    except ValueError:
        shown = path.name
    return shown, frame.f_lineno


def log_message(
    t_ns: int, level: int, kind: str, message: str, node: str = LOG_NODE
) -> dict[str, Any]:
    """A ``foxglove.Log`` message from ``node``; the event kind (``contact.start``)
    leads the text as ``kind: message``, and ``file``/``line`` are where it was logged."""
    file, line = _call_site()
    return {
        "timestamp": _stamp(t_ns),
        "level": int(level),
        "message": f"{kind}: {message}",
        "name": node,
        "file": file,
        "line": line,
    }


def device_counters(marker: str, devices: Mapping[str, Mapping[str, int]]) -> dict[str, Any]:
    """A ``/diagnostics`` message: every device's counters, one row per counter."""
    rows = [
        {"device": device, "name": name, "value": int(value)}
        for device, counters in devices.items()
        for name, value in sorted(counters.items())
    ]
    return {"marker": marker, "counters": rows}


def event_kind(log: Mapping[str, Any]) -> str:
    """The event kind of a ``/events`` message (``contact.start``)."""
    return str(log.get("message", "")).partition(": ")[0]


def known_values(value: Any) -> tuple[Any, int]:
    """``value`` without its unknown parts (None, NaN, infinity: JSON has no place for
    them but null, which Foxglove cannot read), and how many were left out."""
    if isinstance(value, float):
        return (value, 0) if math.isfinite(value) else (None, 1)
    if value is None:
        return None, 1
    if isinstance(value, Mapping):
        out, removed = {}, 0
        for k, v in value.items():
            kept, n = known_values(v)
            removed += n
            if kept is not None:
                out[k] = kept
        return out, removed
    if isinstance(value, list | tuple):
        items, removed = [], 0
        for v in value:
            kept, n = known_values(v)
            removed += n
            if kept is not None:
                items.append(kept)
        return items, removed
    return value, 0
