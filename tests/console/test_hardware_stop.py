"""The console with a real arm in the loop: after ``halt_failed`` nothing moves until the
operator types that the hardware emergency stop was used (issue 22 item 2).

The console runs in a real pseudo-terminal; its robot is the real rosbridge adapter
(roslibpy) over a WebSocket on 127.0.0.1 to the rosbridge emulator in this process,
whose halt service hangs (``hang``), so the first halt fails and escalates."""

from __future__ import annotations

import time
from pathlib import Path

from tests.robots.conftest import REPO, rig_for  # skips without roslibpy (the 'ros' extra)
from trialrunner.emulators.rosbridge import Received, RosbridgeEmulator, RosbridgeSetup

from .term import Term, journal

QUICK = REPO / "tests" / "robots" / "data" / "quick.yaml"
CONFIRMATION = "hardware stop used"


def holds_only(received: list[Received]) -> bool:
    """Every command is a halt's hold: the message just before a halt-service call
    (a halt publishes its hold, then calls the service)."""
    kinds = [r.kind for r in received]
    return all(k == "halt_service" or (i + 1 < len(kinds) and kinds[i + 1] == "halt_service")
               for i, k in enumerate(kinds))  # fmt: skip


def _halt_that_hangs(em: RosbridgeEmulator, tmp_path: Path, out: Path) -> Term:
    """A console session on ``em`` whose controller's halt service never answers,
    halted by the operator during the first attempt's motion: the halt hangs and
    escalates."""
    rig = rig_for(em, tmp_path / "rig.yaml")
    rig.write_text(rig.read_text().replace("max_speed_cm_s: 10", "max_speed_cm_s: 25"))
    em.inject_hang_halt(600.0)
    t = Term(["run", str(QUICK), "--participant", "SIM01", "--rig", str(rig),
              "--out", str(out)], cwd=tmp_path, timeout=30, size=(40, 100))  # fmt: skip
    try:
        t.expect(r"Start the session\?")
        t.send("y")
        t.expect(r"Ready\?")
        t.send("g")
        t.expect(r"moving to the start|descending|RUNNING")
        t.send(" ")
    except BaseException:
        t.child.terminate(force=True)
        raise
    return t


def _end_early(t: Term) -> None:
    t.send("q")
    t.expect(r"End the session\?")
    t.send("y")
    t.expect(r"Why end early")
    t.send("test over\r")
    t.wait_exit()


def test_halt_failed_at_the_console_takes_the_typed_hardware_stop_confirmation(
    tmp_path: Path,
) -> None:
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        out = tmp_path / "out"
        t = _halt_that_hangs(em, tmp_path, out)
        try:
            t.expect(r"HALT FAILED")
            t.expect(rf"Type '{CONFIRMATION}' to go on")
            # no acknowledge key: the typed confirmation, and nothing moves meanwhile
            assert "[a] acknowledge" not in t.text[t.pos :]
            at_prompt = len(em.received)
            time.sleep(1.0)
            assert len(em.received) == at_prompt  # not even a hold while it waits
            confirmed_at = time.monotonic()
            em.inject_hang_halt(0.0)  # the arm is checked and re-enabled
            t.send(CONFIRMATION + "\r")
            t.expect(r"Ready\?")  # reconnected, fresh state: the next attempt may start
            _end_early(t)
        finally:
            t.child.terminate(force=True)
        received = list(em.received)
    first_halt = next(i for i, r in enumerate(received) if r.kind == "halt_service")
    stopped = [r for r in received[first_halt - 1 :] if r.t < confirmed_at]
    # from the stop to the confirmation: only the halts' holds (the first halt and its
    # retries), none once the confirmation was asked for
    assert holds_only(stopped), [r.kind for r in stopped]
    (session,) = (out / "quick" / "SIM01").glob("session-*")
    entries = journal(session)
    kinds = [(e["event"], e.get("kind")) for e in entries]
    (end,) = [e for e in entries if e["event"] == "trial_end"]
    assert end["stop_reason"] == "halt_failed"
    (confirmed,) = [e for e in entries if e.get("kind") == "hardware_stop_confirmed"]
    assert confirmed["by"] == "operator" and CONFIRMATION in confirmed["text"]
    (ack,) = [e for e in entries if e.get("kind") == "stop_acknowledged"]
    assert ack["stop_reason"] == "halt_failed" and ack["by"] == "operator"
    # the order of the stop lifecycle: confirmed, acknowledged, then the robot recovered
    order = [kinds.index(k) for k in [("trial_end", None), ("note", "hardware_stop_confirmed"),
                                      ("note", "stop_acknowledged"),
                                      ("note", "device_recovered")]]  # fmt: skip
    assert order == sorted(order)


def test_a_console_session_that_ended_on_an_unconfirmed_halt_failed_asks_again_on_resume(
    tmp_path: Path,
) -> None:
    """Anything but the confirmation ends the session, resumably, with the stop not
    cleared; ``resume`` puts it to the operator again before anything moves."""
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        out = tmp_path / "out"
        t = _halt_that_hangs(em, tmp_path, out)
        try:
            t.expect(rf"Type '{CONFIRMATION}' to go on")
            at_prompt = len(em.received)
            t.send("y\r")  # the answer to a yes/no question, not the confirmation
            t.expect(r"Continue it with:  trialrunner resume")
            t.wait_exit()
        finally:
            t.child.terminate(force=True)
        # after the prompt, only the holds of the closing halts (the robot is closed)
        assert holds_only(list(em.received)[at_prompt:])
        (session,) = (out / "quick" / "SIM01").glob("session-*")
        kinds = {e.get("kind") for e in journal(session)}
        assert not kinds & {"hardware_stop_confirmed", "stop_acknowledged"}
        em.inject_hang_halt(0.0)
        before = len(em.received)
        t = Term(["resume", str(session)], cwd=tmp_path, timeout=30, size=(40, 100))
        try:
            t.expect(r"Start the session\?")
            t.send("y")
            t.expect(r"trial 1 attempt 1 ended in halt_failed earlier")
            t.expect(rf"Type '{CONFIRMATION}' to go on")
            assert len(em.received) == before  # asked before anything is sent
            t.send(CONFIRMATION + "\r")
            t.expect(r"Ready\?")
            _end_early(t)
        finally:
            t.child.terminate(force=True)
    events = [(e["event"], e.get("kind"), e.get("by")) for e in journal(session)]
    resumed = events.index(("resume", None, None))
    assert events[resumed + 1 : resumed + 3] == [
        ("note", "hardware_stop_confirmed", "operator"),
        ("note", "stop_acknowledged", "operator"),
    ]
