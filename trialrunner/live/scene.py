"""The 3D scene and the safety state of an attempt, derived from what it records.

``SceneRecorder`` wraps an attempt's recorder: every message goes to the recorder
unchanged, and a few of them also make derived messages, written to the same
recorder (so they are in the MCAP file, and the live outputs see them as any other
topic):

- ``/tf`` (``foxglove.FrameTransform``): ``world`` → ``base`` (the robot base, the
  identity: the robot's command frame is the world), ``base`` → ``participant`` (the
  top of the fist, from the workcell and the participant's measured fist height)
  at the trial's start, and ``base`` → ``tool`` from ``/ee_pose`` at up to
  ``TOOL_TF_HZ`` of session time.
- ``/scene`` (``foxglove.SceneUpdate``), entities by id: ``forearm`` (a cylinder
  along the arm, the participant's measured arm length; its radius is drawn, not
  measured), ``fist``, ``tool`` (locked to the tool frame), ``workspace`` (the
  trial's safety box, once the start pose it is relative to is known), ``sleeve``
  (the part of the arm the tool has passed, from ``/controller``), ``estimate`` (the
  arm surface where the capacitive estimate puts it: the tool minus the estimated
  distance, up to ``ESTIMATE_HZ``) and ``contact-N`` (a sphere where each contact
  began).
- ``/safety`` (``trialrunner.SafetyState``): the state (armed, stopped, idle), the
  latched stop and the limits in force, at the start, when the workspace is placed,
  at every safety stop and at the end.

None of it is on the control or safety path: it reads the monitor's state, never
changes it, and costs a few messages per tick of session time.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from typing import Any, Protocol

from trialrunner.recording.base import Recorder
from trialrunner.recording.topics import (
    CAPACITANCE,
    CONTROLLER,
    EE_POSE,
    EVENTS,
    SAFETY,
    SCENE,
    TF,
    TRIAL,
    event_kind,
)

WORLD, BASE, TOOL, PARTICIPANT = "world", "base", "tool", "participant"
TOOL_TF_HZ = 20.0  # the tool frame in the 3D view (the recording's /ee_pose has every tick)
ESTIMATE_HZ = 10.0
FOREARM_RADIUS_M = 0.04  # drawn, not measured: the participant file has no arm girth
FIST_DIAMETER_M = 0.09
TOOL_SIZE_M = (0.08, 0.08, 0.02)
CONTACT_DIAMETER_M = 0.025
STOP_PREFIX = "safety."
_IDENTITY = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
_ALONG_X = {"x": 0.0, "y": math.sqrt(0.5), "z": 0.0, "w": math.sqrt(0.5)}  # cylinder z → x


class _Stop(Protocol):
    @property
    def reason(self) -> object: ...
    @property
    def detail(self) -> str: ...


class _Origin(Protocol):
    @property
    def position(self) -> tuple[float, float, float]: ...


class _Workspace(Protocol):
    @property
    def x_min(self) -> float: ...
    @property
    def x_max(self) -> float: ...
    @property
    def y_abs_max(self) -> float: ...
    @property
    def z_min(self) -> float: ...
    @property
    def z_max(self) -> float: ...


class _Limits(Protocol):
    @property
    def force_limit_n(self) -> float: ...
    @property
    def stale_ft_s(self) -> float: ...
    @property
    def stale_capacitance_s(self) -> float: ...
    @property
    def max_z_step_m(self) -> float: ...
    @property
    def workspace(self) -> _Workspace: ...


class SafetyView(Protocol):
    """What the scene reads of the safety monitor (``SafetyMonitor``)."""

    @property
    def limits(self) -> _Limits: ...
    @property
    def origin(self) -> _Origin | None: ...
    @property
    def stopped(self) -> _Stop | None: ...


class _Workcell(Protocol):
    @property
    def fist_x_cm(self) -> float: ...
    @property
    def fist_y_cm(self) -> float: ...
    @property
    def lead_in_cm(self) -> float: ...

    def fist_top_m(self, fist_height_cm: float) -> float: ...


class _Participant(Protocol):
    @property
    def arm_length_cm(self) -> float: ...
    @property
    def fist_height_cm(self) -> float: ...


def workspace_box(view: SafetyView) -> dict[str, float] | None:
    """The trial's workspace in the base frame, or None before its origin is set."""
    origin = view.origin
    if origin is None:
        return None
    x, y, z = origin.position
    w = view.limits.workspace
    return {
        "x_min": x + w.x_min,
        "x_max": x + w.x_max,
        "y_min": y - w.y_abs_max,
        "y_max": y + w.y_abs_max,
        "z_min": z + w.z_min,
        "z_max": z + w.z_max,
    }


def safety_message(
    view: SafetyView, state: str, index: int = 0, attempt: int = 0
) -> dict[str, Any]:
    """A ``/safety`` message: ``state`` becomes ``stopped`` while a stop is latched."""
    stop, limits = view.stopped, view.limits
    msg: dict[str, Any] = {
        "state": "stopped" if stop is not None else state,
        "index": index,
        "attempt": attempt,
        "stop_reason": "" if stop is None else str(stop.reason),
        "stop_detail": "" if stop is None else stop.detail,
        "force_limit_n": limits.force_limit_n,
        "stale_ft_s": limits.stale_ft_s,
        "stale_capacitance_s": limits.stale_capacitance_s,
        "max_z_step_m": limits.max_z_step_m,
    }
    box = workspace_box(view)
    if box is not None:
        msg["workspace"] = box
    return msg


def stamp(t_ns: int) -> dict[str, int]:
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _vec(x: float, y: float, z: float) -> dict[str, float]:
    return {"x": x, "y": y, "z": z}


def _pose(x: float, y: float, z: float, q: Mapping[str, float] = _IDENTITY) -> dict[str, Any]:
    return {"position": _vec(x, y, z), "orientation": dict(q)}


def _color(r: float, g: float, b: float, a: float) -> dict[str, float]:
    return {"r": r, "g": g, "b": b, "a": a}


def frame_transform(
    t_ns: int,
    parent: str,
    child: str,
    xyz: tuple[float, float, float],
    q: Mapping[str, float] = _IDENTITY,
) -> dict[str, Any]:
    """A ``foxglove.FrameTransform``: ``child``'s pose in ``parent``."""
    return {
        "timestamp": stamp(t_ns),
        "parent_frame_id": parent,
        "child_frame_id": child,
        "translation": _vec(*xyz),
        "rotation": dict(q),
    }


def entity(
    t_ns: int, frame: str, entity_id: str, **primitives: list[dict[str, Any]]
) -> dict[str, Any]:
    """A ``foxglove.SceneEntity`` with every field Foxglove's schema requires."""
    out: dict[str, Any] = {
        "timestamp": stamp(t_ns),
        "frame_id": frame,
        "id": entity_id,
        "lifetime": {"sec": 0, "nsec": 0},
        "frame_locked": frame == TOOL,
        "metadata": [],
    }
    for kind in (
        "arrows",
        "cubes",
        "spheres",
        "cylinders",
        "lines",
        "triangles",
        "texts",
        "models",
    ):
        out[kind] = primitives.get(kind, [])
    return out


def scene_update(*entities: dict[str, Any], clear_ns: int | None = None) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate``; ``clear_ns``: first delete every entity (a new attempt)."""
    deletions = [] if clear_ns is None else [{"timestamp": stamp(clear_ns), "type": 1, "id": ""}]
    return {"deletions": deletions, "entities": list(entities)}


class SceneRecorder(Recorder):
    """Writes every message to ``inner``, then the scene and safety messages it makes."""

    def __init__(
        self,
        inner: Recorder,
        view: SafetyView,
        workcell: _Workcell,
        participant: _Participant,
        to_ns: Callable[[float], int],
    ) -> None:
        self.inner = inner
        self._view = view
        self._to_ns = to_ns
        cm = 0.01
        self._fist = (
            workcell.fist_x_cm * cm,
            workcell.fist_y_cm * cm,
            workcell.fist_top_m(participant.fist_height_cm),
        )
        self._arm_m = participant.arm_length_cm * cm
        self._lead_in_m = workcell.lead_in_cm * cm
        self._lock = threading.Lock()  # sensor reader threads and the engine write
        self._index = self._attempt = 0
        self._next_tool = self._next_estimate = -math.inf
        self._tool: tuple[float, float, float] | None = None
        self._placed = False  # the workspace box is drawn
        self._contacts = 0

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        self.inner.write(topic, t, message)
        if topic not in _DERIVING:
            return
        with self._lock:
            derived = _DERIVING[topic](self, t, message)
        for out_topic, out in derived:
            self.inner.write(out_topic, t, out)

    def flush(self) -> None:
        self.inner.flush()

    def close(self) -> None:
        self.inner.close()

    # ---- what each topic makes ----------------------------------------------------
    def _on_trial(self, t: float, m: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        ns = self._to_ns(t)
        if m.get("marker") != "start":
            return [(SAFETY, safety_message(self._view, "idle", self._index, self._attempt))]
        self._index, self._attempt = int(m.get("index") or 0), int(m.get("attempt") or 0)
        fx, fy, fz = self._fist
        r = FOREARM_RADIUS_M
        forearm = entity(
            ns,
            PARTICIPANT,
            "forearm",
            cylinders=[
                {
                    "pose": _pose(self._arm_m / 2, 0.0, -r, _ALONG_X),
                    "size": _vec(2 * r, 2 * r, self._arm_m),
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": _color(0.95, 0.75, 0.6, 0.8),
                }
            ],
        )
        fist = entity(
            ns,
            PARTICIPANT,
            "fist",
            spheres=[
                {
                    "pose": _pose(0.0, 0.0, -FIST_DIAMETER_M / 2),
                    "size": _vec(*(FIST_DIAMETER_M,) * 3),
                    "color": _color(0.9, 0.65, 0.5, 0.9),
                }
            ],
        )
        tool = entity(
            ns,
            TOOL,
            "tool",
            cubes=[
                {
                    "pose": _pose(0.0, 0.0, 0.0),
                    "size": _vec(*TOOL_SIZE_M),
                    "color": _color(0.3, 0.6, 0.9, 0.9),
                }
            ],
        )
        self._placed, self._contacts, self._tool = False, 0, None
        self._next_tool = self._next_estimate = -math.inf
        return [
            (TF, frame_transform(ns, WORLD, BASE, (0.0, 0.0, 0.0))),
            (TF, frame_transform(ns, BASE, PARTICIPANT, (fx, fy, fz))),
            (
                SCENE,
                scene_update(
                    forearm, fist, tool, self._sleeve(ns, fx - self._lead_in_m), clear_ns=ns
                ),
            ),
            (SAFETY, safety_message(self._view, "armed", self._index, self._attempt)),
        ]

    def _on_pose(self, t: float, m: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        p = m["pose"]["position"]
        self._tool = (p["x"], p["y"], p["z"])
        out: list[tuple[str, dict[str, Any]]] = []
        if t >= self._next_tool:
            self._next_tool = t + 1.0 / TOOL_TF_HZ
            q = m["pose"]["orientation"]
            out.append((TF, frame_transform(self._to_ns(t), BASE, TOOL, self._tool, q)))
        if not self._placed and self._view.origin is not None:
            self._placed = True  # the start pose is known: draw the workspace, say the box
            box = workspace_box(self._view)
            assert box is not None
            out.append((SCENE, scene_update(self._workspace(self._to_ns(t), box))))
            out.append((SAFETY, safety_message(self._view, "armed", self._index, self._attempt)))
        return out

    def _on_controller(self, t: float, m: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        x = m.get("x_m")
        if not isinstance(x, float | int):
            return []
        return [(SCENE, scene_update(self._sleeve(self._to_ns(t), float(x))))]

    def _on_capacitance(self, t: float, m: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        d = m.get("distance_m")
        if self._tool is None or d is None or not math.isfinite(d) or t < self._next_estimate:
            return []
        self._next_estimate = t + 1.0 / ESTIMATE_HZ
        x, y, z = self._tool
        disc = entity(
            self._to_ns(t),
            BASE,
            "estimate",
            cylinders=[
                {
                    "pose": _pose(x, y, z - d),
                    "size": _vec(0.06, 0.06, 0.002),
                    "bottom_scale": 1.0,
                    "top_scale": 1.0,
                    "color": _color(0.2, 0.9, 0.4, 0.9),
                }
            ],
        )
        return [(SCENE, scene_update(disc))]

    def _on_event(self, t: float, m: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        kind = event_kind(m)
        if kind.startswith(STOP_PREFIX):
            return [(SAFETY, safety_message(self._view, "armed", self._index, self._attempt))]
        if kind != "contact.start" or self._tool is None:
            return []
        self._contacts += 1
        dot = entity(
            self._to_ns(t),
            BASE,
            f"contact-{self._contacts}",
            spheres=[
                {
                    "pose": _pose(*self._tool),
                    "size": _vec(*(CONTACT_DIAMETER_M,) * 3),
                    "color": _color(0.95, 0.2, 0.2, 0.9),
                }
            ],
        )
        return [(SCENE, scene_update(dot))]

    # ---- entities -----------------------------------------------------------------
    def _sleeve(self, ns: int, tool_x: float) -> dict[str, Any]:
        """The arm the tool has passed: a line on the top of the arm from the start to
        the tool's x (never past the shoulder)."""
        fx = self._fist[0]
        start = -self._lead_in_m
        end = min(max(tool_x - fx, start), self._arm_m)
        return entity(
            ns,
            PARTICIPANT,
            "sleeve",
            lines=[
                {
                    "type": 0,
                    "pose": _pose(0.0, 0.0, 0.0),
                    "thickness": 0.012,
                    "scale_invariant": False,
                    "points": [_vec(start, 0.0, 0.005), _vec(end, 0.0, 0.005)],
                    "color": _color(0.55, 0.3, 0.85, 1.0),
                    "colors": [],
                    "indices": [],
                }
            ],
        )

    def _workspace(self, ns: int, box: Mapping[str, float]) -> dict[str, Any]:
        size = _vec(
            box["x_max"] - box["x_min"], box["y_max"] - box["y_min"], box["z_max"] - box["z_min"]
        )
        centre = (
            (box["x_max"] + box["x_min"]) / 2,
            (box["y_max"] + box["y_min"]) / 2,
            (box["z_max"] + box["z_min"]) / 2,
        )
        return entity(
            ns,
            BASE,
            "workspace",
            cubes=[{"pose": _pose(*centre), "size": size, "color": _color(1.0, 0.85, 0.2, 0.08)}],
        )


_Deriver = Callable[[SceneRecorder, float, Mapping[str, Any]], list[tuple[str, dict[str, Any]]]]
_DERIVING: dict[str, _Deriver] = {
    TRIAL: SceneRecorder._on_trial,
    EE_POSE: SceneRecorder._on_pose,
    CONTROLLER: SceneRecorder._on_controller,
    CAPACITANCE: SceneRecorder._on_capacitance,
    EVENTS: SceneRecorder._on_event,
}
