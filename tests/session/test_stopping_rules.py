"""A stopping rule counts the participant's results, not the machine's: an attempt a
host stall ended (this process was not scheduled: an overloaded machine) is no
result, as it uses up no ``max_attempts``, unless the rule counts that reason."""

from __future__ import annotations

from trialrunner.inputs.protocol.design import StoppingRule
from trialrunner.recording.journal import Attempt
from trialrunner.session.conductor import rule_fires

SUCCESS = frozenset({"success"})


def _rule(count: dict[str, object], threshold: int = 2, consecutive: bool = False) -> StoppingRule:
    fields = {"threshold": threshold, "consecutive": consecutive}
    return StoppingRule.model_validate({"id": "r", "scope": "session", "count": count, **fields})


def _a(n: int, outcome: str, reason: str | None) -> Attempt:
    return Attempt(n, outcome, reason, None)


FAULT = _a(1, "fault", "stale_ft")
STALL = _a(2, "fault", "host_stall")
INTERRUPTED = _a(3, "interrupted", "interrupted")


def test_a_failure_rule_counts_faults_but_not_host_stalls() -> None:
    rule = _rule({"failure": True})
    assert rule_fires(rule, [FAULT, _a(2, "fault", "stale_capacitance")], SUCCESS)
    assert not rule_fires(rule, [FAULT, STALL, INTERRUPTED], SUCCESS)
    assert not rule_fires(_rule({"outcome": ["fault"]}), [FAULT, STALL], SUCCESS)


def test_a_host_stall_breaks_no_run_of_consecutive_results() -> None:
    """A stall between two force stops neither counts nor resets the run."""
    rule = _rule({"stop_reason": "force_limit"}, consecutive=True)
    force = _a(1, "caught", "force_limit")
    assert rule_fires(rule, [force, STALL, force], SUCCESS)
    assert not rule_fires(rule, [force, _a(2, "success", "completed"), force], SUCCESS)


def test_a_rule_that_names_host_stall_counts_it() -> None:
    assert rule_fires(_rule({"stop_reason": "host_stall"}), [STALL, STALL], SUCCESS)
