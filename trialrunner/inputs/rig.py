"""The rig description (format ``trialrunner.rig/1``): which devices, where, and limits.

A rig is lab-specific: the robot adapter, capacitive sensor driver and force/torque
driver by registered backend name (``devices/registry.py``) with their parameters,
calibration constants that override the protocol's sensor model, and hard safety
maxima that no protocol can exceed: force, speed, tool tilt and angular rate,
following error and the workspace box every motion stays in (``docs/safety.md``),
and the safety watchdogs' bounds.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool, field_validator

from trialrunner.inputs.bounds import AngleDeg, AngularRateDegS, DurationS, LengthCm, PositionCm
from trialrunner.inputs.protocol.model import SensorModelSpec
from trialrunner.inputs.strict import Listed, Strict

RIG_FORMAT = "trialrunner.rig/1"


class DeviceSpec(Strict):
    driver: str = Field(
        pattern=r"^[a-z0-9][a-z0-9_.:-]*$",
        description="Registered backend name, e.g. 'sim', 'touchboard', 'ati-can', 'ati-rdt'.",
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="Driver parameters (validated by the driver)."
    )


class WorkspaceBox(Strict):
    """The box every commanded position stays in, transit and retreat included: x and
    y relative to the fist's place (robot frame), z above the floor (cm)."""

    x_min_cm: PositionCm = Field(-30.0, description="Least x, relative to the fist (cm).")
    x_max_cm: PositionCm = Field(120.0, description="Greatest x, relative to the fist (cm).")
    y_min_cm: PositionCm = Field(-40.0, description="Least y, relative to the fist (cm).")
    y_max_cm: PositionCm = Field(40.0, description="Greatest y, relative to the fist (cm).")
    z_min_cm: PositionCm = Field(
        30.0, description="Lowest z above the floor (cm): the tool never goes lower."
    )
    z_max_cm: PositionCm = Field(250.0, description="Highest z above the floor (cm).")


class HardLimits(Strict):
    force_limit_n: float = Field(
        10.0, gt=0, le=200, description="Highest force limit any protocol may set on this rig (N)."
    )
    max_speed_cm_s: float = Field(
        10.0, gt=0, le=100, description="Fastest end-effector speed this rig allows (cm/s)."
    )
    max_tool_tilt_deg: AngleDeg = Field(
        5.0,
        gt=0,
        le=45,
        description="A setpoint whose orientation differs from workcell.tool_orientation_xyzw "
        "by more than this is refused (stop reason orientation).",
    )
    max_angular_speed_deg_s: AngularRateDegS = Field(
        30.0,
        gt=0,
        le=180,
        description="Fastest change of the commanded tool orientation (deg/s); faster is "
        "refused (stop reason orientation).",
    )
    max_following_error_cm: LengthCm = Field(
        10.0,
        gt=0,
        le=50,
        description="Measured end-effector position farther than this from the commanded "
        "one, for longer than following_error_s, halts (stop reason following_error).",
    )
    following_error_s: DurationS = Field(
        0.5,
        gt=0,
        le=10,
        description="How long the following error may exceed its bound (a compliant arm lags "
        "briefly) before the halt (s).",
    )
    workspace_box: WorkspaceBox = Field(
        default_factory=WorkspaceBox,
        description="The box every motion stays in, transit and retreat included "
        "(stop reason workspace).",
    )


class Watchdogs(Strict):
    """Bounds of the detectors that run beside the data path (``docs/safety.md``)."""

    frozen_ft_samples: int = Field(
        25,
        ge=3,
        le=100_000,
        description="This many consecutive F/T samples identical in all six channels is a "
        "frozen sensor (stop reason frozen_ft). Six noisy channels never all repeat for long.",
    )
    frozen_capacitance_frames: int = Field(
        180,
        ge=10,
        le=1_000_000,
        description="This many consecutive identical capacitance frames is a frozen sensor "
        "(stop reason frozen_capacitance). An MPR121 FDAT value can hold still for a second "
        "at rest, hence a long, frame-counted window.",
    )
    stale_robot_state_s: DurationS = Field(
        0.5,
        gt=0,
        le=10,
        description="A robot whose latest measured state is older than this halts (stop "
        "reason robot_connection); only for adapters that stamp their state.",
    )
    control_overrun_s: DurationS = Field(
        0.25,
        gt=0,
        le=10,
        description="A control loop silent for longer than this while the robot may move "
        "halts (stop reason control_overrun), e.g. a move_to that blocks.",
    )
    halt_timeout_s: DurationS = Field(
        0.2,
        gt=0,
        le=5,
        description="A halt that has not returned after this long is retried, then "
        "escalated (stop reason halt_failed: use the hardware emergency stop).",
    )
    halt_retries: int = Field(2, ge=0, le=10, description="Retries of a failed halt.")
    min_robot_state_hz: float = Field(
        20.0,
        ge=1,
        le=10_000,
        description="The robot's measured state must arrive at least this often (adapters "
        "that stamp their state): checked when every session starts and by the safety "
        "watchdog while the robot may move (stop reason robot_connection).",
    )
    device_recovery_s: DurationS = Field(
        2.0,
        gt=0,
        le=600,
        description="After a device fault, the device must deliver fresh data for this long "
        "before the operator is asked to go on (s).",
    )
    device_wait_s: DurationS = Field(
        60.0,
        gt=0,
        le=3600,
        description="How long to wait for a faulted device to recover before the session "
        "ends, resumably (s).",
    )


class Workcell(Strict):
    """Where the participant's fist is placed in the robot frame (x, y; z is the floor
    plus the participant's measured fist height), how trials approach it, and how the
    tool is held."""

    fist_x_cm: float = Field(60.0, ge=-300, le=300, description="Fist position, robot x (cm).")
    fist_y_cm: float = Field(-50.0, ge=-300, le=300, description="Fist position, robot y (cm).")
    lead_in_cm: float = Field(
        5.0, ge=0, le=50, description="Start this far before the fist along the arm (cm)."
    )
    clearance_cm: float = Field(
        25.0, gt=0, le=100, description="Height above the fist for baseline and transit (cm)."
    )
    floor_z_cm: PositionCm = Field(
        0.0,
        ge=-300,
        le=300,
        description="Where the floor is in the robot's command frame, z (cm); a "
        "participant's fist height is measured from the floor.",
    )
    tool_orientation_xyzw: Annotated[tuple[float, float, float, float], Listed] = Field(
        (0.0, 0.0, 0.0, 1.0),
        description="The tool's orientation in the robot's command frame as a unit "
        "quaternion [x, y, z, w]; every setpoint carries it.",
    )

    @field_validator("tool_orientation_xyzw")
    @classmethod
    def _unit(cls, q: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        n = math.sqrt(sum(c * c for c in q))
        if not math.isfinite(n) or abs(n - 1.0) > 1e-3:
            raise ValueError(f"must be a unit quaternion [x, y, z, w]; its norm is {n:.4g}")
        return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)

    def fist_top_m(self, fist_height_cm: float) -> float:
        """The top of the participant's fist, robot z (m)."""
        return (self.floor_z_cm + fist_height_cm) * 0.01


class Rig(Strict):
    format: Literal["trialrunner.rig/1"] = Field(description="Format and version.")
    id: str = Field(
        pattern=r"^[a-z0-9][a-z0-9_-]*$", max_length=64, description="Name of this rig."
    )
    description: str = Field("", description="What the rig is, for people.")
    simulated: StrictBool = Field(False, description="True if any device is simulated (dry runs).")
    robot: DeviceSpec = Field(description="The robot adapter.")
    capacitive: DeviceSpec = Field(description="The capacitive proximity sensor driver.")
    force_torque: DeviceSpec = Field(description="The force/torque sensor driver.")
    calibration: SensorModelSpec | None = Field(
        None, description="This tool's fitted sensor model; overrides the protocol's."
    )
    limits: HardLimits = Field(
        default_factory=HardLimits, description="Hard maxima no protocol may exceed."
    )
    workcell: Workcell = Field(
        default_factory=Workcell, description="Where the participant sits in the robot frame."
    )
    watchdogs: Watchdogs = Field(
        default_factory=Watchdogs, description="Bounds of the safety watchdogs."
    )
