"""Re-opening an interrupted session: re-derive the plan, check it, close the torn attempt.

A session can be resumed only with the protocol and the rig it started with: the
plan is re-derived from the protocol file, the participant and the seed in the
manifest, and refused if the protocol's hash or the plan differ; a rig whose
content changed (a raised force limit, a new calibration) is refused, listing the
changed fields. Only one process may resume a session (the store's OS lock). The attempt that was in
progress when the process died is journaled as ``interrupted`` (its partial
recording stays on disk, readable), then the session continues — with that
trial again if the repeat policy says so — and the rest of the plan.

Preparing writes nothing: the ``trial_end interrupted`` and ``resume`` entries wait
in ``Resumable.pending`` until :meth:`Resumable.commit`, which the console calls
only once the operator has confirmed (a declined resume leaves the folder as it was).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.files import parse_file
from trialrunner.inputs.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.inputs.participant import Participant
from trialrunner.inputs.protocol.plan import Plan, plan_session
from trialrunner.inputs.rig import Rig
from trialrunner.recording.journal import SessionState, check_resumable, replay
from trialrunner.recording.store import SessionStore
from trialrunner.session.spec import MODES, Mode
from trialrunner.types import Outcome, StopReason


@dataclass
class Resumable:
    """An interrupted session, checked and ready to continue; ``mode`` says which
    recipe (``trialrunner.modes.resume``) continues it."""

    store: SessionStore
    loaded: LoadedProtocol
    rig: LoadedRig
    participant: Participant
    plan: Plan
    state: SessionState
    last_time_ns: int
    interrupted: tuple[int, int] | None  # (index, attempt) closed as interrupted on commit
    pending: list[dict[str, Any]] = field(default_factory=list)  # journaled by commit()

    @property
    def mode(self) -> Mode:
        return mode_of(self.store.manifest, self.store.dir / "session.json")

    def commit(self) -> SessionStore:
        """Journal the pending entries (once) and return the store to run on."""
        while self.pending:
            entry = self.pending.pop(0)
            self.store.journal.append(**entry)
        return self.store


def mode_of(manifest: dict[str, Any], where: Path | None = None) -> Mode:
    """The mode a session ran in: its manifest's ``mode``, or, for a session recorded
    before the manifest named it, inferred from the flags those modes wrote."""
    mode = manifest.get("mode")
    if mode is not None:
        for known in MODES:
            if mode == known:
                return known
        raise _refuse(where or Path("session.json"), f"mode {mode!r} is not one of "
                      f"{', '.join(MODES)}; a newer trialrunner wrote it?")  # fmt: skip
    if manifest.get("console") or not manifest.get("dry_run"):
        return "console"  # a person (or a console rehearsal) at the rig
    if manifest.get("robot_in_the_loop"):
        return "robot_rehearsal"
    if "rehearsal" in manifest:
        return "emulated_rehearsal"
    if "sweep_point" in manifest:
        return "sweep"
    return "dry_run"


def _refuse(where: Path, message: str) -> InputError:
    return InputError([Problem(str(where), 0, 0, "", message)])


def _protocol(store: SessionStore) -> LoadedProtocol:
    manifest = store.manifest
    path = Path(manifest["protocol_path"])
    if not path.exists():
        raise _refuse(path, "the session's protocol file is gone; restore it to resume "
                      f"(a copy is kept in {store.dir / 'protocol.yaml'})")  # fmt: skip
    loaded = load_protocol(path)
    if loaded.sha256 != manifest["protocol_sha256"]:
        raise _refuse(
            path,
            "the protocol changed since this session started (sha256 "
            f"{manifest['protocol_sha256'][:12]}… then, {loaded.sha256[:12]}… now); resume "
            "refuses: restore the original (a copy is in the session folder) or start a "
            "new session",
        )
    return loaded


def _require_same_rig(store: SessionStore, rig: LoadedRig) -> None:
    """The rig's content must be what the session ran with (its copy in the folder);
    comments and layout may differ, values may not."""
    then, _ = parse_file(Rig, store.rig_text, str(store.dir / "rig.yaml"))
    changed = rig_changes(then, rig.rig)
    if changed:
        listed = "; ".join(changed)
        raise _refuse(
            rig.path,
            f"the rig changed since this session started: {listed}; resume refuses: restore "
            f"the original (a copy is in {store.dir / 'rig.yaml'}) or start a new session",
        )


def rig_changes(then: Rig, now: Rig) -> list[str]:
    """``field: old -> new`` for every value that differs (dotted field paths)."""
    out: list[str] = []
    _diff(then.model_dump(mode="json"), now.model_dump(mode="json"), "", out)
    return out


def _diff(a: Any, b: Any, path: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            _diff(a.get(key), b.get(key), f"{path}.{key}" if path else str(key), out)
    elif a != b:
        out.append(f"{path}: {a!r} -> {b!r}")


def open_for_resume(session_dir: Path, store_class: type[SessionStore] = SessionStore) -> Resumable:
    """``store_class``: the store the session was created with, if not the plain one
    (a campaign session's journal-only store)."""
    if not (session_dir / "session.json").is_file():
        raise _refuse(session_dir, "not a session folder (no session.json)")
    check_resumable(session_dir)  # journal missing, damaged or not the files': exit 2
    store = store_class.open(session_dir)
    try:
        return _prepare(store)
    except BaseException:
        store.close()
        raise


def _prepare(store: SessionStore) -> Resumable:
    manifest = store.manifest
    mode_of(manifest, store.dir / "session.json")  # a mode this version cannot run is refused
    loaded = _protocol(store)
    rig = load_rig(Path(manifest["rig_path"]))
    if rig.rig.id != manifest["rig"]:
        raise _refuse(rig.path, f"rig is {rig.rig.id!r}, the session ran on {manifest['rig']!r}")
    _require_same_rig(store, rig)
    participant = Participant.model_validate(manifest["participant"])
    session = int(manifest.get("session_number", 1))  # format /2: the participant's session
    plan = plan_session(
        loaded.protocol, participant.id, participant.number, int(manifest["seed"]), session,
        measurements=participant.values(),  # participant.<name> values (format /2.1)
    )  # fmt: skip
    if "rehearsal_trials" in manifest:  # a rehearsal may run the first N trials only
        plan = replace(plan, trials=plan.trials[: int(manifest["rehearsal_trials"])])
    if plan.to_json()["trials"] != manifest["plan"]:
        raise _refuse(store.dir / "session.json", "the re-derived plan differs from the "
                      "session's plan; resume refuses")  # fmt: skip
    entries = store.entries()
    state = store.state()
    if state.ended:
        raise _refuse(store.dir, "this session is complete; there is nothing to resume")
    last_ns = max((int(e["time_ns"]) for e in entries), default=0)
    interrupted = None
    pending: list[dict[str, Any]] = []
    if state.in_progress is not None:
        ip = state.in_progress
        last_ns += 1
        pending.append(dict(
            event="trial_end", time_ns=last_ns, index=ip.index, attempt=ip.attempt,
            outcome=str(Outcome.INTERRUPTED), stop_reason=str(StopReason.INTERRUPTED),
            answered_by="engine", file=ip.file,
        ))  # fmt: skip
        interrupted = (ip.index, ip.attempt)
    last_ns += 1
    pending.append(dict(event="resume", time_ns=last_ns, interrupted=interrupted))
    after = replay([*entries, *pending])  # the state once committed; nothing written yet
    return Resumable(store, loaded, rig, participant, plan, after, last_ns, interrupted, pending)
