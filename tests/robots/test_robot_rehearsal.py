"""The robot-in-the-loop rehearsal: the real rosbridge adapter drives the emulated arm
through a whole (one-trial) session while the simulated participant and sensors are
computed from the arm's measured pose on the wall clock."""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from tests.robots.conftest import REPO, rig_for
from trialrunner.cli import main
from trialrunner.drivers.ros_msgs import parse_pose_stamped
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.recording.reader import read_messages

QUICK = REPO / "tests" / "robots" / "data" / "quick.yaml"
QUICK_MEASURES = REPO / "tests" / "robots" / "data" / "quick-measures.yaml"


def test_a_rehearsal_cut_off_mid_attempt_faults_then_resumes_with_the_robot_back(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """The whole robot-in-the-loop path: the rosbridge connection is cut in the first
    attempt (the halt cannot be delivered: halt_failed, nothing more reaches the arm);
    with nobody at a terminal the session pauses, resumably, and exits 1. ``resume``
    asks the person, who confirms the hardware stop (journaled); the robot comes back
    and the repeat runs to the end, its world following the arm's measured pose."""
    asked: list[str] = []

    def person(question: str) -> str:
        asked.append(question)
        return "hardware stop used" if question.startswith("HALT FAILED") else "y"

    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = rig_for(em, tmp_path / "rig.yaml")
        rig.write_text(rig.read_text().replace("max_speed_cm_s: 10", "max_speed_cm_s: 25"))

        def cut_mid_transit(after: int, ended: threading.Event) -> None:
            while len(em.commands()) < after and not ended.wait(0.005):
                pass
            if not ended.is_set():
                em.inject_drop(60.0)  # and it stays away

        # On an overloaded machine this process may not be scheduled: the attempt then
        # stops as host_stall before the cut (and, with nobody at a terminal, the run
        # ends there) or as the cut comes (the stall takes the stop): the halt this test
        # is about never fails. Then the link comes back and it runs again (at most
        # three times in all).
        for n in range(3):
            ended = threading.Event()
            cutter = threading.Thread(target=cut_mid_transit, args=(len(em.commands()) + 50, ended))
            cutter.start()
            code = main(["emulate", "session", "--protocol", str(QUICK), "--rig", str(rig),
                         "--out", str(tmp_path / f"out{n}")])  # fmt: skip
            ended.set()
            cutter.join()
            first = capsys.readouterr()
            if "HALT FAILED" in first.err:
                break
            em.inject_drop(0.0)
        assert code == 1, first.err  # the plan did not run
        assert "REHEARSAL (robot in the loop)" in first.err
        assert "HALT FAILED" in first.err and "no terminal to answer on" in first.err
        assert "rehearsal NOT complete: the session ended early" in first.err
        folder = Path(first.out.strip())
        sent = len(em.commands())
        time.sleep(0.3)
        assert len(em.commands()) == sent  # nothing more reached the server
        (end,) = ends(folder)
        assert (end["outcome"], end["stop_reason"]) == ("fault", "halt_failed")
        assert not [e for e in read_journal(folder) if e.get("kind") == "stop_acknowledged"]
        em.inject_drop(0.0)  # the robot is back
        monkeypatch.setattr("trialrunner.cli.cmd_resume.terminal_prompt", person)
        code = main(["resume", str(folder), "--foxglove", "127.0.0.1:0"])
        second = capsys.readouterr()
        assert code == 0, second.err
        assert "live view: ws://127.0.0.1:" in second.err  # the live view came back too
        received = len(em.commands()) - sent
    assert asked and asked[0].startswith("HALT FAILED")  # the person, before anything moved
    journal = read_journal(folder)
    done = [(e["attempt"], e["stop_reason"]) for e in ends(folder)]
    # on a starved machine the safety watchdog may stop a repeat (host_stall), and the
    # person acknowledges it: the path is cut, faulted, resumed, completed
    assert done[0] == (1, "halt_failed") and done[-1][1] == "completed"
    confirmed = [e for e in journal if e.get("kind") == "hardware_stop_confirmed"]
    assert confirmed and confirmed[0]["by"] == "person at the terminal"
    acks = [e for e in journal if e.get("kind") == "stop_acknowledged"]
    assert acks and all(e["by"] == "person at the terminal" for e in acks)
    assert journal[-1]["event"] == "session_end"
    manifest = json.loads((folder / "session.json").read_text())
    assert manifest["dry_run"] is True and manifest["rehearsal"].startswith("robot-in-the-loop")
    assert manifest["participant"]["id"] == "SIM01"
    msgs = list(read_messages(folder / ends(folder)[-1]["file"]))
    commands = [m for t, _, m in msgs if t == "/command"]
    assert received >= len(commands) > 100  # every setpoint went over rosbridge
    # The world follows the arm's *measured* pose: the simulated plate is where the
    # measured pose says, which lags the commands (the arm's own dynamics).
    poses = [(ns, m["pose"]["position"]["z"]) for t, ns, m in msgs if t == "/ee_pose"]
    # recorded in the rig's frame (robot.params.frame_id), not "base" (issue 22 item 9)
    assert {m["frame_id"] for t, _, m in msgs if t == "/ee_pose"} == {"base_link"}
    truth = [(ns, m["plate_z_m"]) for t, ns, m in msgs if t == "/sim/truth"]
    assert len(truth) > 20

    def measured_at(ns: int) -> float:
        return min(poses, key=lambda p: abs(p[0] - ns))[1]

    assert max(abs(z - measured_at(ns)) for ns, z in truth) < 0.003
    lag = max(abs(c["z"] - measured_at(ns)) for t, ns, c in msgs if t == "/command")
    assert lag > 0.003  # commanded and measured differ: the world did not use the commands
    assert len([m for t, _, m in msgs if t == "/ft"]) > 300  # the simulated F/T ran


def test_a_robot_rehearsal_asks_the_protocols_measures_too(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A format /2 protocol's after-trial rating is asked of the simulated participant
    in a robot-in-the-loop rehearsal as in a dry run: journaled and recorded."""
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = rig_for(em, tmp_path / "rig.yaml")
        rig.write_text(rig.read_text().replace("max_speed_cm_s: 10", "max_speed_cm_s: 25"))
        code = main(["emulate", "session", "--protocol", str(QUICK_MEASURES), "--rig",
                     str(rig), "--out", str(tmp_path / "out")])  # fmt: skip
        err = capsys.readouterr().err
    assert code == 0, err
    (folder,) = {p.parent for p in (tmp_path / "out").rglob("session.json")}
    measures = [e for e in read_journal(folder) if e["event"] == "measure"]
    assert [(m["measure"], m["index"]) for m in measures] == [("comfort", 1)], measures
    assert 1 <= measures[0]["number"] <= 5 and measures[0]["answered_by"] == "simulator"
    recorded = [m for f in folder.glob("*.mcap") for t, _, m in read_messages(f)
                if t == "/measures"]  # fmt: skip
    assert [m["number"] for m in recorded] == [measures[0]["number"]]


def read_journal(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]


def ends(folder: Path) -> list[dict[str, Any]]:
    return [e for e in read_journal(folder) if e["event"] == "trial_end"]


def test_a_rig_with_the_sim_robot_is_not_robot_in_the_loop(tmp_path: Path) -> None:
    from trialrunner.inputs.loader import load_rig
    from trialrunner.inputs.rig_kinds import is_robot_in_the_loop

    assert not is_robot_in_the_loop(load_rig(REPO / "rigs" / "sim.yaml").rig)
    assert is_robot_in_the_loop(load_rig(REPO / "rigs" / "robot-in-the-loop.yaml").rig)
    assert not is_robot_in_the_loop(load_rig(REPO / "rigs" / "pr2-rosbridge.yaml").rig)


def test_the_console_opens_the_real_robot_for_a_rehearsal_marked_rehearsal(tmp_path: Path) -> None:
    """The console assembles the same runtime (the full session run is tested above):
    the real robot over rosbridge, the simulated sensors reading its measured pose
    pass the rig check, and declining the plan moves nothing and writes nothing."""
    from tests.console.term import Term

    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = rig_for(em, tmp_path / "rig.yaml")
        rig.write_text(rig.read_text().replace("max_speed_cm_s: 10", "max_speed_cm_s: 25"))
        out = tmp_path / "out"
        t = Term(["run", str(QUICK), "--participant", "SIM01", "--rig", str(rig),
                  "--out", str(out)], cwd=tmp_path)  # fmt: skip
        t.expect(r"REHEARSAL: robot in the loop")
        t.expect(r"F/T tare\s+.\s+PASS")
        t.expect(r"Start the session\?")
        t.send("n")
        t.expect(r"Nothing was written")
        assert t.wait_exit(20) == 0
        assert em.client_count == 0  # the console closed its connection
        moved = {round(parse_pose_stamped(c.msg).pose.z, 4) for c in em.commands()}
    assert len(moved) <= 1  # at most the hold at the measured pose on closing
    assert not out.exists()


def test_the_console_refuses_a_registered_participant_on_a_robot_in_the_loop_rig(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    smoke, rig = REPO / "protocols" / "smoke.yaml", REPO / "rigs" / "robot-in-the-loop.yaml"
    code = main(["run", str(smoke), "--participant", "P001", "--rig", str(rig),
                 "--out", str(tmp_path / "o")])  # fmt: skip
    assert code == 2
    assert "REHEARSAL rig" in capsys.readouterr().err and not (tmp_path / "o").exists()
