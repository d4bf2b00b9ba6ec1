"""The rig description (format ``trialrunner.rig/1``): which devices, where, and limits.

A rig is lab-specific: the robot adapter, capacitive sensor driver and force/torque
driver by registered backend name (``devices/registry.py``) with their parameters,
calibration constants that override the protocol's sensor model, and hard safety
maxima that no protocol can exceed.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, StrictBool

from trialrunner.protocol.model import SensorModelSpec, Strict

RIG_FORMAT = "trialrunner.rig/1"


class DeviceSpec(Strict):
    driver: str = Field(
        pattern=r"^[a-z0-9][a-z0-9_.:-]*$",
        description="Registered backend name, e.g. 'sim', 'touchboard', 'ati-can', 'ati-rdt'.",
    )
    params: dict[str, Any] = Field(
        default_factory=dict, description="Driver parameters (validated by the driver)."
    )


class HardLimits(Strict):
    force_limit_n: float = Field(
        10.0, gt=0, le=200, description="Highest force limit any protocol may set on this rig (N)."
    )
    max_speed_cm_s: float = Field(
        10.0, gt=0, le=100, description="Fastest end-effector speed this rig allows (cm/s)."
    )


class Workcell(Strict):
    """Where the participant's fist is placed in the robot frame (x, y; z comes from
    the participant's measured fist height), and how trials approach it."""

    fist_x_cm: float = Field(60.0, ge=-300, le=300, description="Fist position, robot x (cm).")
    fist_y_cm: float = Field(-50.0, ge=-300, le=300, description="Fist position, robot y (cm).")
    lead_in_cm: float = Field(
        5.0, ge=0, le=50, description="Start this far before the fist along the arm (cm)."
    )
    clearance_cm: float = Field(
        25.0, gt=0, le=100, description="Height above the fist for baseline and transit (cm)."
    )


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
