"""The conformance matrix's wall-clock modes: the emulated rehearsal and the
robot-in-the-loop rehearsal (over the rosbridge emulator), interrupted at every point
the dry run is (``traps.ALL_POINTS``) and held to the same invariants.

A trial takes ~10 s of wall time here, so each mode runs one *gauntlet* rather than a
session per point: one session, interrupted at the first point, resumed with the trap
moved to the next point the session reaches, and so on (``traps.GAUNTLET``) until
every point has fired, then resumed to the end and checked (``_check``: the same
invariants and ``summarize`` shape as the dry run's). The in-process points are the
traps of ``traps.py`` on the mode's own spec (``emulated_spec``/``loop_spec``, and on
resume ``resumed_spec``/``resumed_loop_spec``); Ctrl-C and SIGKILL are real signals
to ``trialrunner resume`` in a subprocess, sent while its first trial moves; between
trials the resumed run ends (resumably) at the next trial's gate, as ``--attempts``
ends a rehearsal. Both gauntlets run at once (each mostly waits on the wall clock).
The stopping rule fires after trial 1 here (a threshold of 1, to keep the wall time
short): trials 2 and 3 are skipped, trial 4 runs last.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import signal
import subprocess
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import pytest
import yaml

from tests.conformance.invariants import journal
from tests.conformance.protocol import REPO, fast_rig
from tests.conformance.test_modes import (
    _check,
    _cli,
    _dry_spec,
    _only_session,
    _protocol,
)
from tests.conformance.traps import ALL_POINTS, GAUNTLET, Interrupt, Trap, trapped
from trialrunner import open_for_resume, resume, run_spec
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.modes.common import simulated
from trialrunner.session.person import (
    HARDWARE_CONFIRMATION,
    PersonAtTheTerminal,
    Prompt,
    nobody,
)
from trialrunner.session.resume import Resumable
from trialrunner.session.spec import SessionSpec

SEED = 0
THRESHOLD = 1  # the stopping rule fires after trial 1: trials 1 and 4 run
SIGNAL_AFTER_S = 1.0  # into the attempt's motion (an attempt moves for ~8 s)
Entries = list[dict[str, Any]]


@dataclasses.dataclass
class Rehearsal:
    """One wall-clock mode: its spec for a new session and for a resumed one, and the
    person at its terminal (a robot-in-the-loop rehearsal asks them at every stop)."""

    mode: str
    new: Callable[[], SessionSpec]
    resumed: Callable[[Resumable], SessionSpec]
    person: Prompt = nobody


class PersonAtTheRig:
    """The person at a robot-in-the-loop rehearsal's terminal: clears a stop (a busy
    machine's host stall or stale data is a real stop), and after ``halt_failed``
    (the halt did not return in time: on a busy machine the process was not
    scheduled) uses the arm's hardware stop, then types that they did."""

    def __init__(self, arm: Any) -> None:
        self.arm = arm  # the emulator's arm: ``hold()`` is its emergency stop

    def __call__(self, question: str) -> str:
        if question.startswith("HALT FAILED"):
            self.arm.hold()
            return HARDWARE_CONFIRMATION
        return "y"


def _loaded(folder: Path) -> LoadedProtocol:
    return load_protocol(_protocol(folder, threshold=THRESHOLD))


def _emulated_rig(folder: Path) -> LoadedRig:
    from tests.devices.test_rehearsal import free_udp_port

    data = yaml.safe_load((REPO / "rigs" / "emulated.yaml").read_text())
    data["capacitive"]["params"]["port"] = str(folder / "touchboard")
    data["force_torque"]["params"]["port"] = free_udp_port()
    data["force_torque"]["params"]["silence_error_s"] = 0.4  # as the protocol's stale limit
    return load_rig(fast_rig(yaml.safe_dump(data), folder / "emulated.yaml"))


def _emulated(folder: Path) -> Path:
    from trialrunner.modes.emulated_rehearsal import emulated_spec, resumed_spec

    loaded, rig = _loaded(folder), _emulated_rig(folder)
    sim, plan = simulated(loaded, SEED, 1)
    return _gauntlet(Rehearsal(
        "emulated_rehearsal", lambda: emulated_spec(loaded, rig, sim, sim.entry, plan, SEED)[0],
        resumed_spec,
    ), folder)  # fmt: skip


def _robot(folder: Path) -> Path:
    from tests.robots.conftest import rig_for
    from trialrunner.emulators.rosbridge import RosbridgeEmulator, RosbridgeSetup
    from trialrunner.modes.robot_rehearsal import loop_spec, resumed_loop_spec

    loaded = _loaded(folder)
    sim, plan = simulated(loaded, SEED, 1)
    with RosbridgeEmulator(RosbridgeSetup(halt_service="/arm/halt")) as em:  # the whole time
        path = rig_for(em, folder / "robot.yaml")
        rig = load_rig(fast_rig(path.read_text(), path))
        person = PersonAtTheRig(em.arm)
        operator = PersonAtTheTerminal(person)
        return _gauntlet(Rehearsal(
            "robot_rehearsal",
            lambda: loop_spec(loaded, rig, sim, sim.entry, plan, SEED, operator=operator),
            lambda r: resumed_loop_spec(r, prompt=person), person,
        ), folder)  # fmt: skip


# ---- the gauntlet -------------------------------------------------------------------------
def _gauntlet(mode: Rehearsal, folder: Path) -> Path:
    """One session of ``mode`` through every point of ``GAUNTLET`` in turn, each
    checked (``Left``); the folder, resumed to its end and checked."""
    left = Left()
    session: Path | None = None
    for point in GAUNTLET:
        if point in ("ctrl_c", "sigkill"):
            assert session is not None, "a signal is sent to a resumed session"
            sig = signal.SIGINT if point == "ctrl_c" else signal.SIGKILL
            _signalled(session, sig, mode.person, folder / f"{point}.stderr")
        elif session is None:  # the first point: a new session
            _interrupted(mode.new(), folder / "out", point)
            session = _only_session(folder / "out")
        elif point == "between_trials":  # the run ends at the next trial's gate
            r = open_for_resume(session)
            ran = run_spec(dataclasses.replace(mode.resumed(r), attempts=0), r)
            assert ran.session is not None and ran.session.ended_early
        else:
            r = open_for_resume(session)
            _interrupted(mode.resumed(r), r, point)
        left.check(point, session)
    assert session is not None
    assert resume(open_for_resume(session), prompt=mode.person) == session
    left.check("end", session)
    _check(session, mode.mode, threshold=THRESHOLD)
    return session


def _interrupted(spec: SessionSpec, target: Path | Resumable, point: str) -> None:
    trap = Trap(point)
    with contextlib.suppress(Interrupt):
        run_spec(trapped(spec, trap), target)
    assert not trap.armed, f"the session never reached {point}"


def _signalled(folder: Path, sig: signal.Signals, person: Prompt, err: Path) -> None:
    """``trialrunner resume`` in a subprocess, sent ``sig`` once its first attempt has
    moved ``SIGNAL_AFTER_S``; ``person`` answers each question it asks on its
    terminal (a pty), as in-process; its stderr goes to ``err``."""
    started = len(_trial_starts(folder))
    keyboard, terminal = os.openpty()
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    with err.open("w") as sink:
        proc = subprocess.Popen(_cli("resume", str(folder)), cwd=REPO, env=env, stdin=terminal,
                                stdout=subprocess.DEVNULL, stderr=sink)  # fmt: skip
    os.close(terminal)
    try:
        deadline = time.monotonic() + 120  # a loaded machine starts a process slowly
        answered = 0
        while not _moving(folder, started):
            assert proc.poll() is None, f"ended before the signal: {err.read_text()}"
            assert time.monotonic() < deadline, err.read_text()
            answered += _answer(err.read_text(), answered, person, keyboard)
            time.sleep(0.05)
        time.sleep(SIGNAL_AFTER_S)
        proc.send_signal(sig)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        os.close(keyboard)
    assert code == (130 if sig == signal.SIGINT else -signal.SIGKILL), err.read_text()


def _answer(stderr: str, answered: int, person: Prompt, keyboard: int) -> int:
    """Type ``person``'s answer to each question on ``stderr`` after the first
    ``answered``; how many were answered now."""
    asked = [m.start() for m in re.finditer(r"^(STOP \(|HALT FAILED:)", stderr, re.MULTILINE)]
    for start in asked[answered:]:
        os.write(keyboard, f"{person(stderr[start:])}\n".encode())
    return len(asked) - answered


def _trial_starts(folder: Path) -> Entries:
    """The journal's ``trial_start`` entries, read while another process appends."""
    lines = (folder / "journal.jsonl").read_text().splitlines(keepends=True)
    entries = [json.loads(line) for line in lines if line.endswith("\n")]
    return [e for e in entries if e["event"] == "trial_start"]


def _moving(folder: Path, started: int) -> bool:
    starts = _trial_starts(folder)
    if len(starts) <= started:
        return False
    path = folder / starts[-1]["file"]
    return path.exists() and path.stat().st_size > 0


# ---- what each point leaves ---------------------------------------------------------------
TEARS = ("sigkill", "ctrl_c", "while_moving", "at_outcome")  # inside an attempt


class Left:
    """What the session's journal must say after each point, as the dry run's tests
    assert it: an attempt interrupted while it ran is torn (started, never ended,
    its file kept), and the next run closes it as ``interrupted`` as it resumes; a
    step or answer the interruption took is asked again after that resume."""

    def __init__(self) -> None:
        self.torn: set[tuple[int, int]] = set()  # by earlier points
        self.rated: tuple[int, int] | None = None  # the attempt whose rating was cut off

    def check(self, point: str, folder: Path) -> None:
        entries = journal(folder)
        if point != "end":
            assert entries[-1]["event"] != "session_end", f"{point}: the session ended"
        self._closed(entries, folder)
        torn = _torn(entries)
        if point in TEARS:  # interrupted in trial 1's attempt; its recording is kept
            assert [index for index, _ in torn] == [1], (point, torn)
            assert (folder / _start(entries, *torn[0])["file"]).stat().st_size > 0
        else:
            assert torn == [], (point, torn)
        self.torn |= set(torn)
        getattr(self, point)(entries)

    def _closed(self, entries: Entries, folder: Path) -> None:
        for index, attempt in self.torn:
            [k] = [k for k, e in enumerate(entries) if e["event"] == "trial_end"
                   and (e["index"], e["attempt"]) == (index, attempt)]  # fmt: skip
            assert entries[k]["outcome"] == entries[k]["stop_reason"] == "interrupted"
            assert entries[k + 1]["event"] == "resume"  # closed as that run resumed
            assert (folder / entries[k]["file"]).stat().st_size > 0  # its recording kept

    def in_instructions(self, entries: Entries) -> None:
        assert not any(e["event"] in ("trial_start", "step") for e in entries)

    def sigkill(self, entries: Entries) -> None:
        hello = [k for k, e in enumerate(entries) if e["event"] == "step" and e["step"] == "hello"]
        resumed = next(k for k, e in enumerate(entries) if e["event"] == "resume")
        assert len(hello) == 1 and hello[0] > resumed  # asked again, once, on the resume

    def ctrl_c(self, entries: Entries) -> None:
        """Nothing of its own: the attempt it tears is checked as every torn one is
        (kept, and closed as ``interrupted`` on the next resume)."""

    while_moving = at_outcome = ctrl_c

    def at_rating(self, entries: Entries) -> None:
        last = [e for e in entries if e["event"] == "trial_end"][-1]
        assert last["index"] == 1 and last["outcome"] != "interrupted", last
        self.rated = (1, last["attempt"])
        assert self.rated not in _answered(entries, "comfort")
        assert not [e for e in entries if e["event"] == "measure_missing"]  # nor missing

    def in_questionnaire(self, entries: Entries) -> None:
        late = _after_last_resume(entries)
        assert self.rated in _answered(late, "comfort")  # asked on the resume
        # the rule counted trial 1's result on this resume, once (an attempt a busy
        # machine's host stall ended is no result: the trial is attempted again)
        rules = [e for e in entries if e["event"] == "deviation" and e["kind"] == "stopping_rule"]
        assert [(r["index"], r["skipped"]) for r in rules] == [(1, [2, 3])]
        assert not _answered(entries, "effort")

    def in_break(self, entries: Entries) -> None:
        assert _answered(_after_last_resume(entries), "effort")
        assert "rest" not in _steps(entries)

    def between_trials(self, entries: Entries) -> None:
        assert "rest" in _steps(_after_last_resume(entries))  # the break, shown again
        assert not any(e["event"] == "trial_start" and e["index"] == 4 for e in entries)

    def end(self, entries: Entries) -> None:
        assert [e["attempt"] for e in entries if e["event"] == "trial_start" and e["index"] == 4]


def _after_last_resume(entries: Entries) -> Entries:
    resumes = [k for k, e in enumerate(entries) if e["event"] == "resume"]
    return entries[resumes[-1] + 1 :]


def _torn(entries: Entries) -> list[tuple[int, int]]:
    """(index, attempt) of the attempts started and never ended."""
    ended = {(e["index"], e["attempt"]) for e in entries if e["event"] == "trial_end"}
    return [(e["index"], e["attempt"]) for e in entries
            if e["event"] == "trial_start" and (e["index"], e["attempt"]) not in ended]  # fmt: skip


def _start(entries: Entries, index: int, attempt: int) -> dict[str, Any]:
    return next(e for e in entries if e["event"] == "trial_start"
                and (e["index"], e["attempt"]) == (index, attempt))  # fmt: skip


def _answered(entries: Entries, measure: str) -> set[tuple[int, int]]:
    return {(e["index"], e["attempt"]) for e in entries
            if e["event"] == "measure" and e["measure"] == measure}  # fmt: skip


def _steps(entries: Entries) -> list[str]:
    return [e["step"] for e in entries if e["event"] == "step"]


# ---- the test -----------------------------------------------------------------------------
@pytest.mark.slow
def test_the_rehearsals_interrupted_at_every_point_then_resumed(tmp_path: Path) -> None:
    """Both rehearsals' gauntlets at once; the dry run first, for ``summarize``'s shape."""
    for name in ("dry", "emulated", "robot"):
        (tmp_path / name).mkdir()
    dry = run_spec(_dry_spec(tmp_path / "dry", None), tmp_path / "dry" / "out")
    assert dry.folder is not None
    _check(dry.folder, "dry_run")  # the table shape both rehearsals must give
    with ThreadPoolExecutor(max_workers=2) as pool:
        emulated = pool.submit(_emulated, tmp_path / "emulated")
        robot = pool.submit(_robot, tmp_path / "robot")
        emulated.result(timeout=600)
        robot.result(timeout=600)


def test_the_gauntlet_meets_every_point() -> None:
    assert sorted(GAUNTLET) == sorted(ALL_POINTS) and len(set(GAUNTLET)) == len(GAUNTLET)
