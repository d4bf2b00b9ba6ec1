"""The few ROS message types a Cartesian arm is driven with, as rosbridge JSON.

rosbridge carries messages as JSON objects whose fields are the ROS message's
fields. ROS 1 and ROS 2 differ in two places this module hides:

- type names: ``geometry_msgs/PoseStamped`` (ROS 1) and ``geometry_msgs/msg/PoseStamped``
  (ROS 2; services ``std_srvs/srv/Trigger``);
- ``std_msgs/Header``: ROS 1 has ``seq`` and a stamp of ``{secs, nsecs}``, ROS 2 no
  ``seq`` and a stamp of ``{sec, nanosec}``.

Messages are built for one ROS version (``RosTypes``) and parsed from either, so a
state topic relayed through a ``ros1_bridge`` still reads. Positions are metres,
orientations unit quaternions ``(x, y, z, w)``, all in the message's ``frame_id``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

from trialrunner.errors import OperationError
from trialrunner.types import Pose, Vec3

RosVersion = Literal[1, 2]
Quat = tuple[float, float, float, float]

POSE_STAMPED = "PoseStamped"
TWIST_STAMPED = "TwistStamped"
TWIST = "Twist"  # unstamped: e.g. Kinova's ROS 2 twist controllers
COMMAND_TYPES = (POSE_STAMPED, TWIST_STAMPED, TWIST)


class RosMessageError(OperationError, ValueError):
    """A message (or type name) is not what the rig says the topic carries."""


@dataclass(frozen=True, slots=True)
class RosType:
    """A ROS type name split into its package and name, with its ROS version if the
    spelling says (``pkg/msg/Name`` is ROS 2; ``pkg/Name`` is valid in both)."""

    package: str
    kind: str  # "msg" or "srv"
    name: str
    explicit_ros2: bool

    @classmethod
    def parse(cls, text: str, kind: str = "msg") -> RosType:
        parts = text.strip().split("/")
        if len(parts) == 2 and all(parts):
            return cls(parts[0], kind, parts[1], False)
        if len(parts) == 3 and all(parts) and parts[1] == kind:
            return cls(parts[0], kind, parts[2], True)
        raise RosMessageError(
            f"{text!r} is not a ROS {kind} type name (expected 'package/Name' or "
            f"'package/{kind}/Name')"
        )

    def spelled(self, version: RosVersion) -> str:
        if version == 2:
            return f"{self.package}/{self.kind}/{self.name}"
        return f"{self.package}/{self.name}"

    def same_as(self, other: RosType) -> bool:
        return (self.package, self.kind, self.name) == (other.package, other.kind, other.name)


def same_type(a: str, b: str, kind: str = "msg") -> bool:
    """Whether two spellings name the same type (ROS 1 and ROS 2 spellings agree)."""
    try:
        return RosType.parse(a, kind).same_as(RosType.parse(b, kind))
    except RosMessageError:
        return False


@dataclass(frozen=True, slots=True)
class Stamped:
    """A parsed ``PoseStamped``: the pose and its header."""

    pose: Pose
    frame_id: str
    stamp_s: float


class RosTypes:
    """Builds headers and messages for one ROS version."""

    def __init__(self, version: RosVersion) -> None:
        self.version = version
        self._seq = 0

    def header(self, frame_id: str, t_s: float) -> dict[str, Any]:
        secs = math.floor(t_s)
        nsecs = min(round((t_s - secs) * 1e9), 999_999_999)
        if self.version == 2:
            return {"stamp": {"sec": secs, "nanosec": nsecs}, "frame_id": frame_id}
        self._seq += 1
        return {"seq": self._seq, "stamp": {"secs": secs, "nsecs": nsecs}, "frame_id": frame_id}

    def pose_stamped(self, pose: Pose, frame_id: str, t_s: float) -> dict[str, Any]:
        x, y, z = pose.position
        qx, qy, qz, qw = pose.orientation
        return {
            "header": self.header(frame_id, t_s),
            "pose": {
                "position": {"x": x, "y": y, "z": z},
                "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
            },
        }

    def twist_stamped(
        self, linear: Vec3, angular: Vec3, frame_id: str, t_s: float
    ) -> dict[str, Any]:
        return {
            "header": self.header(frame_id, t_s),
            "twist": {
                "linear": {"x": linear[0], "y": linear[1], "z": linear[2]},
                "angular": {"x": angular[0], "y": angular[1], "z": angular[2]},
            },
        }


def twist(linear: Vec3, angular: Vec3) -> dict[str, Any]:
    """An unstamped ``geometry_msgs/Twist`` (no header in either ROS version)."""
    return {
        "linear": {"x": linear[0], "y": linear[1], "z": linear[2]},
        "angular": {"x": angular[0], "y": angular[1], "z": angular[2]},
    }


def stamp_seconds(header: Any) -> float:
    """The header's stamp in seconds, from either version's field names."""
    try:
        stamp = header["stamp"]
        if "sec" in stamp:
            return float(stamp["sec"]) + float(stamp.get("nanosec", 0)) * 1e-9
        return float(stamp["secs"]) + float(stamp.get("nsecs", 0)) * 1e-9
    except (KeyError, TypeError, ValueError) as exc:
        raise RosMessageError(f"header has no readable stamp: {header!r}") from exc


def _vec(obj: Any, keys: str) -> tuple[float, ...]:
    values = tuple(float(obj[k]) for k in keys)
    if not all(math.isfinite(v) for v in values):
        raise RosMessageError(f"non-finite value in {obj!r}")
    return values


def parse_pose_stamped(msg: Any) -> Stamped:
    """A ``geometry_msgs/PoseStamped`` from rosbridge JSON (either ROS version)."""
    try:
        p = msg["pose"]
        x, y, z = _vec(p["position"], "xyz")
        qx, qy, qz, qw = _vec(p["orientation"], "xyzw")
        header = msg["header"]
        frame_id = str(header.get("frame_id", ""))
    except (KeyError, TypeError, ValueError) as exc:
        raise RosMessageError(f"not a geometry_msgs/PoseStamped: {exc!r}") from exc
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if n < 1e-6:
        raise RosMessageError("PoseStamped orientation is not a unit quaternion (all zero)")
    quat = (qx / n, qy / n, qz / n, qw / n)
    return Stamped(Pose((x, y, z), quat), frame_id, stamp_seconds(header))


def parse_twist_stamped(msg: Any) -> tuple[Vec3, Vec3]:
    """A ``TwistStamped``'s (or an unstamped ``Twist``'s) linear and angular parts."""
    try:
        t = msg.get("twist", msg)
        lx, ly, lz = _vec(t["linear"], "xyz")
        ax, ay, az = _vec(t["angular"], "xyz")
    except (KeyError, TypeError, ValueError) as exc:
        raise RosMessageError(f"not a geometry_msgs/TwistStamped: {exc!r}") from exc
    return (lx, ly, lz), (ax, ay, az)


# ---- quaternions -------------------------------------------------------------------


def quat_multiply(a: Quat, b: Quat) -> Quat:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def quat_conjugate(q: Quat) -> Quat:
    return (-q[0], -q[1], -q[2], q[3])


def rotation_vector(frm: Quat, to: Quat) -> Vec3:
    """The rotation taking ``frm`` to ``to`` as axis × angle (rad), shortest way round."""
    dx, dy, dz, dw = quat_multiply(to, quat_conjugate(frm))
    if dw < 0.0:
        dx, dy, dz, dw = -dx, -dy, -dz, -dw
    s = math.sqrt(dx * dx + dy * dy + dz * dz)
    if s < 1e-12:
        return (0.0, 0.0, 0.0)
    angle = 2.0 * math.atan2(s, dw)
    return (dx / s * angle, dy / s * angle, dz / s * angle)


def angle_between_deg(a: Quat, b: Quat) -> float:
    rx, ry, rz = rotation_vector(a, b)
    return math.degrees(math.sqrt(rx * rx + ry * ry + rz * rz))


def integrate_rotation(q: Quat, omega: Vec3, dt: float) -> Quat:
    """``q`` turned by angular velocity ``omega`` (rad/s, fixed frame) for ``dt`` s."""
    wx, wy, wz = omega[0] * dt, omega[1] * dt, omega[2] * dt
    angle = math.sqrt(wx * wx + wy * wy + wz * wz)
    if angle < 1e-15:
        return q
    s = math.sin(angle / 2.0) / angle
    turned = quat_multiply((wx * s, wy * s, wz * s, math.cos(angle / 2.0)), q)
    n = math.sqrt(sum(c * c for c in turned))
    return (turned[0] / n, turned[1] / n, turned[2] / n, turned[3] / n)
