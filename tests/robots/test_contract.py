"""The adapter contract check (``trialrunner.devices.contract``) passes the shipped
rosbridge adapter over a real WebSocket, and catches each mistake issue 22 found in a
third-party adapter written from the docs alone."""

from __future__ import annotations

import time
from typing import Any

import pytest
from pydantic import BaseModel

from tests.robots.conftest import params_for
from trialrunner.clock import WallClock
from trialrunner.devices.base import RobotAdapter
from trialrunner.devices.contract import ContractError, check_robot_adapter
from trialrunner.devices.registry import params_problem
from trialrunner.drivers.rosbridge import RosbridgeParams, RosbridgeRobot
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.types import Pose


def test_the_rosbridge_adapter_keeps_the_contract() -> None:
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        check_robot_adapter(
            lambda clock: RosbridgeRobot("robot", params_for(em), clock),
            make_stale=lambda robot: em.inject_silence(5.0),
        )


class Loose(BaseModel):  # a plain pydantic model: a typo would be accepted
    speed: float = 1.0


class ThirdParty(RobotAdapter):
    """What issue 22's third-party adapter did, one mistake per flag."""

    Params: Any = RosbridgeParams

    def __init__(self, name: str, params: dict[str, Any], context: object) -> None:
        super().__init__(name)
        self._lock = "mine"  # the base class's private name, once: robot check hung
        self._monotonic = bool(params.get("monotonic"))
        self._clock = context

    def _open_device(self) -> None: ...

    def pose(self) -> Pose:
        return Pose((0.5, -0.5, 1.0))

    def state_time(self) -> float | None:
        assert isinstance(self._clock, WallClock)
        return time.monotonic() if self._monotonic else self._clock.now()

    def _move_to(self, target: Pose) -> None: ...

    def _halt(self) -> None: ...


def test_a_backend_attribute_named_like_the_base_classes_cannot_break_it() -> None:
    arm = ThirdParty("robot", {}, WallClock())
    arm.open()  # the base class's lock is its own (name-mangled): no clash, no hang
    assert arm.is_open and arm.halt() is None
    arm.close()
    assert not arm.is_open


def test_the_contract_catches_a_state_time_off_the_session_clock() -> None:
    with pytest.raises(ContractError, match="ahead of the session clock"):
        check_robot_adapter(lambda clock: ThirdParty("robot", {"monotonic": True}, clock))


def test_a_params_model_that_accepts_unknown_fields_is_refused() -> None:
    class Sloppy(ThirdParty):
        Params = Loose

    assert "accepts unknown fields" in str(params_problem(Sloppy))
    with pytest.raises(ContractError, match="accepts unknown fields"):
        check_robot_adapter(lambda clock: Sloppy("robot", {}, clock))


def test_overriding_halt_is_refused_when_the_class_is_defined() -> None:
    with pytest.raises(TypeError, match="overrides halt"):

        class Overrides(ThirdParty):
            def halt(self) -> Exception | None:  # type: ignore[override]
                return None


def test_the_contract_catches_a_position_resolution_not_in_metres() -> None:
    class Millimetres(ThirdParty):
        def position_resolution_m(self) -> float:
            return 0.1  # meant as 0.1 mm: robot jog would accept a miss of 10 cm

    with pytest.raises(ContractError, match=r"position_resolution_m\(\) 0.1 is not metres"):
        check_robot_adapter(lambda clock: Millimetres("robot", {}, clock))
