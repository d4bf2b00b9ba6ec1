"""``trialrunner robot check`` and ``robot jog`` against the rosbridge emulator."""

from __future__ import annotations

import io
import itertools
import json
import random
import time
from pathlib import Path

import pytest

from tests.robots.conftest import BUSY_HOST_STATE_TIMEOUT_S, rig_for
from trialrunner.cli import main
from trialrunner.drivers.ros_msgs import parse_pose_stamped
from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
from trialrunner.modes import bringup
from trialrunner.types import Pose


@pytest.fixture(autouse=True)
def short_waits(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(bringup, "CHECK_S", 0.3)
    monkeypatch.setattr(bringup, "ARRIVE_TIMEOUT_S", 1.0)


# For the jog tests about where the arm goes, not about stale state: the emulator's
# state thread shares this process (and its GIL) with the client, so on a loaded
# machine it can publish 0.25 s late, which a separate robot would not (the stale-state
# stop itself is tested with the rig's own limit below and in test_robot_faults.py).
BUSY_HOST = {"state_timeout_s": BUSY_HOST_STATE_TIMEOUT_S}


def test_check_reports_pose_and_rate_and_moves_nothing(
    emulator: RosbridgeEmulator, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    n, m = len(emulator.commands()), len(emulator.received)
    code = main(["robot", "check", "--rig", str(rig_for(emulator, tmp_path / "r.yaml")), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0, out
    assert out["connected"] is True and out["frame_id"] == "base_link" and out["ok"] is True
    home = emulator.arm.pose()
    assert [out["pose"][k] for k in "xyz"] == pytest.approx(home.position, abs=1e-3)
    assert [out["pose"][k] for k in ("qx", "qy", "qz", "qw")] == pytest.approx([0, 0, 0, 1])
    assert out["state_rate_hz"] == pytest.approx(100, rel=0.5)
    # moved nothing and sent nothing: no closing hold, no halt-service call (issue 22)
    assert emulator.commands()[n:] == []
    assert not [r for r in emulator.received[m:] if r.kind == "halt_service"]


def test_check_says_when_rosapi_cannot_tell_the_command_topics_type(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with RosbridgeEmulator(RosbridgeSetup(rosapi=False)) as em:
        code = main(["robot", "check", "--rig", str(rig_for(em, tmp_path / "r.yaml")), "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and any("rosapi did not answer" in p for p in out["problems"]), out


def test_check_says_the_state_arrives_in_another_frame_than_the_rigs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Issue 22 item 9: state in frame odom, the rig says base_link: said so, not "no
    state message within 5 s"; and nothing was sent."""
    with RosbridgeEmulator(RosbridgeSetup(frame_id="odom")) as em:
        rig = rig_for(em, tmp_path / "r.yaml", connect_timeout_s=1)
        code = main(["robot", "check", "--rig", str(rig), "--json"])
        sent = em.commands()
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and sent == []
    (problem,) = out["problems"]
    assert "/arm/tool_pose is in frame 'odom', the rig says 'base_link'" in problem, problem
    assert "no /arm/tool_pose message" not in problem


def test_check_fails_on_a_tool_turned_away_from_the_rigs_orientation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    turned = Pose((0.55, -0.5, 1.1), (0.0, 0.0, 0.3826834, 0.9238795))  # 45° about z
    with RosbridgeEmulator(RosbridgeSetup(home=turned)) as em:
        code = main(["robot", "check", "--rig", str(rig_for(em, tmp_path / "r.yaml"))])
    out = capsys.readouterr().out
    assert code == 1
    assert "45.0° from the rig's workcell.tool_orientation_xyzw" in out and "NOT ok" in out


def test_check_fails_on_a_command_type_the_robot_does_not_have(
    emulator: RosbridgeEmulator, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = rig_for(emulator, tmp_path / "r.yaml")
    twist = rig.read_text().replace("geometry_msgs/PoseStamped", "geometry_msgs/TwistStamped")
    rig.write_text(twist)
    assert main(["robot", "check", "--rig", str(rig), "--json"]) == 1
    problems = json.loads(capsys.readouterr().out)["problems"]
    assert problems == [
        "/arm/command_pose is geometry_msgs/PoseStamped on the robot, the rig says "
        "geometry_msgs/TwistStamped: fix robot.params.command_type"
    ]


def test_check_without_a_server_exits_1_saying_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = rig_for(RosbridgeEmulator(port=9), tmp_path / "r.yaml", connect_timeout_s=0.5)
    assert main(["robot", "check", "--rig", str(rig), "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["connected"] is False and "cannot reach rosbridge" in out["problems"][0]


def test_jog_moves_the_arm_by_dz_through_the_gate(
    emulator: RosbridgeEmulator, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rig = str(rig_for(emulator, tmp_path / "r.yaml", **BUSY_HOST))
    z0 = emulator.arm.pose().z
    t0 = time.monotonic()
    assert main(["robot", "jog", "--rig", rig, "--dz-cm", "-2", "--yes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is True and out["end_z"] == pytest.approx(z0 - 0.02, abs=0.003)
    zs = sorted({parse_pose_stamped(c.msg).pose.z for c in emulator.commands() if c.t > t0})
    assert zs[0] == pytest.approx(z0 - 0.02) and zs[-1] == pytest.approx(z0, abs=1e-3)
    assert len(zs) > 50 and max(b - a for a, b in itertools.pairwise(zs)) < 0.001  # a ramp


def test_jog_ends_on_its_target_and_its_closing_hold_does_not_pull_it_back(
    emulator: RosbridgeEmulator, tmp_path: Path, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """Issue 22 item 9: the jog held the arm as soon as it was within 3 mm, while it
    still lagged behind its last setpoint, so the hold (the measured pose) stopped it
    short (1.3-2.9 mm of a 2 cm jog). Now it waits for the arm to settle within the
    adapter's position resolution (0.1 mm) first: the arm ends there and stays."""
    monkeypatch.setattr(bringup, "ARRIVE_TIMEOUT_S", 3.0)  # the real settling time
    rig = str(rig_for(emulator, tmp_path / "r.yaml", **BUSY_HOST))
    z0 = emulator.arm.pose().z
    target, resolution = z0 - 0.02, 1e-4
    t0 = time.monotonic()
    assert main(["robot", "jog", "--rig", rig, "--dz-cm", "-2", "--yes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    time.sleep(0.3)  # held: the arm stays where the jog left it
    assert emulator.arm.pose().z == pytest.approx(target, abs=resolution)
    assert out["ok"] is True and out["end_z"] == pytest.approx(target, abs=resolution)
    assert out["tolerance_m"] == resolution
    sent = [parse_pose_stamped(c.msg).pose.z for c in emulator.commands() if c.t > t0]
    assert sent[-1] == pytest.approx(target, abs=resolution)  # the closing hold
    # downward all the way: no setpoint (the hold included) back up by more than that
    assert all(b <= a + resolution for a, b in itertools.pairwise(sent))


def test_jog_asks_first_and_moves_nothing_unconfirmed(
    emulator: RosbridgeEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    rig = str(rig_for(emulator, tmp_path / "r.yaml"))
    n = len(emulator.commands())
    monkeypatch.setattr("sys.stdin", io.StringIO("y\n"))  # not a terminal
    assert main(["robot", "jog", "--rig", rig, "--dz-cm", "1"]) == 1
    assert "confirm at a terminal, or pass --yes" in capsys.readouterr().err

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr("sys.stdin", Tty("n\n"))
    assert main(["robot", "jog", "--rig", rig, "--dz-cm", "1"]) == 1
    err = capsys.readouterr().err
    assert "[y/N]" in err and "nothing moved" in err
    assert emulator.commands()[n:] == []  # declined: nothing sent, not even a hold


def test_jog_refuses_a_target_outside_the_box_before_asking(
    emulator: RosbridgeEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    """Issue 22: the target is checked against the rig's box before the person is asked
    to confirm it, not refused by the gate mid-move."""
    rig = rig_for(emulator, tmp_path / "r.yaml")
    z_cm = emulator.arm.pose().z * 100
    box = f"  workspace_box: {{z_max_cm: {z_cm + 2:.1f}}}\n"
    text = rig.read_text().replace("  max_speed_cm_s: 10\n", "  max_speed_cm_s: 10\n" + box)
    rig.write_text(text)
    n = len(emulator.commands())

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.setattr("sys.stdin", Tty("y\n"))
    assert main(["robot", "jog", "--rig", str(rig), "--dz-cm", "5"]) == 1
    err = capsys.readouterr().err
    assert "outside the rig's workspace box" in err and "[y/N]" not in err
    assert emulator.commands()[n:] == []  # nothing sent at all


def test_jog_that_the_arm_does_not_follow_halts_with_following_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = rig_for(em, tmp_path / "r.yaml")
        tight = "  max_speed_cm_s: 10\n  max_following_error_cm: 1\n  following_error_s: 0.2\n"
        rig.write_text(rig.read_text().replace("  max_speed_cm_s: 10\n", tight))
        em.inject_ignore(10.0)  # a controller that stopped following (protective stop)
        assert main(["robot", "jog", "--rig", str(rig), "--dz-cm", "-3", "--yes", "--json"]) == 1
    stop = json.loads(capsys.readouterr().out)["stop"]
    assert stop.startswith("following_error: following error ")


@pytest.mark.parametrize("dz", ["0", "5.5", "-10", "nan"])
def test_jog_refuses_a_move_that_is_not_small(
    dz: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["robot", "jog", "--rig", "rigs/robot-in-the-loop.yaml", "--dz-cm", dz]) == 2
    assert "at most 5 cm" in capsys.readouterr().err


def test_jog_stops_on_the_force_limit_when_the_ft_sensor_is_real(
    emulator: RosbridgeEmulator, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    import threading

    from trialrunner.emulators.ati_rdt import AtiRdtEmulator

    rng = random.Random(1)

    def wrench(t: float) -> tuple[float, float, float, float, float, float]:
        g = rng.gauss  # a live sensor's noise (a noiseless one is frozen, and halts)
        return (0.3 + g(0, 0.05), -0.1 + g(0, 0.05), 2.0 + g(0, 0.05), g(0, 0.002),
                g(0, 0.002), g(0, 0.002))  # fmt: skip

    with AtiRdtEmulator(wrench, rate_hz=500.0) as box:
        rig = rig_for(emulator, tmp_path / "r.yaml")
        text = rig.read_text().replace(
            "force_torque:\n  driver: sim\n  params: {rate_hz: 100}",
            f"force_torque:\n  driver: ati-rdt\n  params: {{host: 127.0.0.1, port: {box.port},"
            " rate_hz: 500}",
        )
        rig.write_text(text)
        n = len(emulator.commands())

        def push_mid_move() -> None:  # a 20 N push once the jog is under way
            deadline = time.monotonic() + 10
            while len(emulator.commands()) < n + 15 and time.monotonic() < deadline:
                time.sleep(0.002)
            box.spike((0.0, 0.0, 20.0, 0.0, 0.0, 0.0), records=5)

        pusher = threading.Thread(target=push_mid_move)
        pusher.start()
        code = main(["robot", "jog", "--rig", str(rig), "--dz-cm", "-2", "--yes", "--json"])
        pusher.join()
    out = json.loads(capsys.readouterr().out)
    assert code == 1 and out["ok"] is False
    assert out["stop"].startswith("force_limit: |F| = ")  # tared: the 2 N offset is not force
    assert out["end_z"] > out["target_z"] + 0.005  # stopped well short of the target


def test_jog_halts_with_robot_connection_when_the_state_stops(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = str(rig_for(em, tmp_path / "r.yaml"))
        n = len(em.commands())

        def freeze_mid_move() -> None:
            deadline = time.monotonic() + 10
            while len(em.commands()) < n + 10 and time.monotonic() < deadline:
                time.sleep(0.002)
            em.inject_silence(3.0)

        import threading

        silencer = threading.Thread(target=freeze_mid_move)
        silencer.start()
        code = main(["robot", "jog", "--rig", rig, "--dz-cm", "-2", "--yes", "--json"])
        silencer.join()
    out = json.loads(capsys.readouterr().out)
    assert code == 1, out
    assert out["stop"].startswith("robot_connection: ") and "RobotStateStale" in out["stop"]


def test_check_fails_on_a_tool_outside_the_workspace_box_and_below_the_floor(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with RosbridgeEmulator(RosbridgeSetup(home=Pose((0.55, -0.5, -0.1)))) as em:
        assert main(["robot", "check", "--rig", str(rig_for(em, tmp_path / "r.yaml")),
                     "--json"]) == 1  # fmt: skip
    problems = json.loads(capsys.readouterr().out)["problems"]
    assert any("below the rig's floor" in p for p in problems)
    assert any("outside the rig's workspace box (z=-0.100 m not in" in p for p in problems)


def test_every_jog_setpoint_carries_the_rigs_tool_orientation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    down = (1.0, 0.0, 0.0, 0.0)  # the tool pointing down: 180° about x
    with RosbridgeEmulator(RosbridgeSetup(home=Pose((0.55, -0.5, 1.0), down))) as em:
        rig = rig_for(em, tmp_path / "r.yaml", **BUSY_HOST)
        rig.write_text(rig.read_text().replace("[0, 0, 0, 1]", "[1, 0, 0, 0]"))
        assert main(["robot", "jog", "--rig", str(rig), "--dz-cm", "1", "--yes", "--json"]) == 0
        sent = [parse_pose_stamped(c.msg).pose.orientation for c in em.commands()]
    capsys.readouterr()
    assert len(sent) > 20 and all(q == pytest.approx(down) for q in sent)


def test_emulate_rosbridge_serves_a_client_and_takes_fault_commands(tmp_path: Path) -> None:
    import signal
    import subprocess
    import sys

    from tests.robots.conftest import REPO
    from trialrunner.drivers.rosbridge import RosbridgeRobot

    rig = REPO / "rigs" / "robot-in-the-loop.yaml"
    cmd = [sys.executable, "-m", "trialrunner", "emulate", "rosbridge", "--rig", str(rig),
           "--port", "0", "--seconds", "30"]  # fmt: skip
    with subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          stdin=subprocess.PIPE, text=True) as proc:  # fmt: skip
        assert proc.stdout is not None and proc.stdin is not None
        line = proc.stdout.readline()
        assert line.startswith("rosbridge on ws://127.0.0.1:") and "/arm/command_pose" in line
        url = line.split()[2].rstrip(":")
        robot = RosbridgeRobot("robot", {
            "url": url, "command_topic": "/arm/command_pose",
            "command_type": "geometry_msgs/PoseStamped", "state_topic": "/arm/tool_pose",
            "frame_id": "base_link", "connect_timeout_s": 20,
        })  # fmt: skip
        with robot:
            assert robot.pose().z == pytest.approx(1.0, abs=1e-3)  # the rig's home
            proc.stdin.write("drop 5\n")  # typed at the emulator's prompt
            proc.stdin.flush()
            deadline = time.monotonic() + 10
            while robot.connected and time.monotonic() < deadline:
                time.sleep(0.02)
            assert not robot.connected
        proc.send_signal(signal.SIGINT)  # Ctrl-C: the emulator stops cleanly
        _, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "fault: drop 5" in err
