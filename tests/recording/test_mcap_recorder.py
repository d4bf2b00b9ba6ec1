"""McapRecorder: round trip through the stock mcap reader, determinism, failures."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from trialrunner import __version__
from trialrunner.recording import topics
from trialrunner.recording.base import RecorderError
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.mcap_recorder import McapRecorder
from trialrunner.recording.reader import file_info, read_messages
from trialrunner.recording.topics import LogLevel, log_message, pose_in_frame

from .schema_check import errors

ANCHOR_NS = 1_700_000_000_000_000_000
METADATA = {
    "protocol": {"sha256": "ab" * 32, "study": "erickson2018-dressing", "version": "1.0.0"},
    "participant": {"id": "P07", "number": "7"},
    "session": {"seed": "42", "dry_run": "true"},
}
ATTACHMENTS = [("protocol.yaml", "application/yaml", b"study:\n  id: demo\n")]


def wait_until(condition: Callable[[], bool], timeout_s: float = 10.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "condition not reached"
        time.sleep(0.005)


def to_ns(t: float) -> int:
    return ANCHOR_NS + round(t * 1e9)


def known(message: dict[str, Any]) -> dict[str, Any]:
    return topics.known_values(message)[0]  # type: ignore[no-any-return]


def trial_messages(n: int = 300) -> list[tuple[str, float, dict[str, Any]]]:
    """A small trial: markers, 100 Hz sensors, 10 Hz control, an event."""
    out: list[tuple[str, float, dict[str, Any]]] = [
        (
            topics.TRIAL,
            0.0,
            {
                "marker": "start",
                "index": 1,
                "attempt": 1,
                "spec": {"a": 1},
                "outcome": None,
                "stop_reason": None,
                "answered_by": None,
            },
        ),
    ]
    for i in range(n):
        t = i / 100
        wrench = {"fx": 0.01 * i, "fy": 0.0, "fz": -0.5, "tx": 0, "ty": 0, "tz": 0}
        raw = {**wrench, "fz": -6.5}
        out.append((topics.FT, t, {**wrench, "raw": raw, "status": 0, "sequence": i}))
        out.append(
            (
                topics.CAPACITANCE,
                t,
                {
                    "raw_counts": 640 - i % 50,
                    "baseline_counts": 640.0,
                    "delta_c": float(i % 50),
                    "distance_m": 0.05,
                },
            )
        )
        out.append((topics.EE_POSE, t, pose_in_frame(to_ns(t), 0.4 + i * 1e-4, 0, 0.2, 0, 0, 0, 1)))
        if i % 10 == 0:
            out.append(
                (
                    topics.COMMAND,
                    t,
                    {"x": 0.4, "y": 0.0, "z": 0.2, "source": "controller", "clamped": False},
                )
            )
            out.append((topics.SIM_TRUTH, t, {"true_distance_m": 0.05, "garment": "gown"}))
    out.append((topics.EVENTS, 1.5, log_message(to_ns(1.5), LogLevel.INFO, "contact.start", "c")))
    return out


def record(
    path: Path, messages: list[tuple[str, float, dict[str, Any]]], **kw: Any
) -> McapRecorder:
    with McapRecorder(path, to_ns=to_ns, metadata=METADATA, attachments=ATTACHMENTS, **kw) as rec:
        for topic, t, message in messages:
            rec.write(topic, t, message)
    return rec


def stock_read(path: Path) -> list[tuple[str, str, int, bytes]]:
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        return [
            (channel.topic, schema.name if schema else "", message.log_time, message.data)
            for schema, channel, message in reader.iter_messages(log_time_order=False)
        ]


def test_round_trip_through_the_stock_reader(tmp_path: Path) -> None:
    messages = trial_messages()
    path = tmp_path / "trial-001-a1.mcap"
    rec = record(path, messages)
    assert rec.stats.to_dict() == {
        "enqueued": len(messages),
        "written": len(messages),
        "dropped": 0,
        "withheld": 0,
    }

    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}
        assert {c.message_encoding for c in summary.channels.values()} == {"json"}
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        attachments = [(a.name, a.media_type, a.data) for a in reader.iter_attachments()]
        decoded = [
            (channel.topic, message.log_time, json.loads(message.data), schema)
            for schema, channel, message in reader.iter_messages(log_time_order=False)
        ]
    assert attachments == ATTACHMENTS
    for name, record_ in METADATA.items():
        assert metadata[name] == record_
    assert metadata["recorder"]["version"] == __version__
    assert metadata["recorder"]["git_revision"]  # a revision or "unknown", never empty
    assert metadata["recorder_stats"] == {
        "enqueued": str(len(messages)),
        "written": str(len(messages)),
        "dropped": "0",
        "withheld": "0",
    }

    *body, stats = decoded
    # None (an outcome not known at the start marker) is left out, never null
    assert [(t, ts, m) for t, ts, m, _ in body] == [(t, to_ns(s), known(m)) for t, s, m in messages]
    assert stats[0] == topics.RECORDER and stats[2]["written"] == len(messages)
    for topic, _, message, schema in decoded:
        assert schema.name == topics.topic_spec(topic).schema_name
        assert errors(message, json.loads(schema.data)) == [], topic


def test_same_inputs_give_byte_identical_message_data(tmp_path: Path) -> None:
    messages = trial_messages()
    record(tmp_path / "a.mcap", messages)
    # Different flush cadence and compression: chunking differs, message bytes must not.
    record(tmp_path / "b.mcap", messages, flush_interval_s=0.05, compression="lz4")
    a, b = stock_read(tmp_path / "a.mcap"), stock_read(tmp_path / "b.mcap")
    assert a == b
    # Keys are encoded sorted, so construction order does not change the bytes either.
    reordered = [(t, s, dict(reversed(list(m.items())))) for t, s, m in messages]
    record(tmp_path / "c.mcap", reordered)
    assert stock_read(tmp_path / "c.mcap") == a


def test_unknown_topic_and_unencodable_messages_are_refused(tmp_path: Path) -> None:
    with McapRecorder(tmp_path / "x.mcap", to_ns=to_ns, metadata={}) as rec:
        with pytest.raises(RecorderError, match="unknown topic"):
            rec.write("/force", 0.0, {"fx": 1.0})
        with pytest.raises(RecorderError, match="unknown topic"):
            rec.write(topics.RECORDER, 0.0, {"enqueued": 1, "written": 1, "dropped": 0})
        with pytest.raises(RecorderError, match="not JSON"):
            rec.write(topics.FT, 0.0, {"fx": object()})
        with pytest.raises(RecorderError, match="not JSON"):
            rec.write(topics.FT, 0.0, {1j: 0.0})
        rec.write("/sim/arm", 0.0, {"arm_z_m": 0.1})
    assert rec.stats.dropped == 2  # the two unencodable ones; unknown topics are bugs
    assert [t for t, _, _ in read_messages(tmp_path / "x.mcap")] == ["/sim/arm", topics.RECORDER]


def test_unknown_values_are_left_out_and_an_unknown_pose_is_not_published(
    tmp_path: Path,
) -> None:
    nan, inf = float("nan"), float("inf")
    with McapRecorder(tmp_path / "x.mcap", to_ns=to_ns, metadata={}) as rec:
        rec.write("/sim/truth", 0.0, {"arm_height_m": nan, "distance_m": 0.05})
        rec.write(
            topics.CONTROLLER,
            0.0,
            {
                "d_desired_m": 0.05,
                "d_measured_m": None,
                "error_m": None,
                "dz_m": 0.0,
                "x_m": 0.0,
                "z_m": 0.0,
            },
        )
        rec.write(topics.EE_POSE, 0.0, pose_in_frame(0, nan, -inf, inf, 0, 0, 0, 1))
        rec.write(topics.EE_POSE, 0.1, pose_in_frame(0, 1.0, 2.0, 3.0, 0, 0, 0, 1))
    assert rec.stats.dropped == 0 and rec.stats.withheld == 1
    data = (tmp_path / "x.mcap").read_bytes()
    (_, _, truth), (_, _, step), (_, _, pose), (_, _, stats) = read_messages(tmp_path / "x.mcap")
    assert truth == {"distance_m": 0.05}
    assert step == {"d_desired_m": 0.05, "dz_m": 0.0, "x_m": 0.0, "z_m": 0.0}
    assert pose["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": 3.0}  # the known one only
    assert stats["withheld"] == 1
    assert b"null" not in data


def test_close_is_idempotent_and_writing_after_close_raises(tmp_path: Path) -> None:
    rec = McapRecorder(tmp_path / "x.mcap", to_ns=to_ns, metadata={})
    rec.write(topics.FT, 0.0, {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0})
    rec.close()
    rec.close()
    with pytest.raises(RecorderError, match="closed"):
        rec.write(topics.FT, 0.1, {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0})
    with pytest.raises(RecorderError, match="closed"):
        rec.flush()


def test_an_existing_recording_is_never_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "trial-001-a1.mcap"
    record(path, trial_messages(10))
    before = path.read_bytes()
    with pytest.raises(RecorderError, match="cannot create"):
        McapRecorder(path, to_ns=to_ns, metadata={})
    assert path.read_bytes() == before


def test_a_full_queue_raises_and_is_counted_never_silently_dropped(tmp_path: Path) -> None:
    release = threading.Event()

    def stalled_to_ns(t: float) -> int:
        # The writer thread converts times, so blocking here stalls it like a hung disk.
        if t > 0:
            release.wait(10)
        return to_ns(t)

    rec = McapRecorder(tmp_path / "x.mcap", to_ns=stalled_to_ns, metadata={}, queue_size=8)
    sample = {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0}
    accepted = 0
    with pytest.raises(RecorderError, match="queue full"):
        for i in range(1, 100):
            rec.write(topics.FT, i * 0.01, sample)
            accepted += 1
    assert 8 <= accepted <= 9  # the one the writer holds plus a full queue
    release.set()
    rec.close()
    assert rec.stats.to_dict() == {
        "enqueued": accepted, "written": accepted, "dropped": 1, "withheld": 0
    }  # fmt: skip
    info = file_info(tmp_path / "x.mcap")
    assert info["streams"][topics.FT]["count"] == accepted
    assert info["metadata"]["recorder_stats"]["dropped"] == "1"


def test_flush_puts_everything_on_disk_before_returning(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    messages = trial_messages(50)
    with McapRecorder(path, to_ns=to_ns, metadata={}, flush_interval_s=3600) as rec:
        for topic, t, message in messages:
            rec.write(topic, t, message)
        rec.flush()
        # The file has no footer yet; what a kill would leave now holds every message.
        assert file_info(path)["torn"]
        on_disk = [(t, m) for t, _, m in read_messages(path)]
        assert on_disk == [(t, known(m)) for t, _, m in messages]


def test_the_open_chunk_spans_at_most_the_flush_interval_of_session_time(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    sample = {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0}
    with McapRecorder(path, to_ns=to_ns, metadata={}, flush_interval_s=1.0) as rec:
        for i in range(501):  # 5 s of session time at 100 Hz, written in a blink
            rec.write(topics.FT, i / 100, sample)
        wait_until(lambda: rec.stats.written == 501)
        last_on_disk = max(ns for _, ns, _ in read_messages(path))
    assert (to_ns(5.0) - last_on_disk) / 1e9 <= 1.0


def test_encoding_is_canonical_json_that_reads_back_exactly() -> None:
    messages: list[Any] = [
        {"b": 1, "a": [1.5, None, True, "ü"], "c": {"z": -0.0, "y": 1e-300, "x": 3e-05}},
        pose_in_frame(to_ns(1.25), 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 1.0),
        {"text": 'quote " and \\ and \n'},
    ]
    for message in messages:
        data = encode_message(message)
        assert json.loads(data) == message  # every float reads back as itself
        reordered = dict(reversed(list(message.items())))
        assert encode_message(reordered) == data  # keys sorted: same data, same bytes
        # what the standard library writes, up to its exponent for small floats
        expected = json.dumps(message, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
        assert data.decode() == expected.replace("3e-05", "0.00003")
    assert encode_message({"x": float("nan"), "y": float("inf")}) == b'{"x":null,"y":null}'


def test_a_cyclic_message_is_refused(tmp_path: Path) -> None:
    cyclic: dict[str, Any] = {}
    cyclic["self"] = cyclic
    with (
        McapRecorder(tmp_path / "x.mcap", to_ns=to_ns, metadata={}) as rec,
        pytest.raises(RecorderError, match="not JSON"),
    ):
        rec.write("/sim/x", 0.0, cyclic)


def test_a_stalled_session_clock_is_still_flushed_on_wall_time(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    sample = {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0}
    with McapRecorder(path, to_ns=to_ns, metadata={}, flush_interval_s=0.1) as rec:
        for _ in range(10):  # session time stands still: only the wall clock flushes
            rec.write(topics.FT, 0.0, sample)
        wait_until(lambda: file_info(path)["messages"] == 10)
        assert file_info(path)["torn"]


@pytest.mark.parametrize("writer_thread", [True, False], ids=["writer-thread", "caller-writes"])
def test_producers_on_several_threads_lose_nothing(tmp_path: Path, writer_thread: bool) -> None:
    path = tmp_path / "x.mcap"
    per_thread, threads = 5000, 4

    def produce(rec: McapRecorder, k: int) -> None:
        for i in range(per_thread):
            rec.write("/sim/producer", i * 1e-3, {"thread": k, "i": i})

    options = {"max_wait_s": 10} if writer_thread else {"writer_thread": False}
    with McapRecorder(path, to_ns=to_ns, metadata={}, **options) as rec:  # type: ignore[arg-type]
        workers = [threading.Thread(target=produce, args=(rec, k)) for k in range(threads)]
        for w in workers:
            w.start()
        for w in workers:
            w.join()
    assert rec.stats.to_dict() == {
        "enqueued": per_thread * threads,
        "written": per_thread * threads,
        "dropped": 0,
        "withheld": 0,
    }
    with open(path, "rb") as f:
        records = [(json.loads(m.data), m.sequence) for _, _, m in make_reader(f).iter_messages(
            topics=["/sim/producer"], log_time_order=False)]  # fmt: skip
    seen = {(m["thread"], m["i"]) for m, _ in records}
    assert len(seen) == per_thread * threads
    assert sorted(seq for _, seq in records) == list(range(per_thread * threads))


def test_in_simulated_time_the_same_inputs_give_the_same_file(tmp_path: Path) -> None:
    messages = trial_messages(200)

    def recording(path: Path, pause_s: float) -> bytes:
        with McapRecorder(
            path,
            to_ns=to_ns,
            metadata=METADATA,
            attachments=ATTACHMENTS,
            flush_interval_s=0.05,
            wall_clock_chunks=False,
        ) as rec:
            for k, (topic, t, message) in enumerate(messages):
                rec.write(topic, t, message)
                if k == len(messages) // 2:
                    time.sleep(pause_s)  # wall time passes; session time does not
        return path.read_bytes()

    assert recording(tmp_path / "a.mcap", 0.0) == recording(tmp_path / "b.mcap", 0.3)


def test_the_callers_writing_give_the_writer_thread_s_file_byte_for_byte(tmp_path: Path) -> None:
    messages = trial_messages(2000)  # 20 s of session time: many chunks

    def recording(path: Path, writer_thread: bool) -> McapRecorder:
        rec = McapRecorder(path, to_ns=to_ns, metadata=METADATA, attachments=ATTACHMENTS,
                           wall_clock_chunks=False, writer_thread=writer_thread)  # fmt: skip
        for topic, t, message in messages:
            rec.write(topic, t, message)
        return rec

    threaded = recording(tmp_path / "a.mcap", True)
    threaded.flush()
    threaded.close()
    inline = recording(tmp_path / "inline-only.mcap", False)
    # no writer thread of its own (another test's recorder may still be ending)
    assert not any(t.name == "mcap-writer:inline-only.mcap" for t in threading.enumerate())
    # each chunk closed as its second of session time ended, by the caller
    assert file_info(tmp_path / "inline-only.mcap")["messages"] > len(messages) * 0.8
    inline.flush()  # and flush() puts the rest on disk
    assert file_info(tmp_path / "inline-only.mcap")["messages"] == len(messages)
    inline.close()
    assert (tmp_path / "a.mcap").read_bytes() == (tmp_path / "inline-only.mcap").read_bytes()
    assert inline.stats == threaded.stats


def test_ctrl_c_while_the_caller_writes_waits_until_the_file_is_whole(tmp_path: Path) -> None:
    path = tmp_path / "x.mcap"
    calls = 0

    def to_ns_then_ctrl_c(t: float) -> int:  # called per message inside a drain
        nonlocal calls
        calls += 1
        if calls == 100:
            os.kill(os.getpid(), signal.SIGINT)
        return to_ns(t)

    rec = McapRecorder(path, to_ns=to_ns_then_ctrl_c, metadata={},
                       wall_clock_chunks=False, writer_thread=False)  # fmt: skip
    sample = {"fx": 0, "fy": 0, "fz": 0, "tx": 0, "ty": 0, "tz": 0}
    try:
        with pytest.raises(KeyboardInterrupt):
            for i in range(10_000):
                rec.write(topics.FT, i / 100, sample)
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        stats = rec.stats
        # raised after the drain, not inside it: no message was taken and left unwritten
        assert stats.written == stats.enqueued == 256 and stats.dropped == 0
    finally:
        rec.close()
    info = file_info(path)
    assert not info["torn"] and info["messages"] == stats.enqueued + 1  # + /recorder
