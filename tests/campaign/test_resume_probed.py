"""A campaign session's resumed half is probed like its first run: the checks
(``command_after_stop``, ``stale_state_command`` …) see what the arm got after the
resume too, not only before the kill."""

from __future__ import annotations

import json
from pathlib import Path

from trialrunner.campaign.draw import SessionSpec
from trialrunner.campaign.session import run_session, session_folder
from trialrunner.sim.probe import PROBE

REPO = Path(__file__).resolve().parents[2]


def test_the_resumed_run_writes_on_in_the_probe(tmp_path: Path) -> None:
    spec = SessionSpec(1, 3, 7, ("40 session kill",), REPO / "protocols/smoke.yaml",
                       REPO / "rigs/sim.yaml", tmp_path)  # fmt: skip
    row = run_session(spec)
    assert row["violations"] == []
    folder = session_folder(spec.folder)
    assert folder is not None
    probe = [json.loads(line) for line in (folder / PROBE).read_text().splitlines()]
    runs = [i for i, e in enumerate(probe) if e["ev"] == "faults"]
    assert len(runs) == 2 and probe[runs[1]]["faults"] == []  # the resume, without faults
    resumed = probe[runs[1] + 1 :]
    assert any(e["ev"] == "cmds" for e in resumed)  # its commands are there to check
    assert [e["seq"] for e in probe] == sorted({e["seq"] for e in probe})  # numbered on
    journal = [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]
    kill_ns = next(e["t_ns"] for e in probe if e["ev"] == "fault_on")
    assert journal[-1]["event"] == "session_end"
    assert max(e["t_ns"] for e in resumed) > kill_ns + 100 * 10**9  # the rest of the session
