"""The session interrupted during a motion (``Engine.interrupt``: the console's Ctrl-C
or hang-up) on the simulated clock: the robot halts, the attempt is kept and closed
as ``interrupted``, and the resumed session runs it again, asks no rating for it and
counts it for no stopping rule, as a crash's torn attempt (the same invariants as
every mode, ``tests/conformance``)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from tests.conformance.invariants import journal
from tests.conformance.test_modes import _check, _dry_spec
from trialrunner import open_for_resume, resume, run_spec
from trialrunner.clock import SimClock
from trialrunner.engine import Scene
from trialrunner.session.assembly import Runtime


class InterruptedScene(Scene):
    """Interrupts the session 3 s of session time into the first attempt."""

    def __init__(self, inner: Scene, clock: SimClock) -> None:
        self.inner, self.clock = inner, clock
        self.rt: Runtime | None = None
        self.armed = True

    def begin_trial(self, trial: Any, attempt: int) -> None:
        if self.armed and self.rt is not None:
            self.armed = False
            engine = self.rt.engine
            self.clock.schedule(self.clock.now() + 3.0, lambda t: engine.interrupt("Ctrl-C"))
        self.inner.begin_trial(trial, attempt)

    def end_trial(self) -> str | None:
        return self.inner.end_trial()

    def truth(self) -> dict[str, Any] | None:
        return self.inner.truth()


def test_an_interrupted_motion_is_run_again_unrated_and_counted_by_no_rule(
    tmp_path: Path,
) -> None:
    spec = _dry_spec(tmp_path, None)
    assert isinstance(spec.clock, SimClock)
    scene = InterruptedScene(spec.scene, spec.clock)

    def opened(rt: Runtime) -> None:
        scene.rt = rt

    # the session ends after that attempt, resumably, as the console's does after Ctrl-C
    spec = dataclasses.replace(spec, scene=scene, on_open=opened, attempts=1)
    ran = run_spec(spec, tmp_path / "out")
    assert ran.folder is not None and not scene.armed
    (end,) = [e for e in journal(ran.folder) if e["event"] == "trial_end"]
    assert (end["index"], end["attempt"], end["outcome"], end["stop_reason"]) == (
        1, 1, "interrupted", "operator"
    )  # fmt: skip
    assert resume(open_for_resume(ran.folder)) == ran.folder
    _check(ran.folder, "dry_run")  # the rule fires at trial 2: the cut-off attempt counts not
    entries = journal(ran.folder)
    rated = {(e["index"], e["attempt"]) for e in entries if e["event"] == "measure"
             and e["measure"] == "comfort"}  # fmt: skip
    assert (1, 1) not in rated and (1, 2) in rated  # run again; no rating for the cut-off one
