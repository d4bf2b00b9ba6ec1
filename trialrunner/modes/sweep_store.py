"""A sweep session's store: each attempt analysed in memory as it is recorded.

Each attempt's recorder tees what the engine writes into memory (the topics the
analysis reads); when the attempt closes, the messages become a ``Recording`` handed
to ``SweepStore.on_recording``. With ``keep_files`` (``record: full``) the usual MCAP
files are written too; otherwise nothing is encoded to MCAP (the journal still is).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from trialrunner.analysis.read import Recording
from trialrunner.analysis.summary import LAZY, TOPICS
from trialrunner.clock import Clock
from trialrunner.recording.base import NullRecorder, Recorder
from trialrunner.recording.store import SessionStore

ANALYSED = frozenset((*TOPICS, *LAZY))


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
