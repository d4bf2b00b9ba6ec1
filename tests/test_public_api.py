"""The public API: ``trialrunner.__all__``, each name documented, cheap to import."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

import trialrunner

REPO = Path(__file__).resolve().parents[1]


def test_every_public_name_resolves_and_is_documented() -> None:
    doc = (REPO / "docs" / "api.md").read_text(encoding="utf-8")
    for name in trialrunner.__all__:
        assert getattr(trialrunner, name) is not None
        assert re.search(rf"`{re.escape(name)}[`(]", doc), f"docs/api.md does not document {name}"
    assert set(trialrunner.__all__) <= set(dir(trialrunner))


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'nothing_here'"):
        _ = trialrunner.nothing_here


def test_importing_the_package_loads_nothing_heavy() -> None:
    code = (
        "import json, sys, trialrunner; "
        "print(json.dumps(sorted(m for m in sys.modules if m.startswith('trialrunner'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO)  # fmt: skip
    assert json.loads(out.stdout) == ["trialrunner"]


def test_every_error_has_one_root_and_a_family() -> None:
    from trialrunner import (
        DeviceError,
        InitializationError,
        InputError,
        OperationError,
        SessionError,
        TrialrunnerError,
    )
    from trialrunner.devices.base import RobotConnectionError
    from trialrunner.live.errors import LiveError
    from trialrunner.recording.base import RecorderError
    from trialrunner.recording.journal import JournalError
    from trialrunner.recording.store import SessionStoreError

    assert issubclass(DeviceError, InitializationError)  # cannot be opened: nothing ran
    assert issubclass(RobotConnectionError, OperationError)  # lost while running
    assert issubclass(SessionError, OperationError)
    for cls in (RecorderError, JournalError, SessionStoreError):
        assert issubclass(cls, OperationError), cls
    assert issubclass(LiveError, InputError)
    for family in (InputError, InitializationError, OperationError):
        assert issubclass(family, TrialrunnerError)
    assert not issubclass(InputError, OperationError)


def test_all_and_the_lazy_table_agree() -> None:
    from trialrunner import _PUBLIC

    assert set(trialrunner.__all__) == {"__version__", *_PUBLIC}
