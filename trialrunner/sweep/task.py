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

Each attempt's recorder tees what the engine writes into memory; when the attempt
closes, the messages become a ``Recording`` and go through the analysis code of
``summarize`` (``streams_from_recording``, ``summarize_attempt``), so a sweep's
figures are the summary's figures. ``record: full`` also writes the usual session
folder with its MCAP files; otherwise the session folder (journal, manifest) lives
in a temporary folder removed when the session ends, and nothing is encoded to MCAP.

Tasks and results are plain data (JSON-ready), so any executor can carry them.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.analysis.attempt import DRESSING_FAILURES, summarize_attempt
from trialrunner.analysis.read import Recording
from trialrunner.analysis.streams import streams_from_recording
from trialrunner.analysis.summary import LAZY, TOPICS, spec_fields
from trialrunner.clock import Clock, SimClock
from trialrunner.inputs.files import parse_file
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, protocol_from_text
from trialrunner.inputs.protocol.plan import PlannedTrial
from trialrunner.inputs.rig import Rig
from trialrunner.modes.common import simulated
from trialrunner.modes.dry_run import sim_spec
from trialrunner.recording.base import NullRecorder, Recorder
from trialrunner.recording.journal import JOURNAL_FILE, read_journal
from trialrunner.recording.store import SessionStore
from trialrunner.session.assembly import run_spec
from trialrunner.session.session import Go, SessionHooks
from trialrunner.session.spec import Operator
from trialrunner.sim.behaviour import DropOut, FallibleOperator
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.participants import sim_id
from trialrunner.sim.seeds import WALL_ANCHOR_NS

ANALYSED = frozenset((*TOPICS, *LAZY))
Entry = dict[str, Any]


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


class AnalysisRecorder(Recorder):
    """Tees an attempt's messages into memory (topics the analysis reads), passes them
    on to ``inner`` when there is one, and hands the ``Recording`` over on close."""

    def __init__(
        self,
        name: str,
        to_ns: Callable[[float], int],
        metadata: Mapping[str, Mapping[str, str]],
        inner: Recorder | None,
        done: Callable[[Recording], None],
    ) -> None:
        self.name, self.to_ns, self.inner, self.done = name, to_ns, inner, done
        self.metadata = {k: dict(v) for k, v in metadata.items()}
        self.topics: dict[str, list[tuple[int, dict[str, Any]]]] = {t: [] for t in ANALYSED}
        self.closed = False

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if self.inner is not None:
            self.inner.write(topic, t, message)
        kept = self.topics.get(topic)
        if kept is not None:
            kept.append((self.to_ns(t), dict(message)))

    def flush(self) -> None:
        if self.inner is not None:
            self.inner.flush()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        if self.inner is not None:
            self.inner.close()
        self.done(Recording(Path(self.name), topics=self.topics, metadata=self.metadata))


class SweepStore(SessionStore):
    """A session folder whose attempts are analysed in memory as they are recorded;
    with ``keep_files`` False nothing is encoded to MCAP (the journal still is kept)."""

    keep_files: bool = False
    on_recording: Callable[[int, int, Recording], None] | None = None

    def open_recorder(
        self,
        index: int,
        attempt: int,
        clock: Clock,
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[tuple[str, str, bytes]] | None = None,
        **options: Any,
    ) -> Recorder:
        inner = (
            super().open_recorder(index, attempt, clock, metadata, attachments, **options)
            if self.keep_files
            else None
        )
        hand_over = self.on_recording

        def done(rec: Recording) -> None:
            if hand_over is not None:
                hand_over(index, attempt, rec)

        name = self.attempt_path(index, attempt).name
        return AnalysisRecorder(name, clock.to_ns, metadata, inner, done)

    def open_session_recorder(
        self, clock: Clock, metadata: Mapping[str, Mapping[str, str]]
    ) -> Recorder:
        """The between-attempts recording only when files are kept."""
        if self.keep_files:
            return super().open_session_recorder(clock, metadata)
        return NullRecorder()


def attempt_entry(rec: Recording, success: frozenset[str]) -> Entry:
    """One attempt as ``summarize`` reports it (its ``trials`` entries' fields)."""
    streams = streams_from_recording(rec)
    summary = summarize_attempt(streams)
    spec = streams.spec
    dressing = summary["outcome"] not in DRESSING_FAILURES
    return {
        "index": spec.get("index"),
        "attempt": streams.attempt,
        **spec_fields(spec),
        **summary,
        "success": (summary["outcome"] in success) if dressing else None,
    }


def _mark_final(entries: list[Entry]) -> None:
    last: dict[int, int] = {}
    for e in entries:
        last[e["index"]] = max(last.get(e["index"], 0), e["attempt"])
    for e in entries:
        e["final"] = e["attempt"] == last[e["index"]]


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
    _mark_final(entries)
    if ran.folder is not None:
        _add_measures(entries, read_journal(ran.folder / JOURNAL_FILE))
    return entries, dropout.at_trial


def measure_column(measure: str, item: str) -> str:
    """A measure's answers as an attempt column: ``comfort`` for a one-item measure
    named like its item, else ``measure.item``."""
    return measure if item == measure else f"{measure}.{item}"


def _add_measures(entries: list[Entry], journal: list[dict[str, Any]]) -> None:
    """The numeric answers asked after a trial, as columns of that attempt's entry, so a
    sweep's table and power analysis can rehearse a measure's analysis (with the
    protocol's response model; without one the simulated answers carry no signal)."""
    by_attempt = {(e["index"], e["attempt"]): e for e in entries}
    for e in journal:
        if e.get("event") != "measure" or e.get("value_kind") != "number":
            continue
        entry = by_attempt.get((e.get("index"), e.get("attempt")))
        if entry is not None:
            entry.setdefault("measures", {})[measure_column(e["measure"], e["item"])] = e["number"]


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
