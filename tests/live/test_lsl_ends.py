"""LSL loses nothing at either end: a LabRecorder-style inlet (``recover=True``,
opened before the session) gets the first and the last sample of every stream."""

from __future__ import annotations

import threading
import time
from typing import Any

import pylsl
import pytest

from trialrunner.live.lsl_outlets import LslOutlets, StreamRates
from trialrunner.live.tap_queue import QueuedTap
from trialrunner.recording.topics import LSL_CLOCK, log_message

N_FT = 2000  # 2 s of a 1 kHz sensor, pushed as fast as the tap sends


def recorder_inlet(name: str, source: str) -> pylsl.StreamInlet:
    """As LabRecorder opens one: recover=True, a generous buffer."""
    found = pylsl.resolve_bypred(f"name='{name}' and starts-with(source_id,'{source}')", 1, 10)
    assert found, f"no LSL stream {name}"
    return pylsl.StreamInlet(found[0], max_buflen=360, recover=True)


class Puller:
    """Pulls an inlet on a thread as LabRecorder does, never waiting inside liblsl (a
    waiting pull on a recover=True inlet whose outlet is gone never returns)."""

    def __init__(self, inlet: pylsl.StreamInlet) -> None:
        self.inlet = inlet
        self.got: list[tuple[Any, float]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _take(self) -> int:
        samples, stamps = self.inlet.pull_chunk(timeout=0.0)
        self.got += list(zip(samples, stamps, strict=True))
        return len(samples)

    def _run(self) -> None:
        while not self._stop.is_set():
            if not self._take():
                time.sleep(0.01)

    def stop(self, settle_s: float = 0.5) -> list[tuple[Any, float]]:
        time.sleep(settle_s)
        self._stop.set()
        self._thread.join(5)
        while self._take():
            pass
        return self.got


def test_an_inlet_opened_before_the_session_gets_every_sample(
    request: pytest.FixtureRequest,
) -> None:
    source = f"ends-{request.node.name}"
    out = LslOutlets(source, StreamRates(capacitance_hz=100.0, ft_hz=1000.0))
    inlets = {name: recorder_inlet(name, source) for name in
              ("trialrunner.events", "trialrunner.capacitance", "trialrunner.ft")}  # fmt: skip
    for inlet in inlets.values():
        inlet.open_stream(timeout=10)
    assert out.wait_for_consumers(10.0) == []  # the session's wait: every outlet
    pullers = {name: Puller(inlet) for name, inlet in inlets.items()}
    out.anchor(0.0)
    tap = QueuedTap("lsl", out)
    tap("/trial", 0.0, {"marker": "start", "index": 1, "attempt": 1, "spec": {}})
    for i in range(N_FT):
        t = i * 0.001
        tap("/ft", t, {"fx": float(i), "fy": 0.0, "fz": 0.0, "tx": 0.0, "ty": 0.0, "tz": 0.0})
        if i % 10 == 0:
            tap("/capacitance", t, {"raw_counts": i, "baseline_counts": 1.0, "delta_c": 0.0,
                                    "distance_m": 0.05})  # fmt: skip
    tap("/events", 2.0, log_message(2, 2, "note", "last"))
    tap("/trial", 2.0, {"marker": "end", "index": 1, "attempt": 1, "spec": {}})
    tap.close()  # drains the queue, lingers for the consumers, destroys the outlets
    ft = pullers["trialrunner.ft"].stop()
    assert [s[0][0] for s in ft] == [float(i) for i in range(N_FT)]
    cap = pullers["trialrunner.capacitance"].stop(0.0)
    assert [s[0][0] for s in cap] == [float(i) for i in range(0, N_FT, 10)]
    markers = pullers["trialrunner.events"].stop(0.0)
    assert ['"trial_start"' in m[0][0] for m in markers] == [True, False, False]
    assert '"trial_end"' in markers[-1][0][0]


def test_the_clock_mapping_opens_every_recording() -> None:
    out = LslOutlets(
        "clock-map", StreamRates(capacitance_hz=1.0, ft_hz=1.0), lambda t: 10 + round(t * 1e9)
    )
    assert out.opening_records() == []  # not anchored: nothing to record yet
    before = pylsl.local_clock()
    out.anchor(3.0, pace=10.0)
    ((topic, mapping),) = out.opening_records()
    assert topic == LSL_CLOCK
    assert mapping["session_t_s"] == 3.0 and mapping["pace"] == 10.0
    assert mapping["log_time_ns"] == 10 + 3_000_000_000
    assert before <= mapping["lsl_t_s"] <= pylsl.local_clock()
    out.close()
