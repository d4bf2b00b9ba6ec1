"""Recorder throughput against the bare mcap Writer, and its CPU cost at study rates.

usage: python bench/recorder_throughput.py [--json] [--messages N] [--repeats R] [--seconds S]

1. Throughput: the same pre-built trial messages (the paper's topic mix) go
   through a bare ``mcap.Writer`` (JSON-encode + ``add_message``, zstd, in the calling
   thread) and through ``McapRecorder`` (encode + queue, writer thread, periodic
   flush and fsync, counters), alternately, best of ``--repeats`` runs each.
   ``ratio`` = recorder / raw; goal ≥ 0.5 with zero drops.
2. CPU share: the recorder fed in real time at the paper's rates (every stream at
   100 Hz, control at 10 Hz) and again with F/T at 1 kHz; the share is the process
   CPU time per wall second above the same paced loop without a recorder
   (1.0 = one core).
3. Latency: how late a thread that wakes every millisecond (a stand-in for a 1 kHz
   sensor callback) runs while the recorder works, against the same load without.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

from trialrunner.recording import topics
from trialrunner.recording.jsonenc import encode_message
from trialrunner.recording.mcap_recorder import DEFAULT_CHUNK_SIZE, McapRecorder
from trialrunner.recording.topics import pose_in_frame

Message = tuple[str, float, dict[str, Any]]
ANCHOR_NS = 1_700_000_000_000_000_000


def to_ns(t: float) -> int:
    return ANCHOR_NS + round(t * 1e9)


def wrench(i: int) -> dict[str, float]:
    return {
        "fx": 0.013 * (i % 97),
        "fy": -0.021 * (i % 89),
        "fz": 0.5 + 0.001 * i,
        "tx": 1e-3 * (i % 7),
        "ty": -2e-3 * (i % 5),
        "tz": 3e-4 * (i % 3),
    }


def sensor_tick(i: int, t: float) -> list[Message]:
    """One 100 Hz tick of sensor and pose streams."""
    return [
        (
            topics.CAPACITANCE,
            t,
            {
                "raw_counts": 640 - i % 60,
                "baseline_counts": 640.25,
                "delta_c": float(i % 60) + 0.25,
                "distance_m": 84.38 / (i % 60 + 4.681) / 100,
            },
        ),
        (topics.EE_POSE, t, pose_in_frame(to_ns(t), 0.4 + i * 5e-5, 0.0, 0.25, 0, 0, 0, 1)),
        (topics.SIM_TRUTH, t, {"true_distance_m": 0.05 + 1e-4 * (i % 9), "arm_z_m": 0.2}),
    ]


def ft_sample(i: int, t: float) -> list[Message]:
    return [(topics.FT, t, {**wrench(i), "raw": wrench(i + 7), "status": 0, "sequence": i})]


def control_step(i: int, t: float) -> list[Message]:
    return [
        (
            topics.COMMAND,
            t,
            {"x": 0.4, "y": 0.0, "z": 0.25, "source": "controller", "clamped": False},
        ),
        (
            topics.CONTROLLER,
            t,
            {
                "d_desired_m": 0.05,
                "d_measured_m": 0.051,
                "error_m": -0.001,
                "dz_m": -0.0003,
                "x_m": 0.4 + i * 0.005,
                "z_m": 0.25,
            },
        ),
    ]


def paper_messages(n: int) -> list[Message]:
    out: list[Message] = []
    i = 0
    while len(out) < n:
        t = i / 100
        out += sensor_tick(i, t) + ft_sample(i, t)
        if i % 10 == 0:
            out += control_step(i, t)
        i += 1
    return out[:n]


def raw_mcap(path: Path, messages: list[Message]) -> float:
    """Seconds for the bare Writer: encode, add, finish."""
    start = time.perf_counter()
    with open(path, "wb") as f:
        writer = Writer(f, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start()
        channels: dict[str, int] = {}
        for topic, t, message in messages:
            channel = channels.get(topic)
            if channel is None:
                spec = topics.topic_spec(topic)
                assert spec is not None
                schema = writer.register_schema(
                    spec.schema_name, "jsonschema", encode_message(spec.json_schema)
                )
                channel = channels[topic] = writer.register_channel(topic, "json", schema)
            log_time = to_ns(t)
            writer.add_message(channel, log_time, encode_message(message), log_time)
        writer.finish()
    return time.perf_counter() - start


def recorder(path: Path, messages: list[Message]) -> tuple[float, int]:
    """Seconds for McapRecorder from first write to a finished file, and drops."""
    start = time.perf_counter()
    # zstd at the bare Writer's level (3), so the ratio is the recorder's own cost
    rec = McapRecorder(path, to_ns=to_ns, metadata={}, max_wait_s=10.0, compression_level=3)
    write = rec.write
    for topic, t, message in messages:
        write(topic, t, message)
    rec.close()
    return time.perf_counter() - start, rec.stats.dropped


def paced_cpu(path: Path | None, seconds: float, ft_hz: int) -> tuple[float, int]:
    """Process CPU seconds per wall second feeding a recorder in real time (or, with
    ``path=None``, running the same loop without one), and the messages written."""
    rec = McapRecorder(path, to_ns=to_ns, metadata={}) if path is not None else None
    start_wall, start_cpu = time.monotonic(), time.process_time()
    ft_per_tick, count, i = ft_hz // 100, 0, 0
    while (now := time.monotonic() - start_wall) < seconds:
        batch = sensor_tick(i, now)
        for k in range(ft_per_tick):
            batch += ft_sample(i * ft_per_tick + k, now)
        if i % 10 == 0:
            batch += control_step(i, now)
        if rec is not None:
            for topic, t, message in batch:
                rec.write(topic, t, message)
        count += len(batch)
        i += 1
        time.sleep(max(0.0, i / 100 - (time.monotonic() - start_wall)))
    if rec is not None:
        rec.close()
    cpu = time.process_time() - start_cpu
    return cpu / (time.monotonic() - start_wall), count


def paced_lateness(path: Path | None, seconds: float) -> tuple[float, float]:
    """p99 and max lateness (ms) of a thread that wakes every millisecond (like a
    1 kHz sensor callback) while the paced F/T-at-1-kHz load runs, with a recorder
    or (``path=None``) without: what the writer thread costs other threads' latency."""
    late: list[float] = []
    stop = threading.Event()

    def probe() -> None:
        while not stop.is_set():
            t = time.perf_counter()
            time.sleep(0.001)
            late.append(time.perf_counter() - t - 0.001)

    thread = threading.Thread(target=probe)
    thread.start()
    try:
        paced_cpu(path, seconds, 1000)
    finally:
        stop.set()
        thread.join()
    late.sort()
    return late[int(len(late) * 0.99)] * 1e3, late[-1] * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--messages", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=3, help="throughput runs; best kept")
    parser.add_argument("--seconds", type=float, default=3.0, help="per paced CPU run")
    args = parser.parse_args()

    messages = paper_messages(args.messages)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        # Alternate the two and keep each one's best run: the machine is shared.
        raw_runs, rec_runs, dropped = [], [], 0
        for k in range(args.repeats):
            raw_runs.append(raw_mcap(folder / f"raw-{k}.mcap", messages))
            rec_s, drops = recorder(folder / f"rec-{k}.mcap", messages)
            rec_runs.append(rec_s)
            dropped += drops
        raw_s, rec_s = min(raw_runs), min(rec_runs)
        base_100, _ = paced_cpu(None, args.seconds, 100)
        cpu_100, n_100 = paced_cpu(folder / "paced-100.mcap", args.seconds, 100)
        base_1k, _ = paced_cpu(None, args.seconds, 1000)
        cpu_1k, n_1k = paced_cpu(folder / "paced-1k.mcap", args.seconds, 1000)
        base_p99, base_max = paced_lateness(None, args.seconds)
        rec_p99, rec_max = paced_lateness(folder / "late.mcap", args.seconds)

    figures = {
        "messages": len(messages),
        "recorder_msgs_per_s": round(len(messages) / rec_s),
        "raw_mcap_msgs_per_s": round(len(messages) / raw_s),
        "ratio": round(raw_s / rec_s, 3),
        "dropped": dropped,
        "cpu_share_paper_rates": round(max(0.0, cpu_100 - base_100), 4),
        "cpu_share_ft_1khz": round(max(0.0, cpu_1k - base_1k), 4),
        "paper_rates_msgs_per_s": round(n_100 / args.seconds),
        "ft_1khz_msgs_per_s": round(n_1k / args.seconds),
        "probe_late_ms_p99_baseline": round(base_p99, 3),
        "probe_late_ms_p99_recorder": round(rec_p99, 3),
        "probe_late_ms_max_baseline": round(base_max, 3),
        "probe_late_ms_max_recorder": round(rec_max, 3),
    }
    if args.json:
        print(json.dumps(figures))
    else:
        for key, value in figures.items():
            print(f"{key:24} {value}")


if __name__ == "__main__":
    main()
