"""The dry-run command end to end: the summary document, determinism, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.recording.reader import read_messages

REPO = Path(__file__).resolve().parents[2]
SMOKE = str(REPO / "protocols/smoke.yaml")
KEYS = ("outcome", "stop_reason", "peak_force_n", "tracking_error_mean_cm", "contact_count",
        "start_height_cm", "method", "kind", "condition")  # fmt: skip


def _dry_run(out: Path, *extra: str) -> int:
    return main(["dry-run", SMOKE, "--out", str(out), "--json", *extra])


def _messages(session: Path) -> list[tuple[str, str, int, bytes]]:
    rows = []
    for f in sorted(session.glob("trial-*.mcap")):
        for topic, t, msg in read_messages(f):
            rows.append((f.name, topic, t, json.dumps(msg, sort_keys=True).encode()))
    return rows


def test_json_summary_has_every_attempt(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _dry_run(tmp_path / "a", "--participant", "SIM03", "SIM04", "--seed", "5") == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"trials", "participants", "study"} <= set(doc)
    assert sorted({t["participant"] for t in doc["trials"]}) == ["SIM03", "SIM04"]
    sessions = sorted((tmp_path / "a" / "smoke").glob("*/session-01"))
    for session in sessions:
        journal = [
            json.loads(line) for line in (session / "journal.jsonl").read_text().splitlines()
        ]
        ends = [e for e in journal if e["event"] == "trial_end"]
        mine = [t for t in doc["trials"] if t["participant"] == session.parent.name]
        assert len(mine) == len(ends)  # every attempt is in the summary, repeats included
        for t in mine:
            assert (session / t["file"]).is_file()
            assert set(KEYS) <= set(t)


def test_same_seed_same_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert _dry_run(tmp_path / "a", "--seed", "7") == 0
    assert _dry_run(tmp_path / "b", "--seed", "7") == 0
    assert _dry_run(tmp_path / "c", "--seed", "8") == 0
    capsys.readouterr()
    a, b, c = (next((tmp_path / x).glob("smoke/SIM01/session-01")) for x in "abc")
    ma, mb, mc = _messages(a), _messages(b), _messages(c)
    assert len(ma) > 1000
    assert ma == mb  # byte-identical message data for the same seed
    assert ma != mc


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--participant", "P01"], "simulated IDs"),
        (["--participants", "0"], "at least 1"),
        (["--rig", str(REPO / "rigs/emulated.yaml")], "every device simulated"),
        (["--workers", "0"], "at least 1"),
        (["--sim-constant", "garment.hang=0.7"], "did you mean garment.hang_fraction"),
        (["--sim-constant", "garment.hang_fraction=-1"], "garment.hang_fraction = -1"),
        (["--sim-constant", "garment.hang_fraction"], "NAME=VALUE"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    out = tmp_path / "out"
    assert _dry_run(out, *args) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_sim_constant_override_is_run_and_recorded(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # a hem hanging 0.3 of the opening below the plate passes over every fist: missed
    out = tmp_path / "a"
    assert _dry_run(out, "--seed", "3", "--sim-constant", "garment.hang_fraction=0.3") == 0
    doc = json.loads(capsys.readouterr().out)
    session = next(out.glob("smoke/SIM01/session-01"))
    manifest = json.loads((session / "session.json").read_text())
    assert manifest["sim_constants"] == {"garment.hang_fraction": 0.3}
    recorded = [t for t in doc["trials"] if t["kind"] == "trial"]
    assert recorded and all(t["outcome"] != "success" for t in recorded)
