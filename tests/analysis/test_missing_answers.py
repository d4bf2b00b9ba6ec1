"""Which after-trial answers a session should have: none for an attempt whose motion
was cut off (the process died, or the session was interrupted: Ctrl-C while moving),
one per measure for any other attempt that was made."""

from __future__ import annotations

import json
from pathlib import Path

from trialrunner.analysis.missing import missing_answers

PROTOCOL = "blocks:\n  - id: first\n    kind: trial\n    after_trial: [comfort]\n"


def _session(folder: Path, ends: list[tuple[int, str, str]]) -> Path:
    folder.mkdir()
    (folder / "protocol.yaml").write_text(PROTOCOL)
    manifest = {"participant": {"id": "SIM01", "number": 1},
                "plan": [{"index": 1, "block": "first"}]}  # fmt: skip
    (folder / "session.json").write_text(json.dumps(manifest))
    lines = [{"event": "trial_end", "index": 1, "attempt": a, "outcome": o, "stop_reason": r,
              "time_ns": a} for a, o, r in ends]  # fmt: skip
    (folder / "journal.jsonl").write_text("".join(json.dumps(e) + "\n" for e in lines))
    return folder


def test_a_cut_off_motion_expects_no_answer(tmp_path: Path) -> None:
    folder = _session(tmp_path / "session-01", [
        (1, "interrupted", "interrupted"),  # the process died during the motion
        (2, "interrupted", "operator"),  # Ctrl-C during the motion (Engine.interrupt)
    ])  # fmt: skip
    assert missing_answers([folder]) == []


def test_every_other_attempt_expects_its_answers(tmp_path: Path) -> None:
    folder = _session(tmp_path / "session-01", [
        (1, "aborted", "operator"),  # the halt key: a result, rated
        (2, "interrupted", "completed"),  # ran to the end, the outcome question cut off
        (3, "success", "completed"),
    ])  # fmt: skip
    rows = missing_answers([folder])
    assert [(r["attempt"], r["measure"]) for r in rows] == [(1, "comfort"), (2, "comfort"),
                                                            (3, "comfort")]  # fmt: skip
