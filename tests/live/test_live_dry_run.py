"""A paced dry run with ``--foxglove`` and ``--lsl``, watched by real clients.

One ``trialrunner dry-run`` process (two trials, pace 10, ephemeral port on
127.0.0.1) is shared by the tests: a Foxglove WebSocket protocol client and pylsl
inlets connect before the first trial (the run waits for an LSL recorder) and
collect until it ends; the tests compare what they got with the recordings.
"""

from __future__ import annotations

import importlib.util
import itertools
import json
import os
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pylsl
import pytest

from tests.live.conftest import LSL_CONFIG, end_process, read_lines, wait_for_live_port
from tests.live.fgclient import FoxgloveClient
from tests.live.xdfwriter import XdfStream, write_xdf
from trialrunner.recording.reader import read_messages
from trialrunner.recording.topics import TOPICS

REPO = Path(__file__).resolve().parents[2]
PROTOCOL = REPO / "tests/live/data/two-trials.yaml"
PACE = 10.0
SIM_RATE_HZ = 100.0  # rigs/sim.yaml: capacitive and F/T
SOURCE = "trialrunner.live-two.SIM01"
DEADLINE_S = 90.0  # generous: the machine running the tests may be busy


@dataclass
class LiveRun:
    session: Path
    stderr: list[str]
    client: FoxgloveClient
    markers: list[tuple[dict[str, Any], float]] = field(default_factory=list)
    capacitance: list[tuple[list[float], float]] = field(default_factory=list)
    ft: list[tuple[list[float], float]] = field(default_factory=list)
    xdf: Path | None = None  # what a LabRecorder would have written from these inlets
    capacitance_info: Any = None
    returncode: int | None = None

    def recorded(self, topic: str) -> list[dict[str, Any]]:
        out: list[dict[str, Any]] = []
        for path in sorted(self.session.glob("trial-*.mcap")):
            out += [m for _, _, m in read_messages(path, [topic], log_time_order=False)]
        return out

    def journal(self) -> list[dict[str, Any]]:
        lines = (self.session / "journal.jsonl").read_text().splitlines()
        return [json.loads(line) for line in lines]


def _inlet(name: str) -> pylsl.StreamInlet:
    pred = f"name='{name}' and starts-with(source_id,'{SOURCE}')"
    found = pylsl.resolve_bypred(pred, 1, DEADLINE_S)
    assert found, f"no LSL stream {name}"
    inlet = pylsl.StreamInlet(found[0], max_buflen=360)
    inlet.open_stream(timeout=DEADLINE_S)
    return inlet


def _pull(inlet: pylsl.StreamInlet, into: list[tuple[Any, float]]) -> None:
    """What the inlet holds now (never waits: a lost outlet makes a waiting pull hang)."""
    while True:
        samples, stamps = inlet.pull_chunk(timeout=0.0)
        if not samples:
            return
        into += list(zip(samples, stamps, strict=True))


@pytest.fixture(scope="module")
def live_run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveRun]:
    tmp = tmp_path_factory.mktemp("live")
    cfg = tmp / "lsl_api.cfg"
    cfg.write_text(LSL_CONFIG)  # the same loopback-only LSL as this process
    env = {**os.environ, "LSLAPICFG": str(cfg), "PYTHONPATH": str(REPO)}
    out = tmp / "runs"
    cmd = [sys.executable, "-m", "trialrunner", "dry-run", str(PROTOCOL), "--participant",
           "SIM01", "--pace", str(PACE), "--foxglove", "127.0.0.1:0", "--lsl",
           "--out", str(out), "--json"]  # fmt: skip
    proc = subprocess.Popen(cmd, cwd=REPO, env=env, text=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)  # fmt: skip
    lines: list[str] = []
    reader = threading.Thread(target=read_lines, args=(proc.stderr, lines), daemon=True)
    reader.start()
    try:
        port = wait_for_live_port(lines, proc, DEADLINE_S)
        with FoxgloveClient.connect(port) as client, FoxgloveClient.connect(port) as stalled:
            assert client.wait_for(lambda: "/capacitance" in client.topics(), DEADLINE_S)
            client.subscribe("/ee_pose", "/capacitance", "/events", "/trial")
            # a second viewer subscribes to everything and then never reads again
            assert stalled.wait_for(lambda: len(stalled.topics()) >= len(TOPICS), DEADLINE_S)
            stalled.subscribe(*TOPICS)
            # the order the issue lost F/T samples in: the run waits for every outlet
            marker_inlet = _inlet("trialrunner.events")
            cap_inlet = _inlet("trialrunner.capacitance")
            ft_inlet = _inlet("trialrunner.ft")
            inlets = (marker_inlet, cap_inlet, ft_inlet)
            infos = [inlet.info(timeout=DEADLINE_S).as_xml() for inlet in inlets]
            offsets = [[(pylsl.local_clock(), inlet.time_correction(timeout=10))]
                       for inlet in inlets]  # fmt: skip
            markers: list[tuple[Any, float]] = []
            capacitance: list[tuple[Any, float]] = []
            ft: list[tuple[Any, float]] = []
            deadline = time.monotonic() + DEADLINE_S
            while proc.poll() is None and time.monotonic() < deadline and not client.closed:
                client.pump(0.2)
                _pull(marker_inlet, markers)
                _pull(cap_inlet, capacitance)
                _pull(ft_inlet, ft)
            client.pump(0.5)  # what the server still had queued
            # what the outlets sent before the process ended may still be on its way
            # (a busy machine delivers it late): pull until nothing more comes for 2 s
            quiet_until = time.monotonic() + 2.0
            while time.monotonic() < min(quiet_until, deadline):
                before = len(markers) + len(capacitance) + len(ft)
                _pull(marker_inlet, markers)
                _pull(cap_inlet, capacitance)
                _pull(ft_inlet, ft)
                if len(markers) + len(capacitance) + len(ft) > before:
                    quiet_until = time.monotonic() + 2.0
                time.sleep(0.05)
            run = LiveRun(next(out.glob("*/*/session-*")), lines, client)
            run.returncode = proc.wait(timeout=10)
            run.markers = [(json.loads(s[0]), t) for s, t in markers]
            run.capacitance = capacitance
            run.ft = ft
            run.xdf = tmp / "labrecorder.xdf"
            write_xdf(run.xdf, [
                XdfStream(infos[0], "string", markers, offsets[0]),
                XdfStream(infos[1], "double64", capacitance, offsets[1]),
                XdfStream(infos[2], "double64", ft, offsets[2]),
            ])  # fmt: skip
            run.capacitance_info = cap_inlet.info(timeout=10)
            yield run
    finally:
        end_process(proc, reader)


def test_the_dry_run_finished_and_a_recorder_was_waited_for(live_run: LiveRun) -> None:
    assert live_run.returncode == 0, "\n".join(live_run.stderr)
    assert any("LSL: a recorder is connected to every outlet" in line for line in live_run.stderr)


def test_a_stalled_viewer_held_nothing_up(live_run: LiveRun) -> None:
    # it subscribed to every topic (1 kHz F/T included) and never read: the session
    # still ran to its end with every attempt recorded and closed
    events = [e["event"] for e in live_run.journal()]
    assert events[-1] == "session_end"
    assert [e for e in events if e == "trial_end"] == ["trial_end", "trial_end"]
    for path in live_run.session.glob("trial-*.mcap"):
        ends = [m for _, _, m in read_messages(path, ["/trial"])]
        assert [m["marker"] for m in ends] == ["start", "end"]


def test_a_foxglove_client_sees_the_recordings_channels(live_run: LiveRun) -> None:
    topics = live_run.client.advertised  # (the server unadvertises all when it stops)
    for topic, spec in TOPICS.items():
        assert topics[topic]["schemaName"] == spec.schema_name, topic
        assert json.loads(topics[topic]["schema"]) == spec.json_schema, topic
    assert topics["/ee_pose"]["schemaName"] == "foxglove.PoseInFrame"
    assert topics["/events"]["schemaName"] == "foxglove.Log"
    assert topics["/capacitance"]["schemaName"] == "trialrunner.Capacitance"


def test_a_foxglove_client_receives_the_recorded_poses_and_frames(live_run: LiveRun) -> None:
    client = live_run.client
    poses = client.received("/ee_pose")
    frames = client.received("/capacitance")
    recorded_poses = live_run.recorded("/ee_pose")
    recorded_frames = live_run.recorded("/capacitance")
    # most of the session: the client subscribed before the first trial
    assert len(poses) >= 0.5 * len(recorded_poses) > 0
    assert len(frames) >= 0.5 * len(recorded_frames) > 0
    for got in poses:
        pose = got.json()
        assert pose["frame_id"] == "base"
        stamp = pose["timestamp"]
        assert got.log_time == stamp["sec"] * 1_000_000_000 + stamp["nsec"]  # recording's
    recorded_bytes = {json.dumps(m, sort_keys=True) for m in recorded_poses}
    assert all(json.dumps(p.json(), sort_keys=True) in recorded_bytes for p in poses)
    assert [f.json() for f in frames] == recorded_frames[-len(frames) :]
    trial = [m.json()["marker"] for m in client.received("/trial")]
    assert trial == ["start", "end", "start", "end"]


def test_the_lsl_markers_are_the_journals_trials_in_order(live_run: LiveRun) -> None:
    trials = [m for m, _ in live_run.markers if m["event"].startswith("trial_")]
    journal = [e for e in live_run.journal() if e["event"] in ("trial_start", "trial_end")]
    assert [(m["event"], m["index"], m["attempt"]) for m in trials] == [
        (e["event"], e["index"], e["attempt"]) for e in journal
    ]
    ends = [m for m in trials if m["event"] == "trial_end"]
    assert [m["outcome"] for m in ends] == [e["outcome"] for e in journal[1::2]]
    assert all(m["method"] in ("open_loop", "capacitive") for m in trials)
    assert all(m["start_height_cm"] == 5.0 for m in trials)
    stamps = [t for _, t in live_run.markers]
    assert stamps == sorted(stamps)
    session_times = [m["t"] for m, _ in live_run.markers]
    assert session_times == sorted(session_times)
    # the recording's /events entries came as markers too (baselines at least)
    logs = [m for m, _ in live_run.markers if m["event"] == "log"]
    assert any(m["name"] == "baseline" for m in logs)


def test_the_lsl_capacitance_outlet_runs_at_its_rate(live_run: LiveRun) -> None:
    info = live_run.capacitance_info
    nominal = SIM_RATE_HZ * PACE
    assert info.nominal_srate() == nominal
    assert info.get_channel_labels() == ["raw_counts", "baseline_counts", "delta_c", "distance_m"]
    samples = live_run.capacitance
    recorded = [m["raw_counts"] for m in live_run.recorded("/capacitance")]
    assert len(samples) >= 0.5 * len(recorded) > 0
    got = [int(s[0]) for s, _ in samples]
    assert got == recorded[-len(got) :]  # in order, none dropped, the recording's values
    intervals = [b - a for (_, a), (_, b) in itertools.pairwise(samples)]
    measured = 1.0 / statistics.median(intervals)
    assert abs(measured - nominal) / nominal < 0.25, measured


def test_lsl_lost_no_sample_at_the_start_or_the_end(live_run: LiveRun) -> None:
    """Every recorded F/T sample and capacitive frame, in order, the first and the
    last included (inlets opened events → capacitance → ft, as the issue lost them)."""
    recorded_ft = [m["fx"] for m in live_run.recorded("/ft")]
    assert [s[0][0] for s in live_run.ft] == recorded_ft
    recorded_cap = [float(m["raw_counts"]) for m in live_run.recorded("/capacitance")]
    assert [s[0][0] for s in live_run.capacitance] == recorded_cap
    ends = [m for m, _ in live_run.markers if m["event"] == "trial_end"]
    assert len(ends) == 2  # the last marker too


def _example() -> Any:
    spec = importlib.util.spec_from_file_location("align_xdf", REPO / "examples/align_xdf.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["align_xdf"] = module  # (its dataclass looks itself up there)
    spec.loader.exec_module(module)
    return module


def test_the_xdf_file_lines_up_with_the_mcap_recording(live_run: LiveRun) -> None:
    """examples/align_xdf.py, on an XDF file written from the inlets (tests/live/
    xdfwriter.py: what LabRecorder writes) and read back with pyxdf: every trial
    marker's LSL time maps to the log time of its recorded /trial message."""
    assert live_run.xdf is not None
    example = _example()
    rows = example.align(live_run.xdf, live_run.session)
    assert [(r["event"], r["index"]) for r in rows] == [
        ("trial_start", 1), ("trial_end", 1), ("trial_start", 2), ("trial_end", 2)]  # fmt: skip
    for row in rows:
        # the same instant to within 1 ms of session time (pace 10: 0.1 ms of LSL time)
        assert abs(row["log_time_ns"] - row["recorded_log_time_ns"]) < 1_000_000, row
    streams = example.load_streams(live_run.xdf)
    assert len(streams["trialrunner.ft"]["time_stamps"]) == len(live_run.recorded("/ft"))
