"""trialrunner: run, record and summarize human-subject trials with an assistive robot.

The public API is what ``__all__`` names (documented in ``docs/api.md``); everything
else may change between versions. Names load on first use, so ``import
trialrunner`` stays cheap (no engine, drivers or analysis until asked for).
"""

from __future__ import annotations

from importlib import import_module
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING, Any

try:
    __version__ = version("trialrunner")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

# public name -> the module that defines it
_PUBLIC = {
    # errors: one root, three families
    "TrialrunnerError": "trialrunner.errors",
    "InputError": "trialrunner.errors",
    "InitializationError": "trialrunner.errors",
    "OperationError": "trialrunner.errors",
    "SessionError": "trialrunner.errors",
    "DeviceError": "trialrunner.devices.base",
    "Problem": "trialrunner.errors",
    # the input files
    "load_protocol": "trialrunner.inputs.loader",
    "load_rig": "trialrunner.inputs.loader",
    "plan_session": "trialrunner.inputs.protocol.plan",
    # a session, described once and run
    "SessionSpec": "trialrunner.session.spec",
    "Operator": "trialrunner.session.spec",
    "run_spec": "trialrunner.session.assembly",
    "open_for_resume": "trialrunner.session.resume",
    # the modes
    "DryRunJob": "trialrunner.modes.dry_run",
    "run_participant": "trialrunner.modes.dry_run",
    "resume": "trialrunner.modes.resume",
    # reading what was recorded
    "summarize_sessions": "trialrunner.analysis.summary",
}

__all__ = [
    "DeviceError", "DryRunJob", "InitializationError", "InputError", "OperationError",
    "Operator", "Problem", "SessionError", "SessionSpec", "TrialrunnerError", "__version__",
    "load_protocol", "load_rig", "open_for_resume", "plan_session", "resume", "run_participant",
    "run_spec", "summarize_sessions",
]  # fmt: skip

if TYPE_CHECKING:
    from trialrunner.analysis.summary import summarize_sessions
    from trialrunner.devices.base import DeviceError
    from trialrunner.errors import (
        InitializationError,
        InputError,
        OperationError,
        Problem,
        SessionError,
        TrialrunnerError,
    )
    from trialrunner.inputs.loader import load_protocol, load_rig
    from trialrunner.inputs.protocol.plan import plan_session
    from trialrunner.modes.dry_run import DryRunJob, run_participant
    from trialrunner.modes.resume import resume
    from trialrunner.session.assembly import run_spec
    from trialrunner.session.resume import open_for_resume
    from trialrunner.session.spec import Operator, SessionSpec


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'trialrunner' has no attribute {name!r}")
    value = getattr(import_module(module), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
