"""Core value types shared by every layer: samples, poses, commands, outcomes.

Everything is SI (m, N, N·m, s) with REP 103 axes: x along the arm toward the
shoulder, z up. Times are seconds on the session clock (see ``clock.py``).
These types depend on nothing else in the package. The per-sample types are
named tuples: built millions of times per study, and immutable all the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any, NamedTuple

Vec3 = tuple[float, float, float]

CM = 0.01  # metres per centimetre: input files are in cm, the engine runs in SI

# ``new_tuple(Cls, fields)`` is ``Cls(*fields)`` without the named tuple's generated
# ``__new__`` (a Python call of its own), for the types built per sample and per
# setpoint: every field given (tests/sim/test_built_tuples.py pins their fields)
new_tuple: Any = tuple.__new__


class CapacitanceFrame(NamedTuple):
    """One complete sensor frame, timestamped on the host when it arrived.

    ``raw_counts`` is the filtered reading (Touch Board FDAT) of the wired
    electrode: it *falls* as capacitance rises, i.e. as the arm comes near.
    ``channels`` optionally carries every electrode's FDAT for the record.
    """

    t: float
    raw_counts: int
    channels: tuple[int, ...] = ()


class ForceSample(NamedTuple):
    """One untared force/torque sample in N and N·m, host-timestamped.

    ``status`` is the device status word (0 = healthy); ``sequence`` the
    device's sample counter when it has one (gaps are detected from it).
    """

    t: float
    force: Vec3
    torque: Vec3
    status: int = 0
    sequence: int | None = None


class Pose(NamedTuple):
    """End-effector pose in the robot frame: position (m) and unit quaternion (a named
    tuple: every tick reads one and every setpoint makes two)."""

    position: Vec3
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    @property
    def x(self) -> float:
        return self.position[0]

    @property
    def y(self) -> float:
        return self.position[1]

    @property
    def z(self) -> float:
        return self.position[2]

    def moved(self, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> Pose:
        x, y, z = self.position
        return Pose((x + dx, y + dy, z + dz), self.orientation)


@dataclass(frozen=True, slots=True)
class MotionCommand:
    """A Cartesian position target for the end effector, issued at ``t``."""

    t: float
    target: Pose
    source: str = "controller"


def norm(v: Vec3) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


class Outcome(StrEnum):
    """How an attempt ended, from the study's point of view."""

    SUCCESS = "success"
    CAUGHT = "caught"
    MISSED = "missed"
    ABORTED = "aborted"
    FAULT = "fault"
    INTERRUPTED = "interrupted"
    COMPLETED = "completed"  # calibration sweeps and other trials without a dressing result


class StopReason(StrEnum):
    """Why the robot stopped moving in an attempt (or between attempts).

    One table, each raised where it belongs (``docs/safety.md`` lists detector,
    reaction and the test of each)."""

    COMPLETED = "completed"
    FORCE_LIMIT = "force_limit"  # tared |F| over the limit (the F/T reader thread)
    OPERATOR = "operator"  # the halt key (or Ctrl-C / hang-up)
    ORIENTATION = "orientation"  # a setpoint tilted from the tool orientation, or too fast
    WORKSPACE = "workspace"  # a setpoint outside the rig's box or the trial's bounds
    FOLLOWING_ERROR = "following_error"  # measured pose too far from the commanded one
    FROZEN_FT = "frozen_ft"  # identical F/T samples for longer than noise allows
    FROZEN_CAPACITANCE = "frozen_capacitance"  # identical capacitance frames, too many
    STALE_FT = "stale_ft"  # no F/T sample within the bound
    STALE_CAPACITANCE = "stale_capacitance"  # no capacitance frame within the bound
    FT_FAULT = "ft_fault"  # the F/T sensor's own fault: status word, disconnect
    CAPACITANCE_FAULT = "capacitance_fault"  # the capacitive sensor's own fault
    ROBOT_FAULT = "robot_fault"  # the robot reports a fault (protective stop, error)
    ROBOT_CONNECTION = "robot_connection"  # robot state stale or connection lost
    CONTROL_OVERRUN = "control_overrun"  # the control loop missed its period by too much
    HALT_FAILED = "halt_failed"  # halt raised or hung: use the hardware emergency stop
    ADAPTER_ERROR = "adapter_error"  # the robot adapter raised an unexpected error
    SENSOR_ERROR = "sensor_error"  # a sensor subscriber raised (a software fault)
    RECORDER_ERROR = "recorder_error"  # the recording cannot be written
    HOST_STALL = "host_stall"  # this process was not scheduled in time: the machine is overloaded
    INTERRUPTED = "interrupted"  # the process died during the attempt (set at resume)


@dataclass(frozen=True, slots=True)
class ContactEvent:
    """A span in which the estimated distance was below the contact threshold."""

    start_t: float
    end_t: float
    peak_force_n: float

    @property
    def duration_s(self) -> float:
        return self.end_t - self.start_t


@dataclass(slots=True)
class SafetyStop:
    """A latched stop: why, when, and the value that tripped it."""

    reason: StopReason
    t: float
    detail: str
    value: float | None = None
    extra: dict[str, float] = field(default_factory=dict)
