"""The MCAP recorder: one file per trial attempt, written by its own thread.

Callers (the engine, sensor callbacks) only JSON-encode and append to a bounded
queue; a chunk close can stall for several milliseconds and an fsync for more, so
only the writer thread ever touches the ``mcap`` Writer or the file. Crash safety
comes from flushing: the open chunk is closed and written at least every
``flush_interval_s`` of session time *and* of wall time (so a kill loses at most
that much), and fsync'ed every ``flush_interval_s`` of wall time and on ``flush()``.
In simulated time (``wall_clock_chunks=False``) chunks close on session time only,
so the same inputs give a byte-identical file. There (``writer_thread=False``)
nothing real waits on the caller, so the caller writes: every few hundred
messages it drains the queue into the file itself, which spares a dry run the
handing of every message, and the interpreter lock, between two threads.

Failure is loud, never a silent drop: if the queue is full or the writer thread has
failed (disk full, no permission), ``write``/``flush``/``close`` raise
``RecorderError``, and the engine halts the robot. Counters (enqueued, written,
dropped) are written into the file at close as a ``/recorder`` message and a
``recorder_stats`` metadata record.

Messages are encoded with sorted keys and fixed separators, so the same data gives
the same bytes. An unknown value (None, NaN, infinity) is left out of the message,
never written as null (see ``topics.py``); a message on a Foxglove topic with one is
not written and counted as ``withheld``.
``log_time`` = ``publish_time`` = ``to_ns(t)`` on the session clock.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any

from mcap.writer import CompressionType

from trialrunner import __version__
from trialrunner.recording.base import Recorder, RecorderError
from trialrunner.recording.durable import fsync_dir
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.mcap_writer import ChunkWriter
from trialrunner.recording.provenance import recorder_metadata
from trialrunner.recording.reader import METADATA_CRCS, crc32_of_metadata
from trialrunner.recording.topics import RECORDER, WELL_KNOWN, known_values, topic_spec

_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}

# 256 KiB chunks: zstd closes one in ~2-4 ms on the writer thread, with the GIL released
# while libzstd compresses (lz4.frame keeps it: measured, a 4 MB chunk stalled other
# threads 24 ms against zstd's 5.6 ms), so zstd is the default. The one-second flush
# usually closes chunks earlier anyway.
DEFAULT_CHUNK_SIZE = 256 * 1024
# zstd's level: 1, which on the paper's streams is both smaller (0.96x) and cheaper
# (0.8x the CPU) than zstd's default 3 (bench/chunk_compression.py). Level 7 would be
# 0.86x the bytes for 4.4x the CPU, which the sensor threads would compete with
# (docs/recording.md, "Compression", has the force stop's figures at each level).
ZSTD_LEVEL = 1
_POLL_S = 0.005  # writer thread's idle wake-up; callers never signal per message
_WALL_CHECK_EVERY = 512  # messages between wall-clock looks inside a long batch
_INLINE_BATCH = 256  # messages a caller-side writer takes at a time (writer_thread=False)
_JOIN_TIMEOUT_S = 30.0
_START_TIMEOUT_S = 10.0  # header, metadata, attachments and the first fsync


@dataclass(frozen=True, slots=True)
class RecorderStats:
    enqueued: int
    written: int
    dropped: int
    withheld: int = 0  # Foxglove-topic messages with an unknown value: not written

    def to_dict(self) -> dict[str, int]:
        return {
            "enqueued": self.enqueued,
            "written": self.written,
            "dropped": self.dropped,
            "withheld": self.withheld,
        }


class McapRecorder(Recorder):
    """Record topics to ``path`` (created; an existing file is never overwritten).

    ``to_ns`` maps session time (s) to log time (ns): the session clock's ``to_ns``.
    ``metadata`` records and ``attachments`` (name, media type, bytes) are written
    first, with this recorder's own ``recorder`` record. ``queue_size`` bounds what
    may wait for the writer; ``flush_interval_s`` bounds what a kill loses.
    ``max_wait_s`` > 0 lets a producer wait for room (simulated time only) and
    ``wall_clock_chunks=False`` makes chunking depend on session time alone;
    ``writer_thread=False`` writes from the callers' threads instead of a thread of
    its own (simulated time only: a chunk close then stalls the caller);
    ``SessionStore.open_recorder`` sets all three from the clock.
    """

    def __init__(
        self,
        path: Path,
        *,
        to_ns: Callable[[float], int],
        metadata: Mapping[str, Mapping[str, str]],
        attachments: Sequence[tuple[str, str, bytes]] = (),
        queue_size: int = 65536,
        flush_interval_s: float = 1.0,
        compression: str = "zstd",
        compression_level: int = ZSTD_LEVEL,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        start_t: float = 0.0,
        max_wait_s: float = 0.0,
        wall_clock_chunks: bool = True,
        writer_thread: bool = True,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}")
        if queue_size < 1 or flush_interval_s <= 0:
            raise ValueError("queue_size must be ≥ 1 and flush_interval_s > 0")
        self.path = Path(path)
        self._to_ns = to_ns
        self._metadata = _checked_metadata(metadata)
        self._attachments = tuple(attachments)
        self._queue_size = queue_size
        # Back-pressure, for simulated time only: a producer that outruns the writer
        # waits (up to max_wait_s) for the queue to drain to a quarter. Live sessions
        # keep 0, so a sensor callback never waits on the disk.
        self._max_wait = max_wait_s
        # False in simulated time: chunks then close on session time only, so the same
        # inputs give the same file, byte for byte (the fsync stays on wall time).
        self._wall_clock_chunks = wall_clock_chunks
        self._high_water = queue_size if max_wait_s <= 0 else max(1, queue_size // 2)
        self._low_water = max(0, queue_size // 4)
        self._interval = flush_interval_s
        self._compression = compression
        self._level = compression_level
        self._chunk_size = chunk_size
        self._start_t = start_t

        self._queue: deque[tuple[str, float, bytes]] = deque()
        self._known_topics: set[str] = set()
        self._unavailable = False  # set once failed or closed: the one flag write() reads
        self._error: BaseException | None = None
        self._closed = False
        self._stop = False
        self._popped = 0  # writer thread only
        self._written = 0  # writer thread only: handed to the mcap Writer
        self._persisted = 0  # writer thread only: written and flushed to the OS
        self._dropped = 0  # under _lock
        self._withheld = 0  # under _lock
        self._lock = threading.Lock()
        self._flush_requested = 0
        self._flush_done = 0
        self._flush_cond = threading.Condition()
        self._started = threading.Event()
        self._last_t = start_t  # latest session time written (writer thread)
        # writer-side state, kept across drains (the writer thread's, or the callers'
        # under _inline_lock)
        self._channels: dict[str, list[int]] = {}  # topic -> [channel id, next sequence]
        self._next_log_flush: float | None = None
        self._next_wall_flush = 0.0
        self._inline: ChunkWriter | None = None
        self._inline_lock = threading.Lock()
        self._batch = max(1, min(_INLINE_BATCH, self._high_water))

        try:
            self._file: IO[bytes] = open(self.path, "xb")  # noqa: SIM115 - owned by the thread
        except OSError as exc:
            raise RecorderError(f"cannot create recording {self.path}: {exc}") from exc
        if not writer_thread:
            self._start_inline()
            return
        self._thread: threading.Thread | None = threading.Thread(
            target=self._run, name=f"mcap-writer:{self.path.name}", daemon=True
        )
        self._thread.start()
        if not self._started.wait(_START_TIMEOUT_S):
            self._unavailable = self._closed = self._stop = True
            raise RecorderError(f"cannot start recording {self.path}: the disk did not respond")
        if self._error is not None:
            self._thread.join()
            self._closed = True
            raise RecorderError(f"cannot start recording {self.path}: {self._error}")

    # -- caller side ------------------------------------------------------------------

    def write(self, topic: str, t: float, message: Mapping[str, Any]) -> None:
        if self._unavailable:
            self._count_drop()
            self._raise_unavailable()
        if topic not in self._known_topics:
            if topic_spec(topic) is None or topic == RECORDER:
                raise RecorderError(f"unknown topic {topic!r} (see recording/topics.py)")
            self._known_topics.add(topic)
        try:
            data = encode_message(message)
            if b"null" in data:  # rare: maybe an unknown value, which is left out
                cleaned, unknown = known_values(message)
                if unknown and topic in WELL_KNOWN:
                    with self._lock:
                        self._withheld += 1
                    return
                if unknown:
                    data = encode_message(cleaned)
        except (TypeError, ValueError, RecursionError) as exc:
            self._count_drop()
            raise RecorderError(f"message on {topic} is not JSON-encodable: {exc}") from exc
        queue = self._queue
        if self._inline is not None:
            queue.append((topic, t, data))
            if len(queue) >= self._batch:
                self._write_inline(self._wall_flush_due)
            return
        # Unlocked length check: with several producer threads the bound may be passed
        # by a few messages, never silently exceeded by more.
        if len(queue) >= self._high_water:
            self._wait_for_room()
        queue.append((topic, t, data))

    def flush(self, timeout_s: float = 10.0) -> None:
        """Block until everything written so far is in the file and fsync'ed."""
        if self._unavailable:
            self._raise_unavailable()
        if self._inline is not None:
            self._write_inline(self._sync)
            return
        with self._flush_cond:
            self._flush_requested += 1
            target = self._flush_requested
            done = self._flush_cond.wait_for(
                lambda: self._flush_done >= target or self._error is not None, timeout_s
            )
        if self._error is not None:
            self._raise_unavailable()
        if not done:
            raise RecorderError(f"recorder flush of {self.path} timed out after {timeout_s} s")

    def close(self) -> None:
        """Drain, write the counters, finish the file; idempotent.

        Raises ``RecorderError`` if the writer failed: the file is then torn (readable
        up to its last flush with ``reader.read_messages``, fixable with ``recover``).
        Dropped messages were each reported by the ``write`` that dropped them.
        """
        if self._closed:
            return
        self._closed = True
        if self._inline is not None:
            self._unavailable = True
            self._write_inline(self._finish)
            return
        self._unavailable = True
        self._stop = True
        assert self._thread is not None
        self._thread.join(_JOIN_TIMEOUT_S)
        if self._thread.is_alive():
            raise RecorderError(f"recorder for {self.path} did not finish in {_JOIN_TIMEOUT_S} s")
        if self._error is not None:
            raise RecorderError(f"recording to {self.path} failed: {self._error}")

    @property
    def stats(self) -> RecorderStats:
        """Enqueued = accepted by ``write``; written = in the file (after a failure: up
        to the last successful flush); dropped = refused by ``write`` or lost in a
        failure."""
        enqueued = self._popped + len(self._queue)
        if self._error is None:
            return RecorderStats(enqueued, self._written, self._dropped, self._withheld)
        lost = self._dropped + enqueued - self._persisted
        return RecorderStats(enqueued, self._persisted, lost, self._withheld)

    @property
    def failed(self) -> bool:
        return self._error is not None

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _wait_for_room(self) -> None:
        deadline = time.monotonic() + self._max_wait
        while len(self._queue) > self._low_water and time.monotonic() < deadline:
            if self._error is not None:
                break
            time.sleep(0.0005)  # hands the GIL to the writer thread
        if self._error is not None:
            self._count_drop()
            self._raise_unavailable()
        if len(self._queue) >= self._queue_size:
            self._count_drop()
            raise RecorderError(
                f"recorder queue full ({self._queue_size} messages): the disk cannot keep up"
            )

    def _count_drop(self) -> None:
        with self._lock:
            self._dropped += 1

    def _raise_unavailable(self) -> None:
        if self._error is not None:
            raise RecorderError(f"recording to {self.path} failed: {self._error}")
        raise RecorderError(f"recording {self.path} is closed")

    # -- writer thread ------------------------------------------------------------------

    def _run(self) -> None:
        try:
            writer = self._start_writer()
        except BaseException as exc:  # report any failure to the constructor
            self._fail(exc)
            self._started.set()
            return
        self._started.set()
        try:
            self._loop(writer)
            self._finish(writer)
        except BaseException as exc:  # disk full, no permission, a bad clock: surface it
            self._fail(exc)

    def _start_writer(self) -> ChunkWriter:
        # mcap's Writer, byte for byte, with a leaner per-message path (mcap_writer.py)
        writer = ChunkWriter(
            self._file,
            chunk_size=self._chunk_size,
            compression=_COMPRESSION[self._compression],
            compression_level=self._level,
            enable_data_crcs=True,  # DataEnd's CRC also covers metadata and indexes
        )
        writer.start(profile="", library=f"trialrunner/{__version__}")
        records = dict(self._metadata)
        records["recorder"] = {
                **recorder_metadata(),
                "compression": self._compression,
                **({"compression_level": str(self._level)} if self._compression == "zstd" else {}),
                "queue_size": str(self._queue_size),
                "flush_interval_s": repr(self._interval),
                "chunks_close_on": "session and wall time"
                if self._wall_clock_chunks
                else "session time",
        }  # fmt: skip
        for name, record in records.items():
            writer.add_metadata(name, record)
        # each record's own CRC: a damaged one is found and named, even in a torn file
        writer.add_metadata(
            METADATA_CRCS, {name: crc32_of_metadata(name, r) for name, r in records.items()}
        )
        log_time = self._to_ns(self._start_t)
        for name, media_type, data in self._attachments:
            # create_time: when the attached file was taken, i.e. when the session began
            writer.add_attachment(log_time, log_time, name, media_type, data)
        self._sync(writer)
        fsync_dir(self.path.parent)  # the new file's name survives a power cut too
        return writer

    def _loop(self, writer: ChunkWriter) -> None:
        queue = self._queue
        while True:
            stopping = self._stop  # read before draining: nothing is enqueued after close
            flush_target = self._flush_requested
            self._drain(writer)
            if flush_target > self._flush_done:
                self._sync(writer)
                with self._flush_cond:
                    self._flush_done = flush_target
                    self._flush_cond.notify_all()
            if stopping:
                return
            self._wall_flush_due(writer)
            if not queue:
                time.sleep(_POLL_S)

    def _drain(self, writer: ChunkWriter) -> None:
        """Everything queued into the file's open chunk, closing a chunk each interval
        of session time (and, in a long batch, looking at the wall clock)."""
        queue, pop, to_ns, add = self._queue, self._queue.popleft, self._to_ns, writer.add_message
        channels = self._channels
        interval = self._interval
        next_log_flush = self._next_log_flush
        n = 0
        last_t = self._last_t
        while queue:
            topic, t, data = pop()
            self._popped += 1
            channel = channels.get(topic)
            if channel is None:
                channel = channels[topic] = [self._register(writer, topic), 0]
            log_time = to_ns(t)
            if t > last_t:  # the latest, not the last: a message may come late
                last_t = t
            add(channel[0], log_time, data, log_time, channel[1])
            channel[1] += 1
            self._written += 1
            if next_log_flush is None:
                next_log_flush = t + interval
            elif t >= next_log_flush:
                # Close the chunk: a kill from now on loses less than an interval.
                writer.flush()
                self._persisted = self._written
                next_log_flush = t + interval
            n += 1
            if n % _WALL_CHECK_EVERY == 0:
                self._wall_flush_due(writer)
        self._next_log_flush = next_log_flush
        self._last_t = last_t

    def _wall_flush_due(self, writer: ChunkWriter) -> None:
        if time.monotonic() >= self._next_wall_flush:
            self._periodic(writer)
            self._next_wall_flush = time.monotonic() + self._interval

    # -- the callers' writer (writer_thread=False) -------------------------------------

    def _start_inline(self) -> None:
        try:
            writer = self._start_writer()
        except BaseException as exc:
            self._fail(exc)
            self._unavailable = self._closed = self._stop = True
            if not isinstance(exc, Exception):
                raise  # Ctrl-C: the torn file stays, as after a kill
            raise RecorderError(f"cannot start recording {self.path}: {exc}") from exc
        self._thread = None
        self._inline = writer
        self._started.set()

    def _write_inline(self, then: Callable[[ChunkWriter], None]) -> None:
        """Drain the queue into the file, then ``then`` (a wall-clock check, a flush,
        the finish), as the writer thread would, failing the same way."""
        writer = self._inline
        assert writer is not None
        # callers may be several threads (a console's too)
        with self._inline_lock, _ctrl_c_deferred():
            if self._error is not None:
                self._raise_unavailable()
            try:
                self._drain(writer)
                then(writer)
            except Exception as exc:  # disk full, no permission
                self._fail(exc)
                self._raise_unavailable()

    def _register(self, writer: ChunkWriter, topic: str) -> int:
        spec = topic_spec(topic)
        assert spec is not None  # write() checked it
        schema_id = writer.register_schema(
            spec.schema_name, "jsonschema", encode_message(spec.json_schema)
        )
        return int(writer.register_channel(topic, "json", schema_id))

    def _periodic(self, writer: ChunkWriter) -> None:
        """The wall-clock flush: close the chunk and fsync, or (chunking on session time
        only, for byte-identical files in simulated time) fsync what is written."""
        if self._wall_clock_chunks:
            self._sync(writer)
        else:
            self._file.flush()
            os.fsync(self._file.fileno())

    def _sync(self, writer: ChunkWriter) -> None:
        writer.flush()
        self._persisted = self._written
        os.fsync(self._file.fileno())
        self._next_wall_flush = time.monotonic() + self._interval  # just synced

    def _finish(self, writer: ChunkWriter) -> None:
        with self._lock:  # a write racing close() is counted, not lost silently
            self._dropped += len(self._queue)
            self._queue.clear()
        stats = self.stats.to_dict()
        channel = self._register(writer, RECORDER)
        log_time = self._to_ns(self._last_t)
        writer.add_message(channel, log_time, encode_message(stats), log_time, 0)
        writer.add_metadata("recorder_stats", {k: str(v) for k, v in stats.items()})
        writer.finish()
        self._file.flush()
        os.fsync(self._file.fileno())
        self._file.close()

    def _fail(self, exc: BaseException) -> None:
        self._error = exc
        self._unavailable = True
        with self._flush_cond:
            self._flush_cond.notify_all()
        # The buffered tail cannot be written either; the file stays torn (but readable).
        with contextlib.suppress(OSError):
            self._file.close()


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """Ctrl-C waits until the file is whole again. Where the callers write the file,
    a KeyboardInterrupt raised inside a chunk close or a message's records would leave
    them half written; so on the main thread, under Python's own Ctrl-C handler, the
    interrupt is raised when the drain is done (a console's handlers never raise)."""
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    caught: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        raise KeyboardInterrupt


def _checked_metadata(metadata: Mapping[str, Mapping[str, str]]) -> dict[str, dict[str, str]]:
    checked: dict[str, dict[str, str]] = {}
    for name, record in metadata.items():
        if not all(isinstance(k, str) and isinstance(v, str) for k, v in record.items()):
            raise TypeError(f"metadata record {name!r} must map str to str")
        checked[name] = dict(record)
    return checked
