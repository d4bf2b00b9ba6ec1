"""One point × simulated participant: an ordinary dry-run session, analysed as it runs.

The session is the dry run's (``modes.dry_run.sim_spec``, opened by the one
assembly) — the same simulated participant, plan seed and world seed for (sweep
seed, participant number), the same runtime, engine, safety monitor, ``Session``
and conductor (a format /2 protocol's steps, measures and stopping rules run) — so
participant SIM03 is the same simulated person at every point of a sweep (common
random numbers: points differ by their parameters, not by who was drawn).
Two behaviours a dry run does not have come from the simulation constants: the
simulated operator may answer wrong (``behaviour.p_operator_wrong``) and the
participant may withdraw (``behaviour.p_dropout_per_trial``: the session ends
there, ``dropped_out_before``).

Each attempt is analysed in memory as it is recorded (``sweep_store.py``) with the
analysis code of ``summarize`` (``sweep_entries.py``), so a sweep's figures are the
summary's figures. ``record: full`` also writes the usual session folder with its
MCAP files; otherwise the session folder (journal, manifest) lives in a temporary
folder removed when the session ends, and nothing is encoded to MCAP.

Tasks and results are plain data (JSON-ready), so any executor can carry them.
"""

from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.analysis.read import Recording
from trialrunner.clock import SimClock
from trialrunner.inputs.files import parse_file
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, protocol_from_text
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Rig
from trialrunner.modes.common import simulated
from trialrunner.modes.dry_run import sim_spec
from trialrunner.modes.sweep_entries import Entry, add_measures, attempt_entry, mark_final
from trialrunner.modes.sweep_store import SweepStore
from trialrunner.recording.journal import JOURNAL_FILE, read_journal
from trialrunner.recording.store import SessionStore
from trialrunner.session.assembly import run_spec
from trialrunner.session.session import Go, SessionHooks
from trialrunner.session.spec import Operator
from trialrunner.sim.behaviour import DropOut, FallibleOperator
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.participants import sim_id
from trialrunner.sim.seeds import WALL_ANCHOR_NS

__all__ = ["Task", "run_task"]


@dataclass(frozen=True, slots=True)
class Task:
    point: int
    number: int  # simulated participant number (SIM<number>)
    seed: int  # the sweep's seed
    protocol_text: str  # the point's protocol
    protocol_path: str
    rig_text: str
    rig_path: str
    sim: tuple[tuple[str, Any], ...] = ()
    sessions_dir: str | None = None  # record: full — where the session folder goes
    replicate: int = 1  # which simulated study (seed is that replicate's seed)


def _rig(task: Task) -> LoadedRig:
    rig, doc = parse_file(Rig, task.rig_text, task.rig_path)
    return LoadedRig(rig, task.rig_text, Path(task.rig_path), doc)


def _session(
    task: Task, loaded: LoadedProtocol, rig: LoadedRig, out: Path
) -> tuple[list[Entry], int | None]:
    """The session's attempts, and the trial before which the participant withdrew."""
    constants = DEFAULT.with_overrides(dict(task.sim))
    sim, plan = simulated(loaded, task.seed, task.number, constants=constants)
    success = loaded.protocol.success_outcomes()  # every block's question (format /2.1)
    entries: list[Entry] = []

    def analyse(index: int, attempt: int, rec: Recording) -> None:
        entries.append(attempt_entry(rec, success))

    def configure(store: SessionStore) -> None:
        assert isinstance(store, SweepStore)
        store.keep_files = task.sessions_dir is not None
        store.on_recording = analyse

    behaviour = constants.behaviour
    dropout = DropOut(task.seed, sim.entry.id, behaviour.p_dropout_per_trial)
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS)
    spec = sim_spec(loaded, rig, sim, sim.entry, plan, task.seed, clock, constants,
                    mode="sweep", extra={"sweep_point": task.point},
                    store_class=SweepStore, on_store=configure,
                    operator=_Withdrawing(dropout))  # fmt: skip
    wrong = FallibleOperator(task.seed, sim.entry.id, behaviour.p_operator_wrong)
    ran = run_spec(dataclasses.replace(spec, outcomes=wrong), out)
    mark_final(entries)
    if ran.folder is not None:
        add_measures(entries, read_journal(ran.folder / JOURNAL_FILE))
    return entries, dropout.at_trial


def run_task(task: Task) -> dict[str, Any]:
    """Run one point × participant; its attempts as summary entries, in order."""
    loaded = protocol_from_text(task.protocol_text, task.protocol_path)
    rig = _rig(task)
    if task.sessions_dir is not None:
        entries, dropped = _session(task, loaded, rig, Path(task.sessions_dir))
    else:
        with tempfile.TemporaryDirectory(prefix="trialrunner-sweep-") as scratch:
            entries, dropped = _session(task, loaded, rig, Path(scratch))
    return {
        "point": task.point,
        "participant": sim_id(task.number),
        "number": task.number,
        "replicate": task.replicate,
        "seed": task.seed,
        "dropped_out_before": dropped,
        "attempts": entries,
    }


class _Withdrawing(Operator):
    """The simulated operator of a sweep session whose participant may withdraw
    before a trial (the session ends there, as a person's withdrawal would)."""

    def __init__(self, dropout: DropOut) -> None:
        self.dropout = dropout

    def hooks(self) -> SessionHooks:
        def before(trial: PlannedTrial, attempt: int) -> Go:
            return Go.END if self.dropout.withdraws(trial, attempt) else Go.GO

        return SessionHooks(before_attempt=[before])
