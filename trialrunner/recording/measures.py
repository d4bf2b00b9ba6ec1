"""Participant measures on disk: one ``measure`` journal entry per answered item (the
record of truth, durable at once) and the same answers on ``/measures`` in the
session folder's ``measures-<n>.mcap`` (one file per run of the session: a resumed
session adds the next number), so a viewer or an MCAP reader sees them next to the
trials' recordings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from trialrunner.clock import Clock
from trialrunner.inputs.protocol.measures import Item
from trialrunner.recording.base import Recorder, TappedRecorder, Taps
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.store import SessionStore
from trialrunner.recording.topics import MEASURES

Value = float | str


@dataclass(frozen=True, slots=True)
class Asked:
    """Where a measure is asked: the step, and the trial it follows (0 if none)."""

    step: str
    block: str = ""
    index: int = 0
    attempt: int = 0
    late: bool = False  # asked after the fact (a Ctrl-C cut it off): the screen says so


def measures_files(session_dir: Path) -> list[Path]:
    return sorted(session_dir.glob("measures-*.mcap"), key=lambda p: int(p.stem.split("-")[1]))


class MeasuresLog:
    def __init__(
        self,
        store: SessionStore,
        clock: Clock,
        session: int,
        metadata: dict[str, dict[str, str]],
        taps: Taps | None = None,
    ) -> None:
        self.store = store
        self.clock = clock
        self.session = session
        self.metadata = metadata
        self.taps = taps  # the session's record taps see every measure recorded
        self._recorder: Recorder | None = None

    def record(
        self, items: Sequence[Item], values: Sequence[Value], asked: Asked, answered_by: str
    ) -> list[dict[str, Any]]:
        """Journal and record one answer per item; returns the messages written."""
        out = []
        for item, value in zip(items, values, strict=True):
            msg = self.message(item, value, asked, answered_by)
            now = self.clock.now()
            self.store.journal.append("measure", time_ns=self.clock.to_ns(now), **msg)
            self._mcap().write(MEASURES, now, msg)
            out.append(msg)
        return out

    def message(self, item: Item, value: Value, asked: Asked, answered_by: str) -> dict[str, Any]:
        numeric = not isinstance(value, str)
        return {
            "session": self.session,
            "block": asked.block,
            "index": asked.index,
            "attempt": asked.attempt,
            "step": asked.step,
            "measure": item.measure,
            "item": item.item,
            "item_type": item.kind,
            "value_kind": "number" if numeric else "text",
            "number": float(value) if numeric else 0.0,
            "text": "" if numeric else str(value),
            "answered_by": answered_by,
        }

    def _mcap(self) -> Recorder:
        if self._recorder is None:
            n = len(measures_files(self.store.dir)) + 1
            recorder: Recorder = McapRecorder(
                self.store.dir / f"measures-{n}.mcap",
                to_ns=self.clock.to_ns,
                metadata=self.metadata,
                start_t=self.clock.now(),
                wall_clock_chunks=False,
            )
            if self.taps:
                recorder = TappedRecorder(recorder, self.taps)
            self._recorder = recorder
        return self._recorder

    def close(self) -> None:
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None
