"""One point × simulated participant: an ordinary dry-run session, analysed as it runs.

The session is assembled as ``dryrun.run_participant`` assembles it — the same
simulated participant, plan seed and world seed for (sweep seed, participant
number), the same runtime, engine, safety monitor and ``Session`` — so participant
SIM03 is the same simulated person at every point of a sweep (common random
numbers: points differ by their parameters, not by who was drawn). Two behaviours a
dry run does not have come from the simulation constants: the simulated operator may
answer wrong (``behaviour.p_operator_wrong``) and the participant may withdraw
(``behaviour.p_dropout_per_trial``: the session ends there, ``dropped_out_before``).

Each attempt's recorder tees what the engine writes into memory; when the attempt
closes, the messages become a ``Recording`` and go through the analysis code of
``summarize`` (``streams_from_recording``, ``summarize_attempt``), so a sweep's
figures are the summary's figures. ``record: full`` also writes the usual session
folder with its MCAP files; otherwise the session folder (journal, manifest) lives
in a temporary folder removed when the session ends, and nothing is encoded to MCAP.

Tasks and results are plain data (JSON-ready), so any executor can carry them.
"""

from __future__ import annotations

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
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.rig import Rig
from trialrunner.recording.base import NullRecorder, Recorder
from trialrunner.recording.store import SessionStore
from trialrunner.session.assembly import build_runtime, file_metadata, manifest
from trialrunner.session.session import Go, SessionHooks, simulated_operator
from trialrunner.sim.behaviour import DropOut, FallibleOperator
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import sim_id
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, derive_seed, sim_participant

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
    sim = sim_participant(task.seed, task.number, constants)
    participant = sim.entry
    plan = plan_session(
        loaded.protocol, participant.id, participant.number,
        derive_seed(task.seed, "plan", task.number),
    )  # fmt: skip
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS)
    world = sim_world(clock, loaded, rig.rig.workcell, sim, task.seed, constants)
    scene = SimScene(world, task.seed)
    success = frozenset(a.outcome for a in loaded.protocol.outcome_question.answers if a.success)
    entries: list[Entry] = []

    def analyse(index: int, attempt: int, rec: Recording) -> None:
        entries.append(attempt_entry(rec, success))

    ctx = SimContext(clock, world)
    behaviour = constants.behaviour
    operator = FallibleOperator(task.seed, participant.id, behaviour.p_operator_wrong)
    dropout = DropOut(task.seed, participant.id, behaviour.p_dropout_per_trial)
    hooks = SessionHooks(before_attempt=[lambda t, a: Go.END if dropout.withdraws(t, a) else Go.GO])
    with build_runtime(loaded, rig, clock, scene, operator, ctx) as rt:
        extra: dict[str, Any] = {"sim_seed": task.seed, "sweep_point": task.point}
        if task.sim:  # as a dry run records them: a resume would run the same simulation
            extra["sim_constants"] = constants.overrides()
        doc = manifest(loaded, rig, participant, plan, dry_run=True, extra=extra)
        with SweepStore.create(
            out, study_id=loaded.protocol.study.id, participant_id=participant.id,
            manifest=doc, protocol_text=loaded.text, rig_text=rig.text,
        ) as store:  # fmt: skip
            assert isinstance(store, SweepStore)
            store.keep_files = task.sessions_dir is not None
            store.on_recording = analyse
            meta = file_metadata(loaded, rig, participant, plan.seed, dry_run=True)
            session = rt.session(
                store, plan, participant, meta, hooks=hooks, acknowledge=simulated_operator
            )
            session.journal("session_start", participant=participant.id, seed=plan.seed,
                            dry_run=True)  # fmt: skip
            session.run()
    _mark_final(entries)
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
