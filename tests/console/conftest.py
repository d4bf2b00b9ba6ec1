"""Fixtures of the console tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from .parts import Rig, make_rig


@pytest.fixture
def rig() -> Iterator[Rig]:
    with make_rig() as r:
        yield r
