"""rigs/emulated.yaml: the paper protocol in real time through the real drivers and emulators.

The session, engine, safety monitor and recorder run on the wall clock; the Touch
Board and ATI RDT drivers read a pty and UDP on 127.0.0.1 from emulators fed by the
simulated world; the sim robot moves. Faults staged on the emulators must end the
attempt the way a real unplug or collision would.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
import yaml

from trialrunner.errors import InputError
from trialrunner.inputs.loader import load_rig
from trialrunner.modes.emulated_rehearsal import RehearsalJob, run_rehearsal
from trialrunner.recording.reader import read_messages
from trialrunner.recording.topics import event_kind

REPO = Path(__file__).resolve().parents[2]
PROTOCOL = REPO / "protocols/erickson2018-dressing.yaml"


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.fixture
def protocol(tmp_path: Path) -> Path:
    """The paper protocol with stale-data limits a loaded 2-core test machine can meet:
    these tests check the chain, not this machine's scheduler (bench/ measures that)."""
    text = PROTOCOL.read_text()
    text = text.replace("stale_ft_s: 0.1", "stale_ft_s: 0.5")
    text = text.replace("stale_capacitance_s: 0.25", "stale_capacitance_s: 0.5")
    assert "stale_ft_s: 0.5" in text and "stale_capacitance_s: 0.5" in text
    path = tmp_path / "protocol.yaml"
    path.write_text(text)
    return path


@pytest.fixture
def rig(tmp_path: Path) -> Path:
    """rigs/emulated.yaml with its pty link and UDP port moved out of the way."""
    data = yaml.safe_load((REPO / "rigs/emulated.yaml").read_text())
    data["capacitive"]["params"]["port"] = str(tmp_path / "touchboard")
    data["force_torque"]["params"]["port"] = free_udp_port()
    data["force_torque"]["params"]["silence_error_s"] = 0.4  # as the protocol above
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def journal(folder: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]


def ends(folder: Path) -> list[dict[str, object]]:
    return [e for e in journal(folder) if e["event"] == "trial_end"]


def test_the_shipped_rig_loads_and_its_params_are_valid() -> None:
    loaded = load_rig(REPO / "rigs/emulated.yaml")
    from trialrunner.emulators.endpoints import endpoints

    e = endpoints(loaded)
    assert e.link == Path("/tmp/trialrunner-touchboard") and e.rdt_port == 49152
    assert e.rdt_rate_hz == 1000 and loaded.rig.simulated


def test_force_spike_at_the_emulator_force_stops_the_live_trial(
    protocol: Path, rig: Path, tmp_path: Path
) -> None:
    faults = ((1.0, "ati-rdt", "gap 5"), (1.5, "ati-rdt", "spike 30 3"))
    job = RehearsalJob(protocol, rig, tmp_path / "out", attempts=1, faults=faults)
    folder = run_rehearsal(job)
    (end,) = ends(folder)
    assert end["stop_reason"] == "force_limit"
    mcap = folder / str(end["file"])
    # the driver's counters are in the recording: the 5 skipped records are counted
    start, stop = (
        {(c["device"], c["name"]): c["value"] for c in m["counters"]}
        for _, _, m in read_messages(mcap, ["/diagnostics"])
    )
    lost = ("force_torque", "lost_records")
    assert stop[lost] - start[lost] == 5
    assert stop[("force_torque", "records")] > start[("force_torque", "records")]
    assert ("capacitive", "malformed_lines") in stop
    raw = [m for topic, _, m in read_messages(mcap, ["/ft"])]
    assert len(raw) > 1000  # ~1 kHz from the RDT emulator for ≥ 1.5 s
    assert all(isinstance(m.get("sequence"), int) and "raw" in m for m in raw)
    events = [m for _, _, m in read_messages(mcap, ["/events"])]
    assert any(event_kind(m) == "rehearsal.fault" for m in events)


def test_unplugging_the_touchboard_faults_the_trial(
    protocol: Path, rig: Path, tmp_path: Path
) -> None:
    job = RehearsalJob(protocol, rig, tmp_path / "out", attempts=1,
                       faults=((1.5, "touchboard", "disconnect 0.5"),))  # fmt: skip
    folder = run_rehearsal(job)
    (end,) = ends(folder)
    assert end["stop_reason"] == "capacitance_fault"  # the driver's own report of the loss
    assert end["outcome"] == "fault"


def test_a_rig_that_cannot_be_emulated_is_refused(tmp_path: Path) -> None:
    data = yaml.safe_load((REPO / "rigs/emulated.yaml").read_text())
    data["force_torque"]["params"]["host"] = "192.168.1.1"
    data["capacitive"]["params"]["port"] = "socket://127.0.0.1:5000"
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as info:
        run_rehearsal(RehearsalJob(PROTOCOL, path, tmp_path / "out"))
    text = str(info.value)
    assert "capacitive.params.port" in text and "force_torque.params.host" in text
    assert not (tmp_path / "out").exists()  # nothing written


@pytest.mark.slow
def test_a_practice_trial_completes_in_real_time(protocol: Path, rig: Path, tmp_path: Path) -> None:
    folder = run_rehearsal(RehearsalJob(protocol, rig, tmp_path / "out", trials=1, attempts=1))
    # an overloaded machine's host_stall attempt is recorded, repeated and not counted
    (end,) = [e for e in ends(folder) if e["stop_reason"] != "host_stall"]
    mcap = folder / str(end["file"])
    marker = [m for _, _, m in read_messages(mcap, ["/trial"])][-1]
    assert end["stop_reason"] == "completed", marker["result"]["stop_detail"]
    assert end["outcome"] == "success"  # open loop from 5 cm succeeds (the paper)
    cap = [m for _, _, m in read_messages(mcap, ["/capacitance"])]
    assert len(cap) > 1000 and any(m.get("delta_c") for m in cap)
