"""Missing participant answers (format /2), per measure: what a session should have
asked and has no answer for.

Two kinds: an item journaled ``measure_missing`` (declined by the participant, or
left, with the operator's reason), and an after-trial measure of an attempt that was
made but never answered nor journaled missing (a Ctrl-C cut it off and the session
was not resumed yet). An attempt cut off during its motion (outcome ``interrupted``:
stop reason ``interrupted`` when the process died, ``operator`` when the session was
interrupted) and a trial a stopping rule skipped expect no answers.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

from trialrunner.analysis.sessions import read_session

Entry = dict[str, Any]
CUT_OFF = frozenset({("interrupted", "interrupted"), ("interrupted", "operator")})


def _after_trial(protocol_copy: Path) -> dict[str, list[str]]:
    """Each block's after-trial measures, from the session's copy of its protocol."""
    try:
        doc = yaml.safe_load(protocol_copy.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError):
        return {}
    blocks = doc.get("blocks", []) if isinstance(doc, dict) else []
    return {str(b["id"]): [str(m) for m in b.get("after_trial") or []]
            for b in blocks if isinstance(b, dict) and "id" in b}  # fmt: skip


def missing_answers(session_dirs: Iterable[Path]) -> list[Entry]:
    """One row per missing answer: participant, session, step, index, attempt,
    measure, item ("" when the whole measure is missing), why."""
    out: list[Entry] = []
    for folder in session_dirs:
        s = read_session(folder)
        who = {"participant": s.participant(), "session": folder.name}
        by_block = _after_trial(folder / "protocol.yaml")
        after = {int(t["index"]): by_block.get(str(t.get("block")), [])
                 for t in s.manifest.get("plan", []) if isinstance(t, dict)}  # fmt: skip
        asked: set[tuple[int, int, str]] = set()
        for e in s.journal:
            if e.get("event") in ("measure", "measure_missing") and e.get("step") == "after_trial":
                asked.add((int(e.get("index", 0)), int(e.get("attempt", 0)), str(e["measure"])))
            if e.get("event") == "measure_missing":
                out.append({**who, **{k: e.get(k) for k in ("step", "index", "attempt",
                                                             "measure", "item")},
                            "why": e.get("reason") or "missing"})  # fmt: skip
        for e in s.journal:
            if e.get("event") != "trial_end":
                continue
            if (e.get("outcome"), e.get("stop_reason")) in CUT_OFF:
                continue
            index, attempt = int(e["index"]), int(e["attempt"])
            for measure in after.get(index, []):
                if (index, attempt, measure) not in asked:
                    why = "not answered (the session ended before it was)"
                    out.append({**who, "step": "after_trial", "index": index,
                                "attempt": attempt, "measure": measure, "item": "",
                                "why": why})  # fmt: skip
    return out
