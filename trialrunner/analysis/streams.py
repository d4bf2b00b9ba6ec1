"""From a read recording (topic → JSON messages) to ``AttemptStreams`` arrays.

Times become s since the ``/trial`` start marker (the first message when the marker
is missing). Nullable fields (``delta_c``, ``distance_m`` before the baseline is
taken, ``d_measured_m`` without a reading) become NaN, never 0.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from trialrunner.analysis.attempt import AttemptStreams, FloatArray
from trialrunner.analysis.read import Msg, Recording

# Keys of the simulator's true plate–arm distance (the contract's name first) and of
# the arm surface height under the plate (m).
TRUTH_DISTANCE_KEYS = ("true_distance_m", "distance_m")
ARM_Z_KEYS = ("arm_height_m", "arm_z_m", "arm_surface_z_m")


def _num(x: Any) -> float:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else float("nan")


def _times(msgs: list[Msg], t0: int) -> FloatArray:
    return np.array([(t - t0) * 1e-9 for t, _ in msgs], dtype=np.float64)


def _col(msgs: list[Msg], key: str) -> FloatArray:
    nan = float("nan")
    values = (m.get(key) for _, m in msgs)
    try:
        return np.fromiter((nan if v is None else v for v in values), np.float64, len(msgs))
    except (TypeError, ValueError):  # a non-number where a number belongs: NaN there
        return np.array([_num(m.get(key)) for _, m in msgs], dtype=np.float64)


def _sorted(rec: Recording, topic: str) -> list[Msg]:
    return sorted(rec.messages(topic), key=lambda m: m[0])


def _markers(rec: Recording) -> tuple[Msg | None, Msg | None]:
    start = end = None
    for msg in rec.messages("/trial"):
        marker = msg[1].get("marker")
        if marker == "start" and start is None:
            start = msg
        elif marker == "end":
            end = msg
    return start, end


def _first_time(rec: Recording) -> int:
    return min((msgs[0][0] for msgs in rec.topics.values() if msgs), default=0)


def _last_time(rec: Recording) -> int:
    return max((m[-1][0] for m in rec.topics.values() if m), default=0)


def _arm_z(msgs: list[Msg]) -> FloatArray:
    key = next((k for k in ARM_Z_KEYS if msgs and k in msgs[0][1]), None)
    return _col(msgs, key) if key else np.full(len(msgs), np.nan)


def _calibrated_contact_cm(rec: Recording) -> float | None:
    """The contact threshold the session ran with (the rig's fit may override the
    protocol's): the file's ``calibration`` metadata record, JSON-encoded values."""
    try:
        value = json.loads(rec.metadata.get("calibration", {})["contact_distance_cm"])
    except (KeyError, ValueError):
        return None
    return float(value) if isinstance(value, int | float) else None


def _pose_ends(rec: Recording, s: AttemptStreams, t0: int) -> list[Msg]:
    """Of a lazy ``/ee_pose``, only the poses the summary uses: those bracketing the
    first control step and the last one (a summary then decodes 3, not ~2000)."""
    times = np.asarray(rec.raw["/ee_pose"][0], dtype=np.int64)
    if times.size == 0:
        return []
    order = np.argsort(times, kind="stable")
    picks = {int(order[0]), int(order[-1])}
    if s.ctrl_t.size:
        at = t0 + round(float(s.ctrl_t[0]) * 1e9)
        k = int(np.searchsorted(times[order], at))
        picks |= {int(order[i]) for i in (k - 1, k) if 0 <= i < order.size}
    return sorted(rec.decode_at("/ee_pose", picks), key=lambda m: m[0])


def streams_from_recording(rec: Recording) -> AttemptStreams:
    start, end = _markers(rec)
    t0 = start[0] if start else _first_time(rec)
    spec = start[1].get("spec") if start else None
    s = AttemptStreams(spec=spec if isinstance(spec, dict) else {}, torn=rec.torn)
    if start:
        s.attempt = int(start[1].get("attempt") or 1)
    if end:
        s.outcome, s.stop_reason = end[1].get("outcome"), end[1].get("stop_reason")
        s.answered_by = end[1].get("answered_by")
        s.end_s = (end[0] - t0) * 1e-9
    s.last_s = (_last_time(rec) - t0) * 1e-9
    s.contact_distance_cm = _calibrated_contact_cm(rec)
    ft = _sorted(rec, "/ft")
    s.ft_t = _times(ft, t0)
    s.ft_f = np.stack([_col(ft, k) for k in ("fx", "fy", "fz")], axis=1) if ft else np.zeros((0, 3))
    cap = _sorted(rec, "/capacitance")
    s.cap_t, s.cap_distance_m, s.cap_delta_c = (
        _times(cap, t0),
        _col(cap, "distance_m"),
        _col(cap, "delta_c"),
    )
    ctrl = _sorted(rec, "/controller")
    s.ctrl_t = _times(ctrl, t0)
    s.ctrl_d_desired_m, s.ctrl_d_measured_m = _col(ctrl, "d_desired_m"), _col(ctrl, "d_measured_m")
    pose = _sorted(rec, "/ee_pose") if "/ee_pose" not in rec.raw else _pose_ends(rec, s, t0)
    s.ee_t = _times(pose, t0)
    position = [m.get("pose", {}).get("position", {}) for _, m in pose]
    s.ee_x_m = np.array([_num(p.get("x")) for p in position], dtype=np.float64)
    s.ee_z_m = np.array([_num(p.get("z")) for p in position], dtype=np.float64)
    truth = _sorted(rec, "/sim/truth")
    s.truth_t = _times(truth, t0)
    key = next(
        (k for k in TRUTH_DISTANCE_KEYS if truth and k in truth[0][1]), TRUTH_DISTANCE_KEYS[0]
    )
    s.truth_distance_m = _col(truth, key)
    s.truth_arm_z_m = _arm_z(truth)
    return s
