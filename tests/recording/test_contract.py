"""The topic contract holds for what the real engine records.

One dry-run attempt per kind of trial (practice, trial, demo, calibration) runs on
the real engine and simulated devices into the session store's real recorder.
Every message in the file (the first 500 per topic, then every 10th) conforms to
the JSON Schema stored with its channel, every topic is one of the contract's, and
the file passes the stock reader's CRC checks. In simulated time the same attempt
gives the same file, byte for byte.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from trialrunner.clock import SimClock
from trialrunner.engine.scene import GroundTruthOutcomes
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.recording import topics
from trialrunner.recording.store import SessionStore
from trialrunner.session.assembly import build_runtime
from trialrunner.sim.devices import SimContext
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import WALL_ANCHOR_NS, sim_participant

from .schema_check import errors

REPO = Path(__file__).resolve().parents[2]
PROTOCOL = load_protocol(REPO / "protocols" / "smoke.yaml")
RIG = load_rig(REPO / "rigs" / "sim.yaml")
SIM = sim_participant(0, 2)
PLAN = plan_session(PROTOCOL.protocol, SIM.entry.id, SIM.entry.number, seed=11)
KINDS = sorted({t.kind for t in PLAN.trials})


def _record_attempt(trial: PlannedTrial, folder: Path) -> Path:
    """One attempt on the real engine and simulated rig, recorded as a session would."""
    clock = SimClock(wall_anchor_ns=WALL_ANCHOR_NS)
    world = sim_world(clock, PROTOCOL, RIG.rig.workcell, SIM, 0)
    context = SimContext(clock, world)
    store = SessionStore.create(
        folder,
        study_id="smoke",
        participant_id=SIM.entry.id,
        manifest={},
        protocol_text=PROTOCOL.text,
        rig_text=RIG.text,
    )
    scene = SimScene(world, 0)
    with (
        store,
        build_runtime(PROTOCOL, RIG, clock, scene, GroundTruthOutcomes(), context) as rt,
        store.open_recorder(trial.index, 1, clock, {"trial": {"index": str(trial.index)}}) as rec,
    ):
        rt.engine.run_attempt(trial, 1, SIM.entry, rec)
    assert rec.stats.dropped == 0
    return rec.path


@pytest.mark.parametrize("kind", KINDS)
def test_every_recorded_message_conforms_to_its_channel_schema(tmp_path: Path, kind: str) -> None:
    trial = next(t for t in PLAN.trials if t.kind == kind)
    path = _record_attempt(trial, tmp_path)

    seen: dict[str, int] = {}
    schemas: dict[int, dict[str, Any]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            assert schema is not None and schema.encoding == "jsonschema"
            spec = topics.topic_spec(channel.topic)
            assert spec is not None, channel.topic
            assert schema.name == spec.schema_name
            n = seen[channel.topic] = seen.get(channel.topic, 0) + 1
            # Every message of the first 500 per topic, then every 10th (time budget).
            if n <= 500 or n % 10 == 0:
                if schema.id not in schemas:
                    schemas[schema.id] = json.loads(schema.data)
                problems = errors(json.loads(message.data), schemas[schema.id])
                assert problems == [], (channel.topic, problems[:3])
    # The streams every attempt records, whatever its kind.
    for topic in (topics.CAPACITANCE, topics.FT, topics.EE_POSE, topics.TRIAL):
        assert seen.get(topic, 0) > 0, topic
    assert seen[topics.TRIAL] == 2  # start and end markers


def test_a_dry_run_attempt_recorded_twice_is_the_same_file_byte_for_byte(tmp_path: Path) -> None:
    trial = next(t for t in PLAN.trials if t.kind == "practice")
    first = _record_attempt(trial, tmp_path / "a").read_bytes()
    second = _record_attempt(trial, tmp_path / "b").read_bytes()
    assert first == second
