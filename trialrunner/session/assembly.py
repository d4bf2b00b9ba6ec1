"""Assembling and running a session: the one place every mode opens one.

Every mode (``trialrunner.modes``: dry run, emulated rehearsal, robot-in-the-loop
rehearsal, console, sweep) describes its session as a ``SessionSpec`` and hands it
to ``run_spec``, new or resumed; resume dispatches on the manifest's ``mode`` to the
same recipes. All of them run the same engine, safety monitor, session, conductor
and recorder; they differ only in the devices the rig names, the clock, the scene
and who answers (the operator or the simulator). ``build_runtime`` opens the
devices; ``Runtime.session`` builds the ``Session`` on them with its hooks and
record taps.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager, ExitStack, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from trialrunner.engine.result import AttemptResult
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, PlannedTrial
from trialrunner.live.outputs import open_live
from trialrunner.recording.base import RecordTap
from trialrunner.recording.provenance import file_sha256, recorder_metadata
from trialrunner.recording.store import SessionStore
from trialrunner.session.conductor import conduct
from trialrunner.session.reconnect import reconnect_between_attempts
from trialrunner.session.runtime import Runtime, build_runtime, open_device
from trialrunner.session.session import MANIFEST_FORMAT, Go, Session, SessionHooks
from trialrunner.session.spec import SessionSpec
from trialrunner.types import StopReason

if TYPE_CHECKING:
    from trialrunner.session.resume import Resumable

log = logging.getLogger(__name__)
__all__ = [
    "Ran", "Runtime", "build_runtime", "create_store", "file_metadata", "limit_attempts",
    "manifest", "open_device", "run_spec",
]  # fmt: skip


def manifest(
    loaded: LoadedProtocol,
    rig: LoadedRig,
    participant: Participant,
    plan: Plan,
    *,
    dry_run: bool,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """``session.json``: everything needed to re-derive the plan and read the files."""
    return {
        "format": MANIFEST_FORMAT,
        "study": loaded.protocol.study.id,
        "protocol_sha256": loaded.sha256,
        "protocol_path": str(Path(loaded.path).resolve()),  # resume from any folder
        "rig": rig.rig.id,
        "rig_path": str(Path(rig.path).resolve()),
        "participant": participant.model_dump(mode="json"),
        "seed": plan.seed,
        "dry_run": dry_run,
        "software": recorder_metadata(),  # version and git revision
        "plan": plan.to_json()["trials"],
        **(extra or {}),
    }


def create_store(
    out: Path,
    loaded: LoadedProtocol,
    rig: LoadedRig,
    participant: Participant,
    plan: Plan,
    *,
    dry_run: bool,
    extra: dict[str, Any] | None = None,
    cls: type[SessionStore] = SessionStore,
) -> SessionStore:
    store = cls.create(
        out,
        study_id=loaded.protocol.study.id,
        participant_id=participant.id,
        manifest=manifest(loaded, rig, participant, plan, dry_run=dry_run, extra=extra),
        protocol_text=loaded.text,
        rig_text=rig.text,
    )
    # A protocol's conditions tables sit next to its copy, so the copy loads on its own.
    for name, text in loaded.tables.items():
        target = store.dir / name
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text, encoding="utf-8")
    return store


def file_metadata(
    loaded: LoadedProtocol, rig: LoadedRig, participant: Participant, seed: int, *, dry_run: bool
) -> dict[str, dict[str, str]]:
    """Metadata records written into every attempt's MCAP file (self-describing)."""
    p, r = loaded.protocol, rig.rig
    model = r.calibration if r.calibration is not None else p.sensor_model
    return {
        "protocol": {"sha256": loaded.sha256, "study": p.study.id, "version": p.study.version,
                     "title": p.study.title, "file_sha256": file_sha256(loaded.text)},
        "participant": {"id": participant.id, "number": str(participant.number)},
        "rig": {"id": r.id, "simulated": json.dumps(r.simulated), "robot": r.robot.driver,
                "capacitive": r.capacitive.driver, "force_torque": r.force_torque.driver},
        "calibration": {k: json.dumps(v) for k, v in model.model_dump(mode="json").items()},
        "session": {"seed": str(seed), "dry_run": json.dumps(dry_run)},
    }  # fmt: skip


# ---- one session, opened and run ------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Ran:
    """What ``run_spec`` leaves: the session folder and the session, or None for both
    when the operator did not start it (nothing was written)."""

    folder: Path | None
    session: Session | None


def run_spec(
    spec: SessionSpec,
    target: Path | Resumable,
    announce: Callable[[str], None] | None = None,
) -> Ran:
    """Open and run ``spec``: a new session under the folder ``target``, or the
    interrupted session ``target`` (a ``Resumable``), continued where its journal ends.

    The order is the same in every mode, and each step leaves nothing behind when it
    fails: emulators, then devices (a rig that cannot open leaves no folder), the
    operator's gate, the live outputs (a taken port leaves no folder), then the
    session folder (a resume journals its pending entries only now), the session and
    its protocol steps, ``session_start`` (new sessions), and the run. On the way
    out the robot is halted first, then the folder, outputs and devices close."""
    resumed = target if not isinstance(target, Path) else None
    state = resumed.state if resumed is not None else None
    with ExitStack() as stack:
        if resumed is not None:
            stack.enter_context(resumed.store)  # closed on the way out, run or not
        for started in spec.started_first:
            stack.enter_context(started)
        opened = build_runtime(spec.loaded, spec.rig, spec.clock, spec.scene, spec.outcomes,
                               spec.context, contexts=spec.contexts)  # fmt: skip
        rt = stack.enter_context(opened)
        if spec.on_open is not None:
            spec.on_open(rt)
        spec.operator.opened(rt)
        if not spec.operator.ready(rt, state):
            return Ran(None, None)
        live = stack.enter_context(open_live(spec.live, rt, spec.source, spec.live_pace, announce))
        store = stack.enter_context(_store(spec, target))
        stack.callback(rt.robot.halt)  # runs first on the way out: halted, then closed
        session = _session(spec, rt, store, [*spec.operator.taps(), *live.taps])
        if state is None:
            session.journal("session_start", **spec.session_start())
        running: AbstractContextManager[Any] = (
            spec.while_running(rt) if spec.while_running is not None else nullcontext()
        )
        with running:
            spec.operator.run(session, state)
    return Ran(store.dir, session)


def _store(spec: SessionSpec, target: Path | Resumable) -> SessionStore:
    if not isinstance(target, Path):
        store = target.commit()  # nothing is journaled before the rig and outputs are up
    else:
        extra = {"mode": spec.mode, **spec.extra}
        if spec.plan.v2:  # resume re-derives the plan of this session, not the first
            extra.setdefault("session_number", spec.plan.session)
        store = create_store(target, spec.loaded, spec.rig, spec.participant, spec.plan,
                             dry_run=spec.dry_run, extra=extra, cls=spec.store_class)  # fmt: skip
    # a resumed session's folder too (a faulted dry run's probe goes on in it)
    if spec.on_store is not None:
        spec.on_store(store)
    return store


def _session(
    spec: SessionSpec, rt: Runtime, store: SessionStore, taps: Sequence[RecordTap]
) -> Session:
    meta = file_metadata(spec.loaded, spec.rig, spec.participant, spec.plan.seed,
                         dry_run=spec.dry_run)  # fmt: skip
    hooks = spec.operator.hooks()
    if spec.attempts is not None:
        limit_attempts(spec.attempts, hooks)
    session = rt.session(store, spec.plan, spec.participant, meta, hooks=hooks,
                         acknowledge=spec.operator.acknowledge, taps=taps)  # fmt: skip
    if spec.reconnect:  # after the operator's go: a robot lost in the last attempt
        hooks.before_attempt.append(reconnect_between_attempts(
            rt.robot, lambda text: session.journal("note", kind="robot_reconnect", text=text),
            rt.monitor, rt.clock, rt.watchdogs,
        ))  # fmt: skip
    if spec.progress is not None:
        report, planned = spec.progress, len(spec.plan.trials)
        hooks.after_attempt.append(lambda trial, result: report(session.done_count(), planned))
    spec.operator.attach(session)
    # format /2 steps and measures
    spec.operator.conducted(conduct(session, spec.loaded.protocol, spec.answers, meta))
    return session


def limit_attempts(n: int, hooks: SessionHooks) -> None:
    """End the session (resumably) once ``n`` attempts have run (a quick rehearsal)."""
    ran = [0]

    def count(trial: PlannedTrial, result: AttemptResult) -> None:
        if result.stop_reason is not StopReason.HOST_STALL:  # the machine, not the trial
            ran[0] += 1

    hooks.before_attempt.append(lambda trial, attempt: Go.GO if ran[0] < n else Go.END)
    hooks.after_attempt.append(count)
