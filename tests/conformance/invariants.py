"""The promises every mode keeps, checked on a finished session folder."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path
from typing import Any

from trialrunner.inputs.loader import protocol_from_text
from trialrunner.inputs.protocol.plan import Plan, plan_session
from trialrunner.recording.journal import Attempt
from trialrunner.recording.reader import read_messages
from trialrunner.recording.topics import COMMAND, EVENTS
from trialrunner.session.session import needs_attempt

SESSION_START_FIELDS = {"event", "time_ns", "participant", "seed", "dry_run", "mode", "session"}
FINAL = {"success", "caught", "missed", "aborted", "fault", "completed"}


def journal(folder: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in (folder / "journal.jsonl").read_text().splitlines()]


def check_session(folder: Path, mode: str, run: list[int], skipped: list[int],
                  fires_after: int) -> None:  # fmt: skip
    """Every invariant of the conformance matrix on one finished session."""
    entries = journal(folder)
    events = [e["event"] for e in entries]
    assert events[-1] == "session_end", events[-5:]
    # the same session_start shape in every mode, once
    starts = [e for e in entries if e["event"] == "session_start"]
    assert len(starts) == 1 and set(starts[0]) == SESSION_START_FIELDS, starts
    assert starts[0]["mode"] == mode
    assert json.loads((folder / "session.json").read_text())["mode"] == mode
    # every planned trial finished exactly once: its attempts run 1..n, each before the
    # last one the repeat policy had to repeat (an interruption, a fault on a loaded
    # machine), the last one needs no other; or it was skipped once by the rule
    ends = [_amended(e, entries) for e in entries if e["event"] == "trial_end"]
    plan = {t.index: t for t in _plan(folder).trials}
    by_index: dict[int, list[Attempt]] = {}
    for e in ends:
        by_index.setdefault(e["index"], []).append(
            Attempt(e["attempt"], e["outcome"], e["stop_reason"], e["file"])
        )
    assert sorted(by_index) == run, ends
    for index, attempts in by_index.items():
        assert [a.attempt for a in attempts] == list(range(1, len(attempts) + 1)), attempts
        for k in range(1, len(attempts)):
            assert needs_attempt(plan[index], attempts[:k]), f"trial {index} run again: {attempts}"
        assert not needs_attempt(plan[index], attempts), f"trial {index} unfinished: {attempts}"
    starts_of = Counter((e["index"], e["attempt"]) for e in entries if e["event"] == "trial_start")
    assert all(n == 1 for n in starts_of.values()), starts_of  # no attempt number twice
    assert sorted(e["index"] for e in entries if e["event"] == "trial_skipped") == skipped
    # the stopping rule fires once, at the same trial
    rules = [e for e in entries if e["event"] == "deviation" and e["kind"] == "stopping_rule"]
    assert [(r["rule"], r["index"], r["skipped"]) for r in rules] == [
        ("two-done", fires_after, skipped)
    ]
    # every answer recorded, or journaled missing with the reason
    ratings = {(e["index"], e["attempt"]) for e in entries
               if e["event"] == "measure" and e["measure"] == "comfort"}  # fmt: skip
    missing = {(e["index"], e["attempt"]) for e in entries
               if e["event"] == "measure_missing" and e.get("reason")}  # fmt: skip
    for e in ends:
        if e["outcome"] in FINAL:
            key = (e["index"], e["attempt"])
            assert key in ratings or key in missing, f"no rating and no reason for {key}"
    assert any(e["event"] == "measure" and e["measure"] == "effort" for e in entries)
    steps = [e["step"] for e in entries if e["event"] == "step"]
    assert sorted(steps) == ["first.after_block", "hello", "rest"], steps  # each once
    # no motion between a stop and its acknowledgement (stops end the attempt: no
    # command after a stop in its file; acknowledgements are journaled before the next)
    for e in ends:
        path = folder / e["file"]
        if not path.exists() or e["stop_reason"] in ("completed", "interrupted"):
            continue
        msgs = list(read_messages(path, [EVENTS, COMMAND], log_time_order=False))
        stop_ns = min((ns for topic, ns, m in msgs if topic == EVENTS
                       and str(m.get("name", "")).startswith("safety.")), default=None)  # fmt: skip
        if stop_ns is not None:
            moved = [ns for topic, ns, m in msgs if topic == COMMAND and ns > stop_ns]
            assert moved == [], f"{path.name}: {len(moved)} command(s) after the stop"


def _amended(end: dict[str, Any], entries: list[dict[str, Any]]) -> dict[str, Any]:
    """``end`` with the outcome its last amendment gave it (an outcome question the
    interruption took, answered on resume): what decides whether the trial is done,
    as in the summary."""
    for e in entries:
        if (e["event"] == "deviation" and e.get("kind") == "amendment"
                and (e["index"], e["attempt"]) == (end["index"], end["attempt"])):  # fmt: skip
            end = {**end, "outcome": e["amended"]}
    return end


def _plan(folder: Path) -> Plan:
    manifest = json.loads((folder / "session.json").read_text())
    protocol = protocol_from_text((folder / "protocol.yaml").read_text(), str(folder))
    who = manifest["participant"]
    return plan_session(protocol.protocol, who["id"], who["number"], int(manifest["seed"]),
                        int(manifest.get("session_number", 1)))  # fmt: skip


def summary_shape(doc: dict[str, Any]) -> tuple[Any, ...]:
    """What ``summarize --json`` gives, without the values: the same in every mode."""
    return (
        sorted(doc),
        sorted(doc["trials"][0]) if doc["trials"] else None,
        sorted(doc["sessions"][0]),
        sorted(doc["participants"][0]),
    )
