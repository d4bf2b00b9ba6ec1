"""Participant measures on disk: the journal entry and the /measures message agree, and
every message conforms to the topic's schema (no nulls: "" and 0 where none applies)."""

from __future__ import annotations

import json
from pathlib import Path

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.measures import ChoiceMeasure, NasaTlxMeasure, TextMeasure, items
from trialrunner.recording.measures import Asked, MeasuresLog, measures_files
from trialrunner.recording.reader import read_messages
from trialrunner.recording.store import SessionStore
from trialrunner.recording.topics import MEASURES, TOPICS

from .schema_check import errors


def test_measures_are_journaled_and_recorded_alike(tmp_path: Path) -> None:
    store = SessionStore.create(
        tmp_path, study_id="s", participant_id="SIM01", manifest={"format": "x"},
        protocol_text="p", rig_text="r",
    )  # fmt: skip
    clock = SimClock(wall_anchor_ns=1_700_000_000_000_000_000)
    log = MeasuresLog(store, clock, 2, {"session": {"number": "2"}})
    tlx = items("tlx", NasaTlxMeasure(type="nasa_tlx"))
    choice = items("felt", ChoiceMeasure.model_validate(
        {"type": "choice", "prompt": "Where?", "options": [
            {"key": "h", "value": "hand", "label": "hand"},
            {"key": "n", "value": "nowhere", "label": "nowhere"}]}))  # fmt: skip
    text = items("remarks", TextMeasure(type="text", prompt="Anything?"))
    log.record(tlx, [50, 55, 0, 100, 35, 20], Asked("b.after_block", "b"), "participant")
    log.record(choice, ["hand"], Asked("after_trial", "b", 4, 2), "simulator")
    log.record(text, ["fine"], Asked("session.after_session"), "participant")
    log.close()
    store.close()
    (path,) = measures_files(store.dir)
    assert path.name == "measures-1.mcap"
    messages = [(topic, m) for topic, _, m in read_messages(path) if topic == MEASURES]
    assert len(messages) == 8
    schema = TOPICS[MEASURES].json_schema
    assert all(errors(m, schema) == [] for _, m in messages)
    assert messages[6][1]["text"] == "hand" and messages[6][1]["index"] == 4
    assert messages[0][1]["session"] == 2 and messages[0][1]["item"] == "mental_demand"
    journal = [json.loads(x) for x in (store.dir / "journal.jsonl").read_text().splitlines()]
    assert [{k: v for k, v in e.items() if k not in ("event", "time_ns")} for e in journal] == [
        m for _, m in messages
    ]
    assert errors({**messages[7][1], "number": None}, schema)  # a null is not allowed
