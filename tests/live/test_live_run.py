"""``trialrunner run`` (the operator console, simulated rig) with ``--foxglove`` and ``--lsl``.

One trial is run in a pty as an operator would: a note marked while it runs, then a
halt with space. A Foxglove client and a pylsl marker inlet watch: the note and the
stop reach both, the markers carry the trial start and end, then the operator ends
the session. Errors at start (a taken port) exit 2 and leave no session folder.
"""

from __future__ import annotations

import json
import os
import re
import socket
import subprocess
import sys
from pathlib import Path
from typing import Any

import pylsl
import pytest
import yaml

from tests.console.term import Term, journal, run_args, session_dir
from tests.live.conftest import LSL_CONFIG
from tests.live.fgclient import FoxgloveClient
from trialrunner.recording.topics import event_kind

REPO = Path(__file__).resolve().parents[2]
PACE = 10.0
SOURCE = "trialrunner.console-tiny.SIM01"


def _markers(inlet: pylsl.StreamInlet) -> list[dict[str, Any]]:
    out = []
    while True:
        sample, _ = inlet.pull_sample(timeout=0.0)
        if sample is None:
            return out
        out.append(json.loads(sample[0]))


def test_an_operators_note_and_halt_reach_foxglove_and_lsl(tmp_path: Path) -> None:
    cfg = tmp_path / "lsl_api.cfg"
    cfg.write_text(LSL_CONFIG)
    before = os.environ["LSLAPICFG"]
    os.environ["LSLAPICFG"] = str(cfg)  # Term passes this environment to the child
    try:
        t = Term(run_args(tmp_path, PACE, "--foxglove", "127.0.0.1:0", "--lsl"), cwd=tmp_path)
    finally:
        os.environ["LSLAPICFG"] = before
    t.expect(r"Start the session\?")
    t.send("y")
    port = int(t.expect(r"live view: ws://127\.0\.0\.1:(\d+)").group(1))
    with FoxgloveClient.connect(port) as client:
        assert client.wait_for(lambda: "/events" in client.topics(), 20)
        client.subscribe("/events", "/ee_pose")
        inlets = {}
        for stream in ("events", "capacitance", "ft"):  # a recorder takes all three
            found = pylsl.resolve_bypred(f"starts-with(source_id,'{SOURCE}.{stream}')", 1, 20)
            assert found
            inlets[stream] = pylsl.StreamInlet(found[0])
            inlets[stream].open_stream(timeout=20)
        inlet = inlets["events"]
        t.expect(r"LSL: a recorder is connected to every outlet")
        t.expect(r"Ready\?")
        t.send("g")
        t.expect(r"RUNNING along the arm")
        t.send("n")
        t.expect(r"NOTES MARKED: 1")
        t.send(" ")
        t.expect(r"ROBOT STOPPED: HALTED BY OPERATOR")
        t.expect(r"Note 1 of 1")
        t.send("sleeve looked twisted\r")
        t.expect(r"Acknowledge the stop")
        t.send("q")
        t.expect(r"End the session now\?")
        t.send("y")
        t.expect(r"Why end early\?")
        t.send("live-output test\r")
        t.expect(r"Attempts this run")
        assert client.wait_for(lambda: len(client.received("/events")) >= 3, 20)
        client.pump(0.5)
        events = [m.json() for m in client.received("/events")]
        assert client.received("/ee_pose")
        code = t.wait_exit(timeout=30)
        markers = _markers(inlet)
    assert code == 1, t.text[-2000:]  # ended early by the operator: resumable, exit 1
    names = [event_kind(e) for e in events]
    assert "safety.operator" in names
    assert "note" in names
    kinds = [m["event"] for m in markers]
    assert kinds[0] == "trial_start" and "trial_end" in kinds
    stop = next(m for m in markers if m["event"] == "stop")
    assert stop["reason"] == "operator"
    assert any(m["event"] == "note" for m in markers)
    end = next(m for m in markers if m["event"] == "trial_end")
    first = next(e for e in journal(session_dir(tmp_path)) if e["event"] == "trial_end")
    assert (end["index"], end["attempt"], end["outcome"]) == (
        first["index"],
        first["attempt"],
        first["outcome"],
    )


TWO = str(REPO / "tests/live/data/two-trials.yaml")


def emulated_rig(tmp_path: Path) -> Path:
    """rigs/emulated.yaml with its pty link and UDP port moved out of everyone's way."""
    data = yaml.safe_load((REPO / "rigs/emulated.yaml").read_text())
    data["capacitive"]["params"]["port"] = str(tmp_path / "touchboard")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        data["force_torque"]["params"]["port"] = s.getsockname()[1]
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "command",
    [
        ["dry-run", TWO, "--participant", "SIM01", "--pace", "10"],
        ["emulate", "session", "--protocol", TWO, "--trials", "1", "--rig", "RIG"],
    ],
    ids=["dry-run", "emulate-session"],
)
def test_a_taken_port_exits_2_before_any_folder_is_made(command: list[str], tmp_path: Path) -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        out = tmp_path / "data"
        rig = str(emulated_rig(tmp_path))
        command = [rig if a == "RIG" else a for a in command]
        args = [*command, "--foxglove", f"127.0.0.1:{port}", "--out", str(out)]
        proc = subprocess.run(
            [sys.executable, "-m", "trialrunner", *args],
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
            capture_output=True,
            text=True,
            timeout=60,
        )
    assert proc.returncode == 2, proc.stderr
    assert re.search(rf"--foxglove 127\.0\.0\.1:{port}: cannot serve", proc.stderr)
    assert "Traceback" not in proc.stderr
    assert not out.exists() or not any(out.rglob("session-*"))


@pytest.mark.parametrize(
    "args",
    [
        ["--participants", "2", "--pace", "1", "--lsl"],
        ["--participant", "SIM01", "--foxglove", "8765"],
    ],
)
def test_a_live_dry_run_needs_one_participant_and_a_pace(args: list[str], tmp_path: Path) -> None:
    from trialrunner.cli import main

    code = main(["dry-run", str(REPO / "protocols/smoke.yaml"), "--out", str(tmp_path / "o"),
                 *args])  # fmt: skip
    assert code == 2
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(("module", "flag", "extra"), [("foxglove", "--foxglove", "live"),
                                                       ("pylsl", "--lsl", "lsl")])  # fmt: skip
def test_a_missing_extra_exits_2_naming_it_and_writes_nothing(
    module: str,
    flag: str,
    extra: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from trialrunner.cli import main

    monkeypatch.setitem(sys.modules, module, None)  # `import foxglove` now fails
    live = [flag, "127.0.0.1:0"] if flag == "--foxglove" else [flag]
    out = tmp_path / "o"
    code = main(["dry-run", str(REPO / "tests/live/data/two-trials.yaml"), "--participant",
                 "SIM01", "--pace", "10", "--out", str(out), *live])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2
    assert f"{flag} needs the optional '{extra}' extra" in err
    assert f"pip install -e '.[{extra}]'" in err
    assert "Traceback" not in err
    assert not out.exists() or not any(out.rglob("session-*"))
