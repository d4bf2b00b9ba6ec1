"""Device backends by name, imported lazily (the python-can interface registry model).

A rig names its devices (``sim``, ``touchboard``, ``ati-can``, ``ati-rdt`` …); each
name maps to ``module:Class`` for its role. A lab adds its own robot adapter or
sensor as a plugin through the ``trialrunner.devices`` entry-point group, with
names of the form ``<role>.<name>`` (e.g. ``robot.ur5e = mylab.ur:URAdapter``).

Every backend class is constructed as ``Class(name, params, context)`` where
``params`` are the rig's parameters for it (the backend validates them) and
``context`` carries what a simulated backend needs (the clock and the world).
A backend whose ``Params`` model does not forbid unknown fields is refused
(``params_problem``): a typo in a rig must never be silently ignored.
"""

from __future__ import annotations

import functools
import importlib
import sys
from importlib.metadata import entry_points
from typing import Any, Literal

from pydantic import BaseModel

Role = Literal["robot", "capacitive", "force_torque"]

BACKENDS: dict[Role, dict[str, str]] = {
    "robot": {
        "sim": "trialrunner.sim.devices:SimRobot",
        "rosbridge": "trialrunner.drivers.rosbridge:RosbridgeRobot",
    },
    "capacitive": {
        "sim": "trialrunner.sim.devices:SimCapacitiveSensor",
        "touchboard": "trialrunner.drivers.touchboard:TouchBoardSensor",
    },
    "force_torque": {
        "sim": "trialrunner.sim.devices:SimForceTorqueSensor",
        "ati-can": "trialrunner.drivers.ati_can:AtiNetCanSensor",
        "ati-rdt": "trialrunner.drivers.ati_rdt:AtiRdtSensor",
        "netft-can": "trialrunner.drivers.netft_can:NetFtCanSensor",
    },
}


class UnknownBackend(LookupError):
    pass


def _plugins(role: Role) -> dict[str, str]:
    found: dict[str, str] = {}
    for ep_name, value in _entry_points(tuple(sys.path)):
        prefix, _, name = ep_name.partition(".")
        if prefix == role and name:
            found[name] = value
    return found


@functools.lru_cache(maxsize=8)
def _entry_points(path: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    """The group's entry points on this import path: a scan of every installed
    distribution (~10 ms), read once per path rather than once per device opened
    (a campaign opens three per session); a folder put on the path is a new scan."""
    return tuple((ep.name, ep.value) for ep in entry_points(group="trialrunner.devices"))


def available(role: Role) -> dict[str, str]:
    return {**BACKENDS[role], **_plugins(role)}


def backend_class(role: Role, name: str) -> Any:
    """The class registered for ``name`` in ``role``; a clear error if there is none."""
    table = available(role)
    if name not in table:
        known = ", ".join(sorted(table))
        raise UnknownBackend(f"no {role} driver named {name!r}; known: {known}")
    module_name, _, class_name = table[name].partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UnknownBackend(f"{role} driver {name!r} could not be imported: {exc}") from exc
    cls = getattr(module, class_name)
    problem = params_problem(cls)
    if problem is not None:
        raise UnknownBackend(f"{role} driver {name!r} ({table[name]}): {problem}")
    return cls


def params_problem(cls: Any) -> str | None:
    """Why a backend's ``Params`` would let a rig's mistake through (None: it would
    not). Every backend exposes a pydantic model that forbids unknown fields, so a
    misspelt parameter is an error at its line instead of a silently used default."""
    model = getattr(cls, "Params", None)
    if not (isinstance(model, type) and issubclass(model, BaseModel)):
        return "it has no Params (a pydantic model of its rig parameters)"
    if model.model_config.get("extra") != "forbid":
        return (
            f"its Params {model.__name__} accepts unknown fields: set "
            "model_config = ConfigDict(extra='forbid')"
        )
    return None
