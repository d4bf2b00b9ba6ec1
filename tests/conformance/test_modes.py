"""The conformance matrix: every mode runs the same format /2 protocol, interrupted at
the same points where the mode allows it, then resumed; every session is held to
the same invariants (``invariants.check_session``) and ``summarize`` gives the same
table shape for all of them.

The simulated-clock modes (dry run, sweep) are interrupted in-process at each point
(``traps.py``: an answer source, outcome source or clock that raises
``KeyboardInterrupt`` exactly where Ctrl-C would land), and by real signals (SIGINT,
SIGKILL) on a paced subprocess. The wall-clock rehearsals (emulated, and
robot-in-the-loop over the rosbridge emulator) are interrupted at every one of the
same points too, in one session each (``test_rehearsals.py``: a gauntlet). The
console runs in a pty as an operator drives it: one session, Ctrl-C at every point
in turn (SIGKILL once while moving), ``trialrunner resume`` after each (a gauntlet).
Each (mode, point) not run is listed below with the reason (``NOT_RUN``).
"""

from __future__ import annotations

import dataclasses
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from tests.conformance.invariants import check_session, journal, summary_shape
from tests.conformance.protocol import FIRES_AFTER, PROTOCOL, REPO, RUN
from tests.conformance.traps import (
    ALL_POINTS,
    GAUNTLET,
    IN_PROCESS,
    Interrupt,
    Trap,
    TrappedClock,
    trapped,
)
from trialrunner import open_for_resume, resume, run_spec, summarize_sessions
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.modes.common import simulated
from trialrunner.modes.dry_run import sim_spec
from trialrunner.session.spec import SessionSpec
from trialrunner.sim.seeds import WALL_ANCHOR_NS

SEED = 0
SHAPES: dict[str, tuple[Any, ...]] = {}


def _protocol(folder: Path, threshold: int = FIRES_AFTER) -> Path:
    path = folder / "conformance.yaml"
    path.write_text(PROTOCOL.replace("    threshold: 2\n", f"    threshold: {threshold}\n"))
    return path


def _expect(threshold: int) -> tuple[list[int], list[int]]:
    """(trials that run, trials the rule skips) when the rule fires after trial ``threshold``."""
    skipped = list(range(threshold + 1, 4))
    return [*range(1, threshold + 1), 4], skipped


def _check(folder: Path, mode: str, threshold: int = FIRES_AFTER) -> None:
    run, skipped = _expect(threshold)
    check_session(folder, mode, run, skipped, threshold)
    shape = summary_shape(summarize_sessions([folder], workers=1))
    SHAPES.setdefault("shape", shape)
    assert shape == SHAPES["shape"]  # summarize: the same table shape in every mode


def _dry_spec(folder: Path, trap: Trap | None, mode: str = "dry_run") -> SessionSpec:
    loaded = load_protocol(_protocol(folder))
    rig = load_rig(REPO / "rigs" / "sim.yaml")
    sim, plan = simulated(loaded, SEED, 1)
    clock = TrappedClock(trap or Trap(""), wall_anchor_ns=WALL_ANCHOR_NS)
    spec = sim_spec(loaded, rig, sim, sim.entry, plan, SEED, clock, mode=mode)  # type: ignore[arg-type]
    return spec if trap is None else trapped(spec, trap)


def _only_session(out: Path) -> Path:
    found = sorted(out.glob("*/*/session-*"))
    assert len(found) == 1, found
    return found[0]


def _person_acknowledges(question: str) -> str:
    """The person at the terminal of a robot-in-the-loop rehearsal: clears a stop (a
    busy machine's host_stall or stale-data stop is a real stop, asked on resume), but
    cannot confirm a hardware stop it never used (``halt_failed`` fails the test)."""
    return "y"


def _resume_to_the_end(folder: Path) -> None:
    r = open_for_resume(folder)
    assert r.mode in ("dry_run", "sweep", "emulated_rehearsal", "robot_rehearsal")
    done = resume(r, prompt=_person_acknowledges)
    assert done == folder, journal(folder)[-6:]


def test_dry_run_uninterrupted(tmp_path: Path) -> None:
    ran = run_spec(_dry_spec(tmp_path, None), tmp_path / "out")
    assert ran.folder is not None
    _check(ran.folder, "dry_run")


@pytest.mark.parametrize("point", IN_PROCESS)
def test_dry_run_interrupted_then_resumed(tmp_path: Path, point: str) -> None:
    trap = Trap(point)
    with pytest.raises(Interrupt):
        run_spec(_dry_spec(tmp_path, trap), tmp_path / "out")
    assert not trap.armed, f"the session never reached {point}"
    folder = _only_session(tmp_path / "out")
    assert journal(folder)[-1]["event"] != "session_end"
    _resume_to_the_end(folder)
    _check(folder, "dry_run")
    entries = journal(folder)
    if point == "while_moving":  # the attempt in progress is kept, closed as interrupted
        assert any(e["event"] == "trial_end" and e["outcome"] == "interrupted" for e in entries)
    if point == "at_rating":  # the answer the interruption took is asked on resume
        late = [e for e in entries if e["event"] == "measure" and e["measure"] == "comfort"
                and (e["index"], e["attempt"]) == (1, 1)]  # fmt: skip
        assert len(late) == 1
        resumed_at = next(i for i, e in enumerate(entries) if e["event"] == "resume")
        assert entries.index(late[0]) > resumed_at


def test_dry_run_interrupted_at_the_rating_the_rule_counts_then_resumed(tmp_path: Path) -> None:
    """Ctrl-C at the rating of the trial after which the stopping rule fires: the rule
    had not counted that trial yet; the resumed session counts it before anything
    runs, so it fires at the same trial (trial 3 is skipped, not run)."""
    trap = Trap("at_rating", passes=FIRES_AFTER - 1)
    with pytest.raises(Interrupt):
        run_spec(_dry_spec(tmp_path, trap), tmp_path / "out")
    folder = _only_session(tmp_path / "out")
    assert not any(e["event"] == "deviation" for e in journal(folder))  # not counted yet
    _resume_to_the_end(folder)
    _check(folder, "dry_run")


def test_dry_run_interrupted_between_trials_then_resumed(tmp_path: Path) -> None:
    spec = dataclasses.replace(_dry_spec(tmp_path, None), attempts=1)
    ran = run_spec(spec, tmp_path / "out")
    assert ran.folder is not None and ran.session is not None and ran.session.ended_early
    _resume_to_the_end(ran.folder)
    _check(ran.folder, "dry_run")


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "trialrunner", *args]


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["ctrl_c", "sigkill"])
def test_dry_run_killed_then_resumed(tmp_path: Path, sig: signal.Signals) -> None:
    """A real signal on a paced dry run, once the first trial is moving."""
    protocol = _protocol(tmp_path)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    err = tmp_path / "stderr.txt"
    with err.open("w") as sink:
        proc = subprocess.Popen(_cli("dry-run", str(protocol), "--participant", "SIM01",
                                     "--pace", "20", "--out", str(out), "--workers", "1",
                                     "--json"),
                                cwd=REPO, env=env, stdout=subprocess.DEVNULL,
                                stderr=sink)  # fmt: skip
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            found = list(out.glob("*/*/session-*/trial-001-a1.mcap"))
            if found and found[0].stat().st_size > 0:
                break
            time.sleep(0.05)
        time.sleep(0.15)  # 3 s of session time: well into the motion (20 × real time)
        proc.send_signal(sig)
        code = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL), err.read_text()
    folder = _only_session(out)
    entries = journal(folder)
    assert entries[-1]["event"] != "session_end"
    if sig == signal.SIGKILL:  # killed while moving: trial 1 started, never ended
        assert [e["event"] for e in entries if e.get("index") == 1] == ["trial_start"]
    _resume_to_the_end(folder)
    _check(folder, "dry_run")
    if sig == signal.SIGKILL:  # the torn attempt is kept and closed as interrupted
        assert any(e["event"] == "trial_end" and e["outcome"] == "interrupted"
                   for e in journal(folder))  # fmt: skip


# ---- the sweep ---------------------------------------------------------------------------
def test_sweep_with_full_recording(tmp_path: Path) -> None:
    """The sweep's session is the dry run's, conducted: steps, measures and the rule."""
    from trialrunner.modes.sweep import Task, run_task

    protocol = _protocol(tmp_path)
    rig = REPO / "rigs" / "sim.yaml"
    task = Task(point=1, number=1, seed=SEED, protocol_text=protocol.read_text(),
                protocol_path=str(protocol), rig_text=rig.read_text(), rig_path=str(rig),
                sessions_dir=str(tmp_path / "sessions"))  # fmt: skip
    result = run_task(task)
    assert sorted({a["index"] for a in result["attempts"]}) == RUN  # analysed in memory
    folder = _only_session(tmp_path / "sessions")
    _check(folder, "sweep")


def test_sweep_session_interrupted_then_resumed(tmp_path: Path) -> None:
    """A recorded sweep session resumes as its mode says (a dry run of that point)."""
    trap = Trap("at_rating")
    with pytest.raises(Interrupt):
        run_spec(_dry_spec(tmp_path, trap, mode="sweep"), tmp_path / "out")
    folder = _only_session(tmp_path / "out")
    r = open_for_resume(folder)
    assert r.mode == "sweep"  # resume dispatches on it: a dry run of that point
    done = resume(r)
    assert done == folder
    _check(folder, "sweep")


# ---- the matrix ---------------------------------------------------------------------------
SWEEP = (
    "sweep: Ctrl-C/SIGKILL end the whole sweep (worker processes, no operator); its "
    "recorded sessions resume as a dry run of their point, run above at a rating"
)
# Where each mode is interrupted (here; the rehearsals' gauntlet in test_rehearsals.py);
# every other (mode, point) says why not.
INTERRUPTED_AT = {
    "dry_run": set(ALL_POINTS),
    "sweep": {"at_rating"},
    "emulated_rehearsal": set(GAUNTLET),
    "robot_rehearsal": set(GAUNTLET),
    "console": set(ALL_POINTS),  # the gauntlet below: Ctrl-C at each point, SIGKILL once
}
NOT_RUN = {
    **{("sweep", p): SWEEP for p in ALL_POINTS if p not in INTERRUPTED_AT["sweep"]},
}


def test_every_mode_and_point_is_run_or_says_why_not() -> None:
    """The matrix is complete and honest: each (mode, point) is run above or has a
    reason here, never both."""
    for mode, points in INTERRUPTED_AT.items():
        for point in ALL_POINTS:
            assert (point in points) != ((mode, point) in NOT_RUN), (mode, point)
    assert set(NOT_RUN) <= {(m, p) for m in INTERRUPTED_AT for p in ALL_POINTS}
    assert all(len(reason) > 40 for reason in NOT_RUN.values())


# ---- the console, in a pty ----------------------------------------------------------------
def _console_start(t: Any) -> None:
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Welcome")
    t.send("\r")


def _console_trial(t: Any, index: int, rate: str) -> None:
    t.expect(rf"Next: trial {index} of 4")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(rf"Trial {index} attempt 1 ran to the end", timeout=30)
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")
    t.expect(r"How comfortable was it\?")
    t.send(rate)
    t.expect(r"Save these answers\?")
    t.send("\r")  # saved now, not after the undo window: the next Ctrl-C is between trials


def _console_resumed(t: Any) -> None:
    t.expect(r"Resuming")
    t.expect(r"Start the session\?")
    t.send("y")


# the live view's phases of an attempt's motion, the first one shown (``console/view.py``)
MOVING = r"moving to the start|descending to the start|RUNNING along the arm"


def _console_moving(t: Any, index: int, attempt: int) -> None:
    t.expect(rf"Next: trial {index} of 4 · block \w+ \(trial\) · attempt {attempt}")
    t.expect(r"Ready\?")
    t.send("g")
    t.expect(MOVING, timeout=30)


def _console_answer_outcome(t: Any) -> None:
    t.send("s")
    t.expect(r"Save this answer")
    t.send("\r")


def _console_rate(t: Any, rate: str) -> None:
    t.expect(r"How comfortable was it\?")
    t.send(rate)
    t.expect(r"Save these answers\?")
    t.send("\r")


@pytest.mark.slow
def test_console_in_a_pty_interrupted_at_every_point_then_resumed(tmp_path: Path) -> None:
    """A gauntlet: one console session, Ctrl-C at each point in the order the session
    reaches them (and SIGKILL once while moving), ``trialrunner resume`` after each,
    then to the end; the same invariants as every mode, and at each point what the dry
    run asserts there (the attempt in progress kept and closed; the answer the
    interruption took asked again after the resume)."""
    from tests.console.term import Term

    protocol = _protocol(tmp_path)
    out = tmp_path / "out"
    args = ["run", str(protocol), "--participant", "SIM01", "--rig",
            str(REPO / "rigs" / "sim.yaml"), "--out", str(out), "--pace", "10"]  # fmt: skip
    cut: dict[str, int] = {}  # point -> journal entries when the console there was gone

    def interrupted(t: Any, point: str) -> list[dict[str, Any]]:
        t.send("\x03")  # Ctrl-C through the terminal: SIGINT to the console
        assert t.wait_exit() == 130, t.text[-2000:]
        entries = journal(_only_session(out))
        cut[point] = len(entries)
        return entries

    t = Term(args, cwd=tmp_path)
    t.expect(r"Start the session\?")
    t.send("y")
    t.expect(r"Welcome")
    entries = interrupted(t, "in_instructions")
    folder = _only_session(out)
    assert not any(e["event"] == "step" for e in entries)  # not read out: asked again

    def resumed(*pace: str) -> Any:
        r = Term(["resume", str(folder), *pace], cwd=tmp_path)
        _console_resumed(r)
        return r

    # while moving: at 2 × real time the motion lasts seconds, time enough on a busy machine
    t = resumed("--pace", "2")
    t.expect(r"Welcome")  # the instruction the interruption took is read out again
    t.send("\r")
    _console_moving(t, 1, 1)
    entries = interrupted(t, "while_moving")
    ends = [e for e in entries if e["event"] == "trial_end"]
    assert [(e["index"], e["attempt"]) for e in ends] == [(1, 1)]  # kept, and closed
    # as interrupted: the halt ended the motion (not the outcome question: "completed")
    assert (ends[0]["outcome"], ends[0]["stop_reason"]) == ("interrupted", "operator")
    assert (folder / ends[0]["file"]).is_file()
    assert not [e for e in entries if e["event"] == "measure"]  # no rating for a cut-off motion

    t = resumed("--pace", "2")
    _console_moving(t, 1, 2)
    t.child.kill(signal.SIGKILL)
    t.child.wait()
    entries = journal(folder)
    cut["sigkill"] = len(entries)
    assert [e["event"] for e in entries if (e.get("index"), e.get("attempt")) == (1, 2)] == [
        "trial_start"
    ]  # killed while moving: trial 1 attempt 2 started, never ended

    t = resumed()
    _console_moving(t, 1, 3)
    t.expect(r"Trial 1 attempt 3 ran to the end", timeout=30)
    entries = interrupted(t, "at_outcome")
    torn = [e for e in entries if e["event"] == "trial_end" and e["attempt"] == 2]
    assert [e["outcome"] for e in torn] == ["interrupted"]  # the torn attempt, closed on resume
    (end,) = [e for e in entries if e["event"] == "trial_end" and e["attempt"] == 3]
    assert (end["outcome"], end["stop_reason"]) == ("interrupted", "completed")

    t = resumed()  # the rating is asked first, then the outcome (docs/operator-guide.md)
    t.expect(r"comfort · after trial 1 attempt 3")
    t.expect(r"How comfortable was it\?")
    entries = interrupted(t, "at_rating")

    t = resumed()
    _console_rate(t, "4")  # the rating the interruption took is asked again
    t.expect(r"Trial 1 attempt 3 ran to the end, but the session was interrupted")
    t.send("s")  # and the outcome (saved at once: an amendment, journaled)
    t.expect(r"Next: trial 2 of 4")
    t.expect(r"Ready\?")
    entries = interrupted(t, "between_trials")
    assert not [e for e in entries if e["event"] == "trial_start" and e["index"] == 2]

    t = resumed()
    _console_moving(t, 2, 1)
    t.expect(r"Trial 2 attempt 1 ran to the end", timeout=30)
    _console_answer_outcome(t)
    _console_rate(t, "4")
    t.expect(r"How much effort was it\?")
    entries = interrupted(t, "in_questionnaire")

    t = resumed()
    t.expect(r"How much effort was it\?")  # asked again
    t.send("3\r")
    t.expect(r"BREAK")
    entries = interrupted(t, "in_break")

    t = resumed()
    t.expect(r"BREAK")  # the break the interruption took is held again
    _console_moving(t, 4, 1)
    t.expect(r"Trial 4 attempt 1 ran to the end", timeout=30)
    _console_answer_outcome(t)
    _console_rate(t, "5")
    t.expect(r"All 4 planned trials are done")
    t.send("\r")
    t.expect(r"Attempts this run")
    assert t.wait_exit() == 0
    _check(folder, "console")
    assert list(cut) == CONSOLE_POINTS  # every point fired, in the session's order
    assert {*cut, "ctrl_c"} == INTERRUPTED_AT["console"]  # each but sigkill by Ctrl-C
    entries = journal(folder)
    assert sum(e["event"] == "resume" for e in entries) == len(cut)  # each one resumed

    def asked_again(point: str, match: Any) -> None:
        """What the interruption at ``point`` took is journaled once, after its resume."""
        (hit,) = [i for i, e in enumerate(entries) if match(e)]
        assert hit > cut[point], (point, entries[hit])

    asked_again("in_instructions", lambda e: e["event"] == "step" and e["step"] == "hello")
    asked_again("at_outcome", lambda e: e["event"] == "deviation" and e["kind"] == "amendment"
                and (e["index"], e["attempt"], e["amended"]) == (1, 3, "success"))  # fmt: skip
    asked_again("at_rating", lambda e: e["event"] == "measure" and e["measure"] == "comfort"
                and (e["index"], e["attempt"]) == (1, 3))  # fmt: skip
    asked_again("in_questionnaire", lambda e: e["event"] == "measure"
                and e["measure"] == "effort")  # fmt: skip
    asked_again("in_break", lambda e: e["event"] == "step" and e["step"] == "rest")


CONSOLE_POINTS = ["in_instructions", "while_moving", "sigkill", "at_outcome", "at_rating",
                  "between_trials", "in_questionnaire", "in_break"]  # fmt: skip
