"""Participant measures reach the record taps (so the LSL marker stream carries them)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from trialrunner.clock import SimClock
from trialrunner.inputs.protocol.measures import TextMeasure, items
from trialrunner.live.lsl_outlets import marker_for
from trialrunner.recording.base import Taps
from trialrunner.recording.measures import Asked, MeasuresLog, measures_files
from trialrunner.recording.reader import read_messages
from trialrunner.recording.store import SessionStore
from trialrunner.recording.topics import MEASURES


def test_every_recorded_measure_is_shown_to_the_taps(tmp_path: Path) -> None:
    store = SessionStore.create(
        tmp_path, study_id="s", participant_id="SIM01", manifest={"format": "x"},
        protocol_text="p", rig_text="r",
    )  # fmt: skip
    seen: list[tuple[str, float, dict[str, Any]]] = []

    def tap(topic: str, t: float, message: Mapping[str, Any]) -> None:
        seen.append((topic, t, dict(message)))

    clock = SimClock(wall_anchor_ns=1_700_000_000_000_000_000)
    log = MeasuresLog(store, clock, 1, {"session": {"number": "1"}}, taps=Taps([tap]))
    text = items("remarks", TextMeasure(type="text", prompt="Anything?"))
    log.record(text, ["fine"], Asked("after_trial", "b", 2, 1), "participant")
    log.close()
    store.close()
    (path,) = measures_files(store.dir)
    recorded = [m for topic, _, m in read_messages(path) if topic == MEASURES]
    tapped = [m for topic, _, m in seen if topic == MEASURES]
    assert tapped == recorded and len(recorded) == 1
    marker = marker_for(MEASURES, seen[0][1], seen[0][2])
    assert marker is not None and marker["event"] == "measure"
    assert marker["measure"]["text"] == "fine" and marker["measure"]["index"] == 2
