"""Fixtures for the sim tests: the paper's protocol and a sim rig that is always closed."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from sim_harness import Rig, load_protocol

from trialrunner.inputs.protocol.model import Protocol
from trialrunner.sim.participants import sample_participant


@pytest.fixture(scope="session")
def protocol() -> Protocol:
    return load_protocol()


@pytest.fixture
def rig(protocol: Protocol) -> Iterator[Rig]:
    r = Rig(sample_participant(1, 7), protocol, 7)
    try:
        yield r
    finally:
        r.close()
