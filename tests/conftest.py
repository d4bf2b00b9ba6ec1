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


# The modules that take longest (wall time, measured with a per-test timer over the
# whole suite on 2 cores) start first, so the parallel workers finish together
# instead of one running a long module at the end while the others idle.
SLOWEST_FIRST = (
    "tests/conformance/test_rehearsals.py",  # mostly waits on the wall clock: start it first
    "tests/engine/test_findings.py",
    "tests/campaign/test_campaign.py",
    "tests/conformance/test_modes.py",
    "tests/cli/test_dry_run.py",
    "tests/robots/test_robot_faults.py",
    "tests/sweep/test_sweep_run.py",
    "tests/test_bench_scripts.py",
    "tests/console/test_answers_kept.py",
    "tests/sweep/test_sweep_ray.py",
    "tests/recording/test_journal_damage.py",
    "tests/sim/test_sim_closed_loop.py",
    "tests/safety/test_recovery.py",
    "tests/console/test_resume.py",
    "tests/recording/test_kill_resume.py",
    "tests/console/test_steps.py",
    "tests/robots/test_gate_race.py",
    "tests/devices/test_rehearsal.py",
    "tests/robots/test_robot_rehearsal.py",
    "tests/console/test_hardware_stop.py",
    "tests/console/test_mistakes.py",
    "tests/live/test_live_resume.py",
    "tests/console/test_e2e.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    stale = [path for path in SLOWEST_FIRST if not (REPO / path).is_file()]
    assert not stale, f"tests/conftest.py SLOWEST_FIRST names no test module: {stale}"
    rank = {path: n for n, path in enumerate(SLOWEST_FIRST)}

    def key(item: pytest.Item) -> int:
        path = item.nodeid.split("::")[0]
        return rank.get(path, len(rank))

    items.sort(key=key)  # stable: within a module, and among the rest, the usual order


@pytest.fixture
def repo() -> Path:
    return REPO
