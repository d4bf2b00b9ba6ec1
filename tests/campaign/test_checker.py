"""The checker catches each defect a campaign exists to catch (issue 22's list).

Each case feeds ``check_records`` the journal and probe a session with that defect
leaves, and asserts it is flagged; the same records without the defect pass, so
each rule is shown to tell the two apart.
"""

from __future__ import annotations

from typing import Any

from trialrunner.campaign.check import check_records
from trialrunner.sim.faults import Limits

NS = 1_000_000_000
T0 = 1_700_000_000 * NS
LIM = Limits()
PLAN = {"plan": [{"index": 1}, {"index": 2}]}


def _p(seq: int, t: float, ev: str, **fields: Any) -> dict[str, Any]:
    return {"seq": seq, "t_ns": T0 + round(t * NS), "ev": ev, **fields}


def _j(t: float, event: str, **fields: Any) -> dict[str, Any]:
    return {"event": event, "time_ns": T0 + round(t * NS), **fields}


def _journal(*middle: dict[str, Any]) -> list[dict[str, Any]]:
    return [
        _j(0, "session_start"),
        _j(1, "trial_start", index=1, attempt=1),
        _j(5, "trial_end", index=1, attempt=1, outcome="fault", stop_reason="force_limit"),
        *middle,
        _j(6, "trial_start", index=2, attempt=1),
        _j(9, "trial_end", index=2, attempt=1, outcome="success", stop_reason="completed"),
        _j(9, "session_end"),
    ]


def _rules(
    probe: list[dict[str, Any]],
    journal: list[dict[str, Any]] | None = None,
    faults: list[str] | None = None,
    codes: list[int] | None = None,
) -> list[str]:
    manifest = {**PLAN, "sim_faults": faults or []}
    result = check_records("s", manifest, journal or _journal(), probe, LIM, codes or [0])
    return [v.rule for v in result.violations]


def test_a_setpoint_after_a_latched_stop_is_flagged() -> None:
    stop = [_p(1, 1.0, "cmds", last_ns=T0 + 2 * NS, n=100, state_age_s=0.0),
            _p(2, 2.0, "halt", ok=True), _p(3, 2.0, "stop", reason="force_limit")]  # fmt: skip
    ack = [_p(5, 2.5, "ack", reason="force_limit", by="simulated operator"),
           _p(6, 2.6, "cmds", last_ns=T0 + 3 * NS, n=40, state_age_s=0.0)]  # fmt: skip
    assert _rules(stop + ack) == []
    late = _p(4, 2.0003, "cmd", ok=True, state_age_s=0.0)  # 0.3 ms after the latch
    assert _rules([*stop, late, *ack]) == ["command_after_stop"]


def test_a_software_acknowledgement_after_halt_failed_is_flagged() -> None:
    """Only the typed hardware-stop confirmation allows it, whoever the journal names
    (the console says ``operator``, a robot rehearsal its person at the terminal)."""
    for who in ("operator", "person at the terminal"):
        typed = _j(5.4, "note", kind="hardware_stop_confirmed", stop_reason="halt_failed",
                   by=who)  # fmt: skip
        ack = _j(5.5, "note", kind="stop_acknowledged", stop_reason="halt_failed", by=who)
        assert _rules([], _journal(typed, ack)) == []
        assert _rules([], _journal(ack)) == ["software_ack_of_halt_failed"]
    by_software = _j(5.5, "note", kind="stop_acknowledged", stop_reason="halt_failed",
                     by="simulated operator")  # fmt: skip
    assert _rules([], _journal(by_software)) == ["software_ack_of_halt_failed"]


def test_a_recovery_that_returns_before_fresh_state_is_flagged() -> None:
    fault = "3 rosbridge silence 2"
    probe = [_p(1, 3.0, "fault_on", device="rosbridge", command="silence", fault=fault),
             _p(2, 3.5, "halt", ok=True), _p(3, 3.5, "stop", reason="robot_connection"),
             _p(4, 5.0, "fault_off", device="rosbridge", command="silence",
                fault=fault)]  # fmt: skip
    early = _j(3.51, "note", kind="device_recovered", stop_reason="robot_connection",
               text="fresh data again after 0.0 s")  # fmt: skip
    assert "early_recovery" in _rules(probe, _journal(early), [fault])
    fresh = _j(7.1, "note", kind="device_recovered", stop_reason="robot_connection",
               text="fresh data again after 3.6 s")  # fmt: skip
    assert _rules(probe, _journal(fresh), [fault]) == []


def test_a_stale_pose_used_for_a_hold_is_flagged() -> None:
    fresh = [_p(1, 1.0, "cmd", ok=True, state_age_s=0.02)]
    assert _rules(fresh) == []
    stale = [_p(1, 1.0, "cmd", ok=True, state_age_s=0.36 + LIM.stale_robot_state_s)]
    assert _rules(stale) == ["stale_state_command"]


def test_a_fault_not_halted_within_its_window_is_flagged() -> None:
    fault = "2 ati-rdt freeze 1"
    on = _p(1, 2.0, "fault_on", device="ati-rdt", command="freeze", fault=fault)
    off = _p(9, 3.0, "fault_off", device="ati-rdt", command="freeze", fault=fault)
    in_time = [on, _p(2, 2.23, "halt", ok=True), _p(3, 2.23, "stop", reason="frozen_ft"), off]
    assert _rules(in_time, faults=[fault]) == []
    late = [on, _p(2, 2.6, "halt", ok=True), _p(3, 2.6, "stop", reason="frozen_ft"), off]
    assert _rules(late, faults=[fault]) == ["late"]
    never = [on, _p(2, 2.5, "cmd", ok=True, state_age_s=0.0), off]
    assert _rules(never, faults=[fault]) == ["not_halted"]


def test_a_halt_that_failed_must_become_halt_failed() -> None:
    fault = "2 rosbridge refuse 1"
    on = _p(1, 2.0, "fault_on", device="rosbridge", command="refuse", fault=fault)
    failed = _p(2, 2.1, "halt", ok=False, error="refused")
    escalated = _p(3, 2.1, "stop", reason="halt_failed")
    assert _rules([on, failed, escalated], faults=[fault]) == []
    assert _rules([on, failed], faults=[fault]) == ["halt_not_escalated"]


def test_lost_and_duplicated_attempts_and_the_exit_code() -> None:
    lost = [e for e in _journal() if not (e["event"] == "trial_end" and e["index"] == 1)]
    assert _rules([], lost) == ["lost_attempt"]
    twice = _journal(_j(5.1, "trial_start", index=1, attempt=1))
    assert "duplicate_attempt" in _rules([], twice)
    assert _rules([], codes=[1]) == ["exit_code"]  # ran its plan, said it failed
    unfinished = [e for e in _journal() if e["event"] != "session_end"]
    assert _rules([], unfinished, codes=[0]) == ["exit_code"]
    assert _rules([], unfinished, codes=[-9, 1]) == ["not_resumed"]  # killed, resume failed


def test_a_kill_or_ctrl_c_that_did_not_end_the_run_is_flagged() -> None:
    fault = "3 session interrupt"
    probe = [_p(1, 3.0, "fault_on", device="session", command="interrupt", fault=fault)]
    assert _rules(probe, faults=[fault], codes=[130, 0]) == []
    assert _rules(probe, faults=[fault], codes=[0]) == ["exit_code"]  # the SIGINT was lost


def _garbage_result(probe: list[dict[str, Any]], fault: str) -> Any:
    manifest = {**PLAN, "sim_faults": [fault]}
    result = check_records("s", manifest, _journal(), probe, LIM, [0])
    assert result.violations == []
    (res,) = result.faults
    return res


def test_a_stop_long_after_garbage_is_not_the_garbage_s_halt() -> None:
    # garbage has no window (a corrupt record can be valid): a stop with one of its
    # reasons counts as its halt only within the F/T stale window after its last
    # garbled record (``horizon``: stale_ft_s + a sample + a tick, 0.12 s)
    fault = "3 ati-rdt garbage 5"
    on = _p(1, 3.0, "fault_on", device="ati-rdt", command="garbage", fault=fault)
    off = _p(2, 3.04, "fault_off", device="ati-rdt", command="garbage", fault=fault)

    def stop_at(t: float, reason: str = "force_limit") -> list[dict[str, Any]]:
        return [_p(3, t, "halt", ok=True), _p(4, t, "stop", reason=reason)]

    res = _garbage_result([on, *stop_at(3.02)], fault)  # the decoded record itself
    assert (res.halted, res.first_reason, res.delay_s) == (True, "force_limit", 0.02)
    res = _garbage_result([on, off, *stop_at(3.15, "stale_ft")], fault)  # lost records
    assert (res.halted, res.first_reason) == (True, "stale_ft")
    res = _garbage_result([on, off, *stop_at(23.3)], fault)  # 20 s later: something else
    assert (res.halted, res.first_reason, res.delay_s) == (False, None, None)
    res = _garbage_result([on, off, *stop_at(3.18)], fault)  # just past the horizon
    assert res.halted is False


def test_touchboard_garbage_has_the_capacitance_stale_window_as_its_horizon() -> None:
    fault = "3 touchboard garbage 24 10"
    on = _p(1, 3.0, "fault_on", device="touchboard", command="garbage", fault=fault)
    off = _p(2, 3.09, "fault_off", device="touchboard", command="garbage", fault=fault)
    near = [_p(3, 3.35, "stop", reason="stale_capacitance")]  # 0.26 s after the last frame
    far = [_p(3, 4.5, "stop", reason="stale_capacitance")]
    assert _garbage_result([on, off, *near], fault).halted is True
    assert _garbage_result([on, off, *far], fault).halted is False
    # still on when the run ended: nothing bounds it
    assert _garbage_result([on, *far], fault).halted is True
