"""A device fault in a rehearsal (``emulate session``: real drivers, emulators on
127.0.0.1, wall clock) waits for the device to recover instead of burning the
remaining attempts, and is recorded in the journal and the session-level recording."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

import pytest
import yaml

from trialrunner.cli import main
from trialrunner.modes.emulated_rehearsal import RehearsalJob, run_rehearsal
from trialrunner.recording.reader import read_messages

REPO = Path(__file__).resolve().parents[2]

# Two short calibration sweeps (a few seconds each), so the test is about the fault.
PROTOCOL = """\
format: trialrunner.protocol/1
study: {id: recovery, title: Device recovery check, version: 1.0.0,
        approval: "not for participants", consent_form_version: "1"}
safety: {stale_ft_s: 0.5, stale_capacitance_s: 0.5}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
outcome_question:
  prompt: Did it work?
  answers: [{key: s, outcome: success, label: "yes", success: true},
            {key: c, outcome: caught, label: "no"}, {key: m, outcome: missed, label: "missed"}]
repeat: {when: [aborted, fault, interrupted], max_attempts: 3}
blocks:
  - id: calibration
    kind: calibration
    locations_cm: [20, 30]
    start_height_cm: 4
    rise_cm: 3
    speed_cm_s: 5
    contact_delta_c_counts: 150
"""


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def _rehearse_a_disconnect(base: Path) -> tuple[Path, list[dict[str, Any]]]:
    """Two attempts of a rehearsal whose F/T box goes silent for 3 s at 1.0 s."""
    base.mkdir()
    protocol = base / "protocol.yaml"
    protocol.write_text(PROTOCOL)
    data = yaml.safe_load((REPO / "rigs/emulated.yaml").read_text())
    data["capacitive"]["params"]["port"] = str(base / "touchboard")
    data["force_torque"]["params"]["port"] = _free_udp_port()
    data["force_torque"]["params"]["silence_error_s"] = 0.4
    rig = base / "rig.yaml"
    rig.write_text(yaml.safe_dump(data))
    job = RehearsalJob(protocol, rig, base / "out", attempts=2,
                       faults=((1.0, "ati-rdt", "disconnect 3"),))  # fmt: skip
    folder = run_rehearsal(job)
    return folder, [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]


def test_a_3_s_rdt_disconnect_waits_for_the_box_and_the_rehearsal_stays_resumable(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # If this process is not scheduled when the box falls silent (an overloaded host:
    # it happened once in a local CI run), the first attempt stops as host_stall,
    # rightly, and the device's own fault this test is about never comes: rehearse
    # again, at most three times in all.
    for n in range(3):
        folder, entries = _rehearse_a_disconnect(tmp_path / f"run{n}")
        first_end = next(e for e in entries if e["event"] == "trial_end")
        if first_end["stop_reason"] != "host_stall":
            break
    # On an overloaded machine this process may not be scheduled: such an attempt stops
    # as host_stall (labelled, repeated, not counted) and is no part of what is checked.
    ends = [(e["index"], e["attempt"], e["outcome"], e["stop_reason"]) for e in entries
            if e["event"] == "trial_end" and e["stop_reason"] != "host_stall"]  # fmt: skip
    first = ends[0]
    assert (first[0], first[1], first[2]) == (1, 1, "fault")
    assert first[3] in ("ft_fault", "stale_ft")  # the box's silence, named by its driver
    # the fault did not burn the rest: the repeat ran normally once the box was back
    assert [e[2] for e in ends[1:]] == ["completed"]
    (recovered,) = [e for e in entries if e.get("kind") == "device_recovered"
                    and e["stop_reason"] != "host_stall"]  # fmt: skip
    assert recovered["waited_s"] >= 2.0  # the box was back after ~3 s, then 2 s of fresh data
    # what the monitor saw between the attempts is in the session-level recording
    (between,) = folder.glob("session-run*.mcap")
    topics = {t for t, _, _ in read_messages(between)}
    assert "/ft" in topics and "/capacitance" in topics
    assert not any(e["event"] == "session_end" for e in entries)  # stopped after 2 attempts
    # a rehearsal is resumable: fresh emulators, the journal's state, trial 2 runs
    capsys.readouterr()
    assert main(["resume", str(folder), "--json", "--foxglove", "127.0.0.1:0"]) == 0
    assert "live view: ws://127.0.0.1:" in capsys.readouterr().err  # and its live view
    entries = [json.loads(x) for x in (folder / "journal.jsonl").read_text().splitlines()]
    ends = [(e["index"], e["outcome"], e["stop_reason"])
            for e in entries if e["event"] == "trial_end"]  # fmt: skip
    second = [e for e in ends if e[0] == 2]
    # on an overloaded machine an attempt may stop (host_stall, or a starved thread's
    # control_overrun), recorded and repeated: the session is not lost for it
    assert second[-1] == (2, "completed", "completed") and entries[-1]["event"] == "session_end"
    assert all(e[1] == "fault" for e in second[:-1])
    assert len(list(folder.glob("session-run*.mcap"))) == 2  # one per run
