"""A robot-in-the-loop rehearsal under the robot's own faults (issue 22), on the path a
real robot uses: the real rosbridge adapter (roslibpy, its reactor thread) against the
rosbridge emulator over a WebSocket on 127.0.0.1, the monitor's halter and watchdog
threads, the wall clock; the person at the terminal is the prompt the CLI passes in."""

from __future__ import annotations

import itertools
import math
import threading
import time
from pathlib import Path
from typing import Any

import pytest

from tests.robots.conftest import params_for, rig_for
from tests.robots.test_robot_rehearsal import QUICK, ends, read_journal
from trialrunner.cli import main
from trialrunner.clock import WallClock
from trialrunner.drivers.ros_msgs import parse_pose_stamped
from trialrunner.drivers.rosbridge import RosbridgeRobot
from trialrunner.emulators.rosbridge import Received, RosbridgeEmulator, RosbridgeSetup
from trialrunner.inputs.protocol.model import SafetySpec
from trialrunner.recording.reader import read_messages
from trialrunner.safety import SafetyMonitor, SafetyWatchdog
from trialrunner.safety.limits import SafetyLimits
from trialrunner.types import StopReason


class Person:
    """The person at the terminal: answers each question with ``answer(question)``."""

    def __init__(self, halt_failed: str = "hardware stop used", other: str = "y") -> None:
        self.asked: list[str] = []
        self.halt_failed, self.other = halt_failed, other

    def __call__(self, question: str) -> str:
        self.asked.append(question)
        return self.halt_failed if question.startswith("HALT FAILED") else self.other


def fast_rig(em: RosbridgeEmulator, tmp_path: Path) -> Path:
    rig = rig_for(em, tmp_path / "rig.yaml")
    rig.write_text(rig.read_text().replace("max_speed_cm_s: 10", "max_speed_cm_s: 25"))
    return rig


def emulate(rig: Path, out: Path, *extra: str) -> int:
    return main(["emulate", "session", "--protocol", str(QUICK), "--rig", str(rig),
                 "--out", str(out), *extra])  # fmt: skip


def after_commands(em: RosbridgeEmulator, n: int, then: Any) -> threading.Thread:
    """Run ``then()`` once ``n`` setpoints reached the server (mid-transit)."""

    def wait() -> None:
        deadline = time.monotonic() + 30
        while len(em.commands()) < n and time.monotonic() < deadline:
            time.sleep(0.005)
        then()

    thread = threading.Thread(target=wait)
    thread.start()
    return thread


def holds_only(received: list[Received]) -> bool:
    """Every command in ``received`` is a halt's hold: the message just before one of
    the halt's service calls (a halt publishes its hold, then calls the service)."""
    kinds = [r.kind for r in received]
    return all(k == "halt_service" or (i + 1 < len(kinds) and kinds[i + 1] == "halt_service")
               for i, k in enumerate(kinds))  # fmt: skip


def only_holds_after_the_first_halt(received: list[Received]) -> bool:
    kinds = [r.kind for r in received]
    return "halt_service" in kinds and holds_only(received[kinds.index("halt_service") + 1 :])


def test_a_halt_service_that_never_answers_moves_nothing_until_the_person_confirms(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Item 2: the halt service never answers, so the first halt fails (halt_failed).
    No software acknowledges it: with nobody at a terminal the session pauses and
    exits 1; a person who does not confirm the hardware stop moves nothing either;
    only the typed confirmation (journaled) lets the arm move again."""
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        em.inject_hang_halt(600.0)
        rig = fast_rig(em, tmp_path)
        assert emulate(rig, tmp_path / "out") == 1
        err = capsys.readouterr()
        assert "HALT FAILED" in err.err and "no terminal to answer on" in err.err
        folder = Path(err.out.strip())
        (end,) = ends(folder)
        assert end["stop_reason"] == "halt_failed"
        assert only_holds_after_the_first_halt(list(em.received))  # no motion after it
        # a person who answers anything but the confirmation: still nothing moves
        before = len(em.received)
        monkeypatch.setattr("trialrunner.cli.cmd_resume.terminal_prompt", Person("y"))
        assert main(["resume", str(folder)]) == 1
        assert "NOT complete" in capsys.readouterr().err
        assert holds_only(em.received[before:])  # at most the holds of the closing halts
        journal = read_journal(folder)
        assert [e["kind"] for e in journal if e.get("kind") == "resume_declined"]
        assert not [e for e in journal if e.get("kind") == "hardware_stop_confirmed"]
        # the confirmation lets it go on (the halt service answers again)
        em.inject_hang_halt(0.0)
        person = Person()
        monkeypatch.setattr("trialrunner.cli.cmd_resume.terminal_prompt", person)
        assert main(["resume", str(folder)]) == 0, capsys.readouterr().err
    assert person.asked[0].startswith("HALT FAILED")
    journal = read_journal(folder)
    (confirmed,) = [e for e in journal if e.get("kind") == "hardware_stop_confirmed"]
    assert confirmed["by"] == "person at the terminal"
    assert ends(folder)[-1]["stop_reason"] == "completed"


def test_a_dropped_link_recovers_in_one_order_halt_ack_reconnect_fresh_state_retreat(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Items 3 and 4: the link drops mid-transit for 1 s. The lost link's halt fails
    (recorded: halt_failed, once); the person confirms; only then does the robot
    reconnect, and only after fresh state for the recovery window does the next
    attempt (which first retreats) start; the new link's halts all succeed."""
    person = Person()
    monkeypatch.setattr("trialrunner.cli.cmd_emulate.terminal_prompt", person)
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = fast_rig(em, tmp_path)
        cutter = after_commands(em, 50, lambda: em.inject_drop(1.0))
        code = emulate(rig, tmp_path / "out")
        cutter.join()
        out = capsys.readouterr()
    assert code == 0, out.err
    folder = Path(out.out.strip())
    journal = read_journal(folder)
    events = [(e["event"], e.get("kind")) for e in journal]
    stops = [e["stop_reason"] for e in ends(folder)]
    assert stops[0] == "halt_failed" and stops[-1] == "completed"
    assert stops.count("halt_failed") == 1  # no false halt_failed on the new link
    first_end = events.index(("trial_end", None))
    order = [events.index(k) for k in [("note", "hardware_stop_confirmed"),
                                       ("note", "stop_acknowledged"),
                                       ("note", "device_recovered")]]  # fmt: skip
    second_start = [i for i, e in enumerate(events) if e == ("trial_start", None)][1]
    assert first_end < order[0] < order[1] < order[2] < second_start
    # the link's recovery (a loaded machine may add a host stall's own, later)
    recovered = next(e for e in journal if e.get("kind") == "device_recovered")
    assert recovered["waited_s"] >= 2.0  # the recovery window of fresh state


def _silence_once(
    base: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> tuple[int, str, Path, list[Received], float, Person]:
    """A rehearsal whose state topic goes silent for 1.5 s mid-transit, link up."""
    person = Person()
    monkeypatch.setattr("trialrunner.cli.cmd_emulate.terminal_prompt", person)
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = fast_rig(em, base)
        silenced: list[float] = []

        def silence() -> None:
            silenced.append(time.monotonic())
            em.inject_silence(1.5)

        cutter = after_commands(em, 60, silence)
        code = emulate(rig, base / "out")
        cutter.join()
        out = capsys.readouterr()
        received = list(em.received)
    return code, out.err, Path(out.out.strip()), received, silenced[0], person


def test_a_silent_state_topic_on_a_live_link_waits_for_fresh_state_and_never_holds_a_stale_pose(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Item 4: the state topic goes silent for 1.5 s with the link up. The stop's hold
    is the last setpoint sent, not the stale measured pose; recovery waits until the
    state is fresh for the recovery window (not "fresh data again after 0.0 s"), and
    the person is asked before anything moves."""
    # On an overloaded machine this process may not be scheduled: such an attempt stops
    # as host_stall (labelled, repeated, acknowledged) and is no part of what is checked.
    # A stall just as the state fell silent takes the silence's stop with it (rightly):
    # then the silence this test is about was never detected, and it runs again (at
    # most three times in all).
    for n in range(3):
        base = tmp_path / f"run{n}"
        base.mkdir()
        code, err, folder, received, silenced_at, person = _silence_once(base, capsys, monkeypatch)
        assert code == 0, err
        reasons = [e["stop_reason"] for e in ends(folder)]
        if "robot_connection" in reasons or "host_stall" not in reasons:
            break
    stops = [r for r in reasons if r != "host_stall"]
    assert stops[0] == "robot_connection" and stops[-1] == "completed"
    asked = [q for q in person.asked if not q.startswith("STOP (host_stall)")]
    assert asked and asked[0].startswith("STOP (robot_connection)")
    # the state's recovery (not a host stall's own, which a loaded machine may add)
    recovered = next(e for e in read_journal(folder) if e.get("kind") == "device_recovered"
                     and e["stop_reason"] == "robot_connection")  # fmt: skip
    # silent until 1.5 s after it began (~0.3 s of it before the stop), then 2 s fresh
    assert recovered["waited_s"] >= 2.0
    # the stop's hold: the command just before the first halt call after the silence
    i = next(k for k, r in enumerate(received) if r.kind == "halt_service" and r.t > silenced_at)
    hold = parse_pose_stamped(received[i - 1].msg).pose
    setpoints = [r for r in received[: i - 1] if r.kind == "command"]
    assert hold == parse_pose_stamped(setpoints[-1].msg).pose  # the last setpoint, not stale


def test_a_robot_whose_state_is_too_slow_is_refused_at_the_start_and_stopped_mid_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """Item 5: a 5 Hz state (the rig asks at least 20 Hz) refuses the session's start
    (exit 1, nothing written); a state that slows mid-run stops by the watchdog."""
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt", state_rate_hz=5.0)) as em:
        rig = fast_rig(em, tmp_path)
        assert emulate(rig, tmp_path / "out") == 1
        err = capsys.readouterr().err
    assert "below the rig's watchdogs.min_robot_state_hz 20" in err
    assert "Nothing was written" in err and not (tmp_path / "out").exists()
    with RosbridgeEmulator(RosbridgeSetup()) as em:
        clock = WallClock()
        robot = RosbridgeRobot("robot", params_for(em), clock)  # stamps on the session clock
        monitor = SafetyMonitor(robot, SafetyLimits.from_spec(SafetySpec()), clock,
                                max_speed_m_s=0.1, threaded_halt=True)  # fmt: skip
        with robot, SafetyWatchdog(monitor):
            beating = threading.Event()

            def control_loop() -> None:  # an attempt in progress: the loop ticks
                while not beating.is_set():
                    monitor.heartbeat()
                    time.sleep(0.01)

            loop = threading.Thread(target=control_loop)
            loop.start()
            time.sleep(1.2)
            assert monitor.stopped is None  # 100 Hz: fine
            em.inject_slow(5.0, 5.0)
            deadline = time.monotonic() + 3.0
            while monitor.stopped is None and time.monotonic() < deadline:
                time.sleep(0.01)
            beating.set()
            loop.join()
            stop = monitor.stopped
        monitor.close()
    assert stop is not None and stop.reason is StopReason.ROBOT_CONNECTION
    assert "Hz, below the rig's watchdogs.min_robot_state_hz" in stop.detail


def test_setpoints_never_jump_back_inside_a_motion(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Item 6: a motion starts only after the previous halt completed, so no halt's hold
    (the measured pose, which lags the setpoints) lands between two setpoints of the
    next motion. At the server no step reverses the step before it, except into a
    hold: the end of a motion (a hold is the command just before a halt-service call),
    or from one hold to the next (a busy machine may measure the arm coasting)."""
    # a person at the terminal: a loaded machine's host stall is acknowledged, as an
    # operator would, instead of ending the session (the promise is about setpoints)
    monkeypatch.setattr("trialrunner.cli.cmd_emulate.terminal_prompt", Person())
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:
        rig = fast_rig(em, tmp_path)
        assert emulate(rig, tmp_path / "out") == 0, capsys.readouterr().err
        received = list(em.received)
    commands: list[tuple[tuple[float, float, float], bool]] = []  # (position, is a hold)
    for r, after in zip(received, [*received[1:], None], strict=True):
        if r.kind == "command":
            hold = after is not None and after.kind == "halt_service"
            commands.append((parse_pose_stamped(r.msg).pose.position, hold))
    assert sum(hold for _, hold in commands) >= 2 and len(commands) > 100
    reversals = []
    for (a, _), (b, _), (c, c_hold) in zip(commands, commands[1:], commands[2:], strict=False):
        u = [b[i] - a[i] for i in range(3)]
        v = [c[i] - b[i] for i in range(3)]
        nu, nv = math.dist(a, b), math.dist(b, c)
        back = (
            nu > 5e-4
            and nv > 5e-4
            and sum(x * y for x, y in zip(u, v, strict=True)) < -0.5 * nu * nv
        )
        # a motion may end in its hold (c), and two halts in a row hold the arm where it
        # was measured each time (b, c: it may coast between them); a hold between two
        # setpoints of a motion (c not a hold) is what must never happen
        if back and not c_hold:
            reversals.append((a, b, c))
    assert reversals == []
    # Item 7: the pull streams at the log rate, its 2 cm control steps (quick.yaml, at
    # 10 Hz) interpolated over the 10 ticks of each, not sent as one 2 cm jump.
    (folder,) = {p.parent for p in (tmp_path / "out").rglob("session.json")}
    msgs = [m for f in sorted(folder.glob("trial-*.mcap")) for t, _, m in read_messages(f)
            if t == "/command"]  # fmt: skip
    pull = [(m["x"], m["y"], m["z"]) for m in msgs if m["source"] == "controller"]
    steps = [math.dist(a, b) for a, b in itertools.pairwise(pull)]
    assert len(pull) > 100 and max(steps) <= 0.0021  # 2 mm a tick at most
