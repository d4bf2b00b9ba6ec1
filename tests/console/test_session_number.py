"""``run --session N``: a format /2 design's later sessions run live, and resume knows which."""

from __future__ import annotations

from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.modes.console import RunRequest, manifest_extra, prepare

REPO = Path(__file__).resolve().parents[2]

TWO_SESSIONS = """\
format: trialrunner.protocol/2
study: {id: two-sessions, title: Two sessions, version: 1.0.0,
        approval: "not for participants", consent_form_version: "1"}
garments: {gown: {sleeve_length_cm: 25, opening_width_cm: 20}}
outcome_question:
  prompt: Did it work?
  answers: [{key: s, outcome: success, label: "yes", success: true},
            {key: c, outcome: caught, label: "caught"}, {key: m, outcome: missed, label: "missed"}]
design:
  sessions: [{blocks: [first]}, {blocks: [second]}]
blocks:
  - {id: first, kind: trial, methods: [open_loop], start_heights_cm: [5], garment: gown}
  - {id: second, kind: trial, methods: [capacitive], start_heights_cm: [10], garment: gown}
"""


def _request(tmp_path: Path, session: int) -> RunRequest:
    protocol = tmp_path / "two.yaml"
    protocol.write_text(TWO_SESSIONS)
    return RunRequest(protocol=protocol, rig=REPO / "rigs/sim.yaml", participant="SIM01",
                      participants_dir=tmp_path / "participants", out=tmp_path / "out",
                      session=session)  # fmt: skip


def test_the_second_session_plans_its_own_blocks_and_is_recorded_for_resume(
    tmp_path: Path,
) -> None:
    req = _request(tmp_path, 2)
    prepared = prepare(req)
    assert prepared.plan.session == 2
    assert [t.block for t in prepared.plan.trials] == ["second"]
    assert manifest_extra(prepared, req)["session_number"] == 2
    first = prepare(_request(tmp_path, 1))
    assert [t.block for t in first.plan.trials] == ["first"]


def test_a_session_the_protocol_does_not_have_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    req = _request(tmp_path, 3)
    argv = ["run", str(req.protocol), "--participant", "SIM01", "--rig", str(req.rig),
            "--out", str(req.out), "--session", "3"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--session 3" in err and "2 session(s)" in err and "Traceback" not in err
    assert not req.out.exists()
