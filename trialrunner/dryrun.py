"""Dry runs: whole sessions for simulated participants on the simulated rig.

The same session, engine, safety monitor and recorder as a live session; only the
devices (simulated, on ``rigs/sim.yaml``'s backends) and the clock (discrete-event,
as fast as the CPU allows, or ``pace`` × real time) differ. Deterministic for a
seed: the plan seed and the simulated participant come from (seed, number).
"""

from __future__ import annotations

import hashlib
import json
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import SimClock
from trialrunner.devices.registry import backend_class
from trialrunner.engine import Engine, EngineConfig, Scene
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.params import CM, SafetyLimits
from trialrunner.protocol.loader import LoadedProtocol, LoadedRig, load_protocol, load_rig
from trialrunner.protocol.plan import PlannedTrial, plan_session
from trialrunner.recording.store import SessionStore
from trialrunner.safety import SafetyMonitor
from trialrunner.session import Session, software_metadata
from trialrunner.sim.devices import SimContext
from trialrunner.sim.participants import SimParticipant, sample_participant
from trialrunner.sim.world import SimWorld

WALL_ANCHOR_NS = 1_700_000_000_000_000_000  # fixed epoch anchor: same seed, same bytes


def derive_seed(seed: int, *parts: object) -> int:
    text = ":".join(str(p) for p in (seed, *parts))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big")


class SimScene(Scene):
    """The simulated world sets each trial's scene and knows what really happened."""

    def __init__(self, world: SimWorld, seed: int) -> None:
        self.world = world
        self.seed = seed

    def begin_trial(self, trial: PlannedTrial, attempt: int) -> None:
        self.world.begin_trial(trial, derive_seed(self.seed, trial.index, attempt))

    def end_trial(self) -> str | None:
        outcome: str = self.world.end_trial().outcome
        return outcome

    def truth(self) -> dict[str, Any] | None:
        return self.world.truth()


@dataclass(frozen=True, slots=True)
class DryRunJob:
    protocol: Path
    rig: Path
    out: Path
    number: int
    seed: int
    pace: float | None = None


def run_participant(job: DryRunJob) -> Path:
    """One simulated participant's whole session; returns the session folder."""
    loaded = load_protocol(job.protocol)
    rig = load_rig(job.rig)
    sim = sample_participant(job.number, derive_seed(job.seed, "participant", job.number))
    return _run(loaded, rig, sim, job)


def _run(loaded: LoadedProtocol, rig: LoadedRig, sim: SimParticipant, job: DryRunJob) -> Path:
    protocol = loaded.protocol
    participant = sim.entry
    plan_seed = derive_seed(job.seed, "plan", job.number)
    plan = plan_session(protocol, participant.id, participant.number, plan_seed)
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS, pace=job.pace)
    world = SimWorld(
        clock, sim, rig.rig.workcell, derive_seed(job.seed, "world", job.number),
        garments=dict(protocol.garments), clothing=dict(protocol.clothing),
    )  # fmt: skip
    context = SimContext(clock, world)
    manifest = {
        "format": "trialrunner.session/1",
        "study": protocol.study.id,
        "protocol_sha256": loaded.sha256,
        "protocol_path": str(job.protocol),
        "rig": rig.rig.id,
        "rig_path": str(job.rig),
        "participant": participant.model_dump(mode="json"),
        "seed": plan_seed,
        "dry_run": True,
        "sim_seed": job.seed,
        "software": software_metadata(),
        "plan": plan.to_json()["trials"],
    }
    store = SessionStore.create(
        job.out, study_id=protocol.study.id, participant_id=participant.id,
        manifest=manifest, protocol_text=loaded.text, rig_text=rig.text,
    )  # fmt: skip
    store.journal.append("session_start", clock.to_ns(0.0), participant=participant.id,
                         seed=plan_seed, dry_run=True)  # fmt: skip
    with ExitStack() as stack:
        devices = []
        for role, spec in (
            ("robot", rig.rig.robot),
            ("capacitive", rig.rig.capacitive),
            ("force_torque", rig.rig.force_torque),
        ):
            device = backend_class(role, spec.driver)(f"{role}", dict(spec.params), context)
            stack.enter_context(device)
            devices.append(device)
        robot, capacitive, force_torque = devices
        limits = SafetyLimits.from_spec(protocol.safety)
        monitor = SafetyMonitor(
            robot, limits, clock, max_speed_m_s=rig.rig.limits.max_speed_cm_s * CM
        )
        scene = SimScene(world, job.seed)
        config = EngineConfig(workcell=rig.rig.workcell,
                              max_speed_m_s=rig.rig.limits.max_speed_cm_s * CM,
                              calibration=rig.rig.calibration)  # fmt: skip
        engine = Engine(clock, robot, capacitive, force_torque, monitor, config, scene,
                        GroundTruthOutcomes())  # fmt: skip
        meta = _metadata(loaded, rig, plan_seed)
        meta["participant"] = {"id": participant.id, "number": str(participant.number)}
        session = Session(store, engine, plan, participant, meta)
        session.run()
    return store.dir


def _metadata(loaded: LoadedProtocol, rig: LoadedRig, seed: int) -> dict[str, dict[str, str]]:
    p = loaded.protocol
    cal = rig.rig.calibration
    model = cal if cal is not None else p.sensor_model
    return {
        "protocol": {"sha256": loaded.sha256, "study": p.study.id, "version": p.study.version,
                     "title": p.study.title},
        "rig": {"id": rig.rig.id, "simulated": str(rig.rig.simulated).lower(),
                "robot": rig.rig.robot.driver, "capacitive": rig.rig.capacitive.driver,
                "force_torque": rig.rig.force_torque.driver},
        "calibration": {k: json.dumps(v) for k, v in model.model_dump(mode="json").items()},
        "session": {"seed": str(seed), "dry_run": "true"},
        "software": software_metadata(),
    }  # fmt: skip
