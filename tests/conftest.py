"""Shared test fixtures. Area-specific fixtures live in each area's own conftest."""

from __future__ import annotations

import signal
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent


def pytest_configure(config: pytest.Config) -> None:
    """Ctrl-C as at a terminal. A shell without job control starts a background job
    with SIGINT ignored, and an ignored signal stays ignored in every program it
    starts: the tests that press Ctrl-C on a trialrunner (or send it SIGINT) would
    wait for an exit that never comes."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture
def repo() -> Path:
    return REPO
