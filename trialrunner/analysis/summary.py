"""The study summary document, from recordings only: trials, participants, study.

``summarize_sessions(paths)`` reads every session folder at or below ``paths`` and
returns ``{"format", "sessions", "trials", "participants", "study"}`` (JSON-ready;
every key names its unit: ``_cm``, ``_s``, ``_n``, ``_count``, ``_fraction``).

Which attempts count where:
- the design table (success by start height × method) uses the *final* attempt of
  each planned ``trial``-kind, recorded trial whose outcome is a dressing result (not
  aborted / fault / interrupted); earlier attempts are kept and listed, not counted;
- contacts are counted over every final attempt of kind ``trial`` and ``demo``
  (practice and calibration sweeps touch the arm on purpose or are not analysed);
- tracking error by condition uses final attempts with the capacitive law
  (``capacitive_pd``) of kind ``trial`` and ``demo``: open loop does not track.
A success is an outcome the session's protocol copy (``protocol.yaml``) marks
``success: true`` (the paper's "arm and shoulder in the sleeve"), else ``success``.
Study figures are mean ± SD (ddof=1) over participants of each participant's figure.

One summary covers one protocol (study id and protocol hash; ``protocol`` in the
document): a folder holding sessions of several is refused unless ``study`` picks
one. An outcome the operator amended (a ``deviation`` of kind ``amendment``) counts
as amended; ``amended_from`` keeps the original. A planned trial is done when it
needs no further attempt under its repeat policy (a halted trial never repeated is
not). What the operator did (notes, redos, halts and by whom, pauses, stop
acknowledgements, amendments, ending early) is in each session's ``operator``.
"""

from __future__ import annotations

import contextlib
import math
import os
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from trialrunner.analysis.attempt import DRESSING_FAILURES, summarize_attempt
from trialrunner.analysis.by_factor import measure_answers
from trialrunner.analysis.missing import missing_answers
from trialrunner.analysis.read import load_recording
from trialrunner.analysis.render import render_summary
from trialrunner.analysis.sessions import SessionFolder, find_sessions, read_session
from trialrunner.analysis.streams import streams_from_recording
from trialrunner.errors import InputError

__all__ = ["FORMAT", "render_summary", "summarize_sessions"]

FORMAT = "trialrunner.summary/1"
TOPICS = ("/trial", "/ft", "/capacitance", "/controller", "/sim/truth")
LAZY = ("/ee_pose",)  # the summary needs 3 poses of each attempt (distance along the arm)
ANALYSED_KINDS = ("trial", "demo")
CONDITION_ORDER = ("static", "tilt", "long-sleeve", "cardigan")
Entry = dict[str, Any]


NOT_A_STOP = (None, "completed", "interrupted")
# the protocol's repeat defaults, for an attempt whose recording lost its spec
DEFAULT_REPEAT_WHEN, DEFAULT_MAX_ATTEMPTS = ("aborted", "fault", "interrupted"), 3


def halted_by(stop_reason: str | None) -> str | None:
    """Who stopped the attempt: the operator's halt key, or the safety monitor."""
    if stop_reason in NOT_A_STOP:
        return None
    return "operator" if stop_reason == "operator" else "safety monitor"


def _amendments(session: SessionFolder) -> dict[tuple[int, int], Entry]:
    out: dict[tuple[int, int], Entry] = {}
    for e in session.journal:
        if e.get("event") == "deviation" and e.get("kind") == "amendment":
            out[int(e["index"]), int(e["attempt"])] = e  # journal order: the last wins
    return out


# The trial-spec fields every attempt entry carries (summaries and sweep tables alike).
SPEC_FIELDS = ("block", "kind", "method", "law", "start_height_cm", "condition", "recorded",
               "repetition", "location_cm")  # fmt: skip


def spec_fields(spec: dict[str, Any]) -> dict[str, Any]:
    return {key: spec.get(key) for key in SPEC_FIELDS}


def _trial_entry(
    session: SessionFolder, index: int, attempt: int, path: Path, success: frozenset[str]
) -> Entry:
    rec = load_recording(path, TOPICS, lazy=LAZY)
    streams = streams_from_recording(rec)
    summary = summarize_attempt(streams)
    journal = session.journal_ends().get((index, attempt))
    read_error = rec.error
    if rec.empty and journal is not None:  # e.g. a retry on a full disk: nothing to read
        read_error = None  # the journal says how it ended; listed in ``empty_files``
    if not summary["ended"] and journal is not None:
        # The file was cut before its end marker; the journal knows how it ended.
        summary["outcome"] = journal.get("outcome") or summary["outcome"]
        summary["stop_reason"] = journal.get("stop_reason") or summary["stop_reason"]
    amended = _amendments(session).get((index, attempt))
    summary["amended_from"] = None
    summary["amendment_reason"] = None
    if amended is not None:
        summary["amended_from"] = summary["outcome"]
        summary["amendment_reason"] = amended.get("reason")
        summary["outcome"] = str(amended["amended"])
    summary["halted_by"] = halted_by(summary["stop_reason"])
    spec = streams.spec or session.planned(index)  # a file torn before its start marker
    policy = spec.get("repeat")
    repeat: dict[str, Any] = policy if isinstance(policy, dict) else {}
    when = tuple(repeat.get("when", DEFAULT_REPEAT_WHEN))
    summary["_repeat"] = (when, int(repeat.get("max_attempts", DEFAULT_MAX_ATTEMPTS)))
    dressing = summary["outcome"] not in DRESSING_FAILURES
    return {
        "participant": session.participant(),
        "session": session.path.name,
        "index": int(spec.get("index", index)),
        "attempt": attempt,
        **spec_fields(spec),
        # format /2: which of the participant's sessions, the group, every factor's value
        "session_number": spec.get("session", 1),
        "group": spec.get("group"),
        "factors": spec.get("factors") or {},
        # format /2.1: which question's words the outcome is in (a block's own, or not)
        "vocabulary": spec.get("vocabulary") or "outcome_question",
        "file": path.name,
        "read_error": read_error,
        "empty_file": rec.empty,
        **summary,
        "success": (summary["outcome"] in success) if dressing else None,
    }


def _mark_final(entries: list[Entry]) -> None:
    last: dict[tuple[str, str, int], int] = {}
    for e in entries:
        key = (e["participant"], e["session"], e["index"])
        last[key] = max(last.get(key, 0), e["attempt"])
    for e in entries:
        e["final"] = e["attempt"] == last[(e["participant"], e["session"], e["index"])]


def needs_attempt(outcomes: list[str], when: tuple[str, ...], max_attempts: int) -> bool:
    """The session's rule (``trialrunner.session.session.needs_attempt``) on recorded outcomes:
    the last outcome is final unless the repeat policy asks again; an ``interrupted``
    attempt (a crash, the session's interruption) is always attempted again and does
    not use up ``max_attempts``."""
    if not outcomes:
        return True
    last = outcomes[-1]
    if last == "interrupted":
        return True
    if last not in when:
        return False
    used = sum(1 for o in outcomes if o != "interrupted")
    return used < max_attempts


def _done_n(trials: list[Entry]) -> int:
    by_index: dict[int, list[Entry]] = {}
    for t in sorted(trials, key=lambda t: t["attempt"]):
        by_index.setdefault(t["index"], []).append(t)
    done = 0
    for attempts in by_index.values():
        when, most = attempts[-1]["_repeat"]
        if attempts[-1]["ended"] and not needs_attempt(
            [a["outcome"] for a in attempts], when, most
        ):
            done += 1
    return done


def _operator(s: SessionFolder, trials: list[Entry]) -> Entry:
    """What the operator did in the session, from its journal and recordings."""
    notes, redos, amendments, acks, pauses, ends = [], [], [], [], [], []
    for e in s.journal:
        event, kind = e.get("event"), e.get("kind")
        if event == "note" and kind is None:
            notes.append({k: e.get(k) for k in ("text", "during_trial", "index", "attempt")})
        elif event == "note" and kind == "stop_acknowledged":
            acks.append({"stop_reason": e.get("stop_reason"), "by": e.get("by", "operator")})
        elif event == "note" and kind == "pause_end":
            pauses.append({"paused_s": e.get("paused_s")})
        elif event == "deviation" and kind == "redo":
            redos.append({"index": e.get("index"), "reason": e.get("reason")})
        elif event == "deviation" and kind == "amendment":
            amendments.append(
                {k: e.get(k) for k in ("index", "attempt", "original", "amended", "reason")}
            )
        elif event == "deviation" and kind in ("end_early", "interrupted"):
            ends.append({"kind": kind, "reason": e.get("reason"), "remaining": e.get("remaining")})
    if s.journal and not ends and not any(e.get("event") == "session_end" for e in s.journal):
        # No session_end: stopped from outside (Ctrl-C, a crash, power loss), resumable.
        ends.append({"kind": "interrupted", "remaining": None,
                     "reason": "the session was not ended: resume it"})  # fmt: skip
    halts = [
        {"index": t["index"], "attempt": t["attempt"], "by": t["halted_by"],
         "stop_reason": t["stop_reason"]}
        for t in trials if t["halted_by"] is not None
    ]  # fmt: skip
    return {
        "notes": notes,
        "redos": redos,
        "amendments": amendments,
        "halts": halts,
        "pauses": pauses,
        "paused_total_s": sum(float(p["paused_s"] or 0.0) for p in pauses),
        "stop_acknowledgements": acks,
        "ended_early": ends,
    }


def _session_entry(s: SessionFolder, trials: list[Entry], root: Path) -> Entry:
    return {
        "participant": s.participant(),
        "session": s.path.name,
        "path": str(_relative(s.path, root)),
        "status": "complete" if s.complete else "partial",
        "planned_n": s.planned_n,
        "finished_n": _done_n(trials),
        "journal_torn": s.journal_torn,
        "journal_problems": s.journal_problems,
        "attempts_n": len(trials),
        "repeated_n": sum(1 for t in trials if not t["final"]),
        "attempt_outcomes": _counts(t["outcome"] for t in trials),
        "torn_files": [t["file"] for t in trials if t["torn"]],
        # 0 bytes, ended in the journal (e.g. a fault on a full disk): nothing recorded
        "empty_files": [t["file"] for t in trials if t["empty_file"] and not t["read_error"]],
        "missing_files": sorted(
            str(e["file"])
            for e in s.journal_ends().values()
            if e.get("file") and not (s.path / str(e["file"])).is_file()
        ),
        "protocol_sha256": s.manifest.get("protocol_sha256"),
        "operator": _operator(s, trials),
        "stopping_rules": _rules_fired(s),
    }


def _rules_fired(s: SessionFolder) -> list[Entry]:
    """Each stopping rule that ended a block or the session, and the trials it skipped."""
    return [
        {"rule": e.get("rule"), "scope": e.get("scope"), "after_trial": e.get("index"),
         "skipped_n": len(e.get("skipped") or []), "reason": e.get("reason")}
        for e in s.journal
        if e.get("event") == "deviation" and e.get("kind") == "stopping_rule"
    ]  # fmt: skip


def _vocabularies(trials: list[Entry]) -> list[Entry]:
    """Outcome counts per question's words (final attempts of recorded trials): a study
    whose blocks ask their own questions (format /2.1) is summarized in each's words."""
    groups: dict[str, list[Entry]] = {}
    for t in trials:
        if t["final"] and t["kind"] == "trial" and t["recorded"] is not False:
            groups.setdefault(t.get("vocabulary") or "outcome_question", []).append(t)
    out = []
    for name, group in groups.items():
        judged = [t for t in group if t["success"] is not None]
        out.append({
            "vocabulary": name,
            "blocks": sorted({str(t["block"]) for t in group}),
            "n": len(group),
            "outcome_counts": _counts(str(t["outcome"]) for t in group),
            "success_count": sum(1 for t in judged if t["success"]),
        })  # fmt: skip
    return out


def _counts(values: Iterable[str]) -> dict[str, int]:
    out: dict[str, int] = {}
    for v in values:
        out[v] = out.get(v, 0) + 1
    return dict(sorted(out.items()))


def _relative(path: Path, root: Path) -> Path:
    try:
        return path.relative_to(root)
    except ValueError:
        return path


def _mean(xs: Iterable[float | None]) -> float | None:
    vals = [x for x in xs if x is not None and math.isfinite(x)]
    return sum(vals) / len(vals) if vals else None


def _mean_sd(xs: Iterable[float | None]) -> dict[str, float | int | None]:
    vals = [x for x in xs if x is not None and math.isfinite(x)]
    if not vals:
        return {"mean": None, "sd": None, "n": 0}
    mean = sum(vals) / len(vals)
    sd = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else None
    return {"mean": mean, "sd": sd, "n": len(vals)}


def _design_rows(trials: list[Entry]) -> list[Entry]:
    cells: dict[tuple[str, float], list[Entry]] = {}
    for t in trials:
        if (
            t["final"]
            and t["kind"] == "trial"
            and t["recorded"] is not False
            and t["success"] is not None
        ):
            cells.setdefault((t["method"], t["start_height_cm"]), []).append(t)
    rows = []
    for (method, height), results in sorted(cells.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        outcomes = [t["outcome"] for t in results]
        rows.append(
            {
                "method": method,
                "start_height_cm": height,
                "n": len(results),
                "success_count": sum(1 for t in results if t["success"]),
                "outcome_counts": {o: outcomes.count(o) for o in sorted(set(outcomes))},
                "success_fraction": sum(1 for t in results if t["success"]) / len(results),
            }
        )
    return rows


def _analysed(trials: list[Entry]) -> list[Entry]:
    return [t for t in trials if t["final"] and t["kind"] in ANALYSED_KINDS]


def _contacts(trials: list[Entry]) -> Entry:
    used = _analysed(trials)
    durations = [c["duration_s"] for t in used for c in t["contacts"]]
    forces = [c["peak_force_n"] for t in used for c in t["contacts"] if c["peak_force_n"]]
    return {
        "attempts_n": len(used),
        "contact_count": sum(t["contact_count"] for t in used),
        "attempts_with_contact_n": sum(1 for t in used if t["contact_count"]),
        "contact_max_duration_s": max(durations, default=None),
        "contact_mean_duration_s": _mean(durations),
        "contact_max_force_n": max(forces, default=None),
        "peak_force_max_n": max((t["peak_force_n"] or 0.0 for t in used), default=None),
        "force_stops_n": sum(1 for t in used if t["stop_reason"] == "force_limit"),
    }


def _condition_key(c: str | None) -> tuple[int, str]:
    c = c or ""
    return (CONDITION_ORDER.index(c) if c in CONDITION_ORDER else len(CONDITION_ORDER), c)


TRACKING_KEYS = (
    "tracking_error_mean_cm",
    "tracking_error_rms_cm",
    "within_1cm_fraction",
    "true_tracking_error_mean_cm",
)


def _tracking(trials: list[Entry]) -> list[Entry]:
    by_condition: dict[str, list[Entry]] = {}
    for t in _analysed(trials):
        if t["law"] == "capacitive_pd":
            by_condition.setdefault(t["condition"], []).append(t)
    rows = []
    for condition in sorted(by_condition, key=_condition_key):
        group = by_condition[condition]
        row: Entry = {"condition": condition, "attempts_n": len(group)}
        row.update({k: _mean(t[k] for t in group) for k in TRACKING_KEYS})
        row["contact_count"] = sum(t["contact_count"] for t in group)
        rows.append(row)
    return rows


def _participants(trials: list[Entry], sessions: list[Entry]) -> list[Entry]:
    out = []
    for pid in sorted({t["participant"] for t in trials} | {s["participant"] for s in sessions}):
        mine = [t for t in trials if t["participant"] == pid]
        out.append(
            {
                "participant": pid,
                "sessions_n": sum(1 for s in sessions if s["participant"] == pid),
                "attempts_n": len(mine),
                "complete": all(
                    s["status"] == "complete" for s in sessions if s["participant"] == pid
                ),
                "design": _design_rows(mine),
                "contacts": _contacts(mine),
                "tracking": _tracking(mine),
            }
        )
    return out


def _across(
    participants: list[Entry], rows: Callable[[Entry], list[Entry]], key: Callable[[Entry], Any]
) -> dict[Any, list[Entry]]:
    cells: dict[Any, list[Entry]] = {}
    for p in participants:
        for row in rows(p):
            cells.setdefault(key(row), []).append(row)
    return cells


def _study(participants: list[Entry]) -> Entry:
    design = []
    cells = _across(
        participants, lambda p: p["design"], lambda r: (r["start_height_cm"], r["method"])
    )
    for (height, method), rows in sorted(cells.items()):
        outcomes: dict[str, int] = {}
        for r in rows:
            for o, n in r["outcome_counts"].items():
                outcomes[o] = outcomes.get(o, 0) + n
        design.append(
            {
                "method": method,
                "start_height_cm": height,
                "participants_n": len(rows),
                "n": sum(r["n"] for r in rows),
                "success_count": sum(r["success_count"] for r in rows),
                "outcome_counts": dict(sorted(outcomes.items())),
                "success_fraction": _mean_sd(r["success_fraction"] for r in rows),
            }
        )
    tracking = []
    cond = _across(participants, lambda p: p["tracking"], lambda r: r["condition"])
    for condition in sorted(cond, key=_condition_key):
        rows = cond[condition]
        entry: Entry = {"condition": condition, "participants_n": len(rows)}
        entry.update({k: _mean_sd(r[k] for r in rows) for k in TRACKING_KEYS})
        entry["contact_count"] = _mean_sd(r["contact_count"] for r in rows)
        tracking.append(entry)
    contacts = [p["contacts"] for p in participants]
    return {
        "participants_n": len(participants),
        "design": design,
        "tracking": tracking,
        "contacts": {
            "contact_count": _mean_sd(c["contact_count"] for c in contacts),
            "attempts_n": sum(c["attempts_n"] for c in contacts),
            "contact_total_count": sum(c["contact_count"] for c in contacts),
            "contact_max_duration_s": max(
                (c["contact_max_duration_s"] for c in contacts if c["contact_max_duration_s"]),
                default=None,
            ),
            "contact_max_force_n": max(
                (c["contact_max_force_n"] for c in contacts if c["contact_max_force_n"]),
                default=None,
            ),
            "peak_force_max_n": max(
                (c["peak_force_max_n"] for c in contacts if c["peak_force_max_n"] is not None),
                default=None,
            ),
            "force_stops_n": sum(c["force_stops_n"] for c in contacts),
        },
    }


def _summarize_session(folder: Path, root: Path) -> tuple[list[Entry], Entry]:
    session = read_session(folder)
    success = session.success_outcomes()
    mine = [_trial_entry(session, i, a, f, success) for i, a, f in session.attempts]
    _mark_final(mine)
    entry = _session_entry(session, mine, root)
    for t in mine:
        del t["_repeat"]
    return mine, entry


def _workers(sessions: int) -> int:
    """Processes for reading: one per core (at most 8), only when sessions outnumber them."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, min(cores or 1, 8, sessions // 2))


def _protocol_key(info: dict[str, str | None]) -> tuple[str, str]:
    return (info["study_id"] or "?", info["sha256"] or "?")


def select_protocol(
    folders: list[Path], study: str | None = None
) -> tuple[list[Path], dict[str, Any] | None]:
    """The sessions of one protocol and which it is; an ``InputError`` listing them if
    ``folders`` hold several and ``study`` (``ID`` or ``ID@HASHPREFIX``) does not pick one."""
    groups: dict[tuple[str, str], list[Path]] = {}
    infos: dict[tuple[str, str], dict[str, str | None]] = {}
    for f in folders:
        info = read_session(f).protocol_info()
        key = _protocol_key(info)
        groups.setdefault(key, []).append(f)
        infos[key] = info
    if study is not None:
        sid, _, prefix = study.partition("@")
        groups = {k: v for k, v in groups.items() if k[0] == sid and k[1].startswith(prefix)}
        if not groups:
            raise InputError(
                f"--study {study}: no sessions of that study here ({_listing(infos, None)})"
            )
    if len(groups) > 1:
        raise InputError(
            "these folders hold sessions of more than one protocol, and a summary pools "
            f"only one: {_listing(infos, groups)}. Pick one with --study ID "
            "(or --study ID@HASH when one study has several protocol versions)."
        )
    if not groups:
        return [], None
    ((key, chosen),) = groups.items()
    return chosen, {**infos[key], "sessions_n": len(chosen)}


def _listing(
    infos: dict[tuple[str, str], dict[str, str | None]],
    groups: dict[tuple[str, str], list[Path]] | None,
) -> str:
    keys = sorted(infos if groups is None else groups)
    parts = []
    for key in keys:
        info = infos[key]
        n = "" if groups is None else f", {len(groups[key])} session(s)"
        parts.append(f"{key[0]} v{info['version'] or '?'} (sha256 {key[1][:12]}{n})")
    return "; ".join(parts)


def summarize_sessions(
    paths: list[Path],
    workers: int | None = None,
    study: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """The summary document of every session at or below ``paths`` (see module doc).

    Sessions are read in ``workers`` processes (default: one per core when there are
    at least two sessions per core); the document does not depend on it. ``progress``
    gets (sessions read, sessions) as each is read.
    """
    folders, protocol = select_protocol(find_sessions(paths), study)
    resolved = [p.resolve() for p in paths]
    root = Path(os.path.commonpath(resolved)) if resolved else Path.cwd()
    if root in folders:
        root = root.parent  # a single session: show its own folder name
    n = _workers(len(folders)) if workers is None else max(1, workers)
    say = progress or (lambda done, total: None)
    say(0, len(folders))
    results = []
    with contextlib.ExitStack() as stack:
        if n > 1:
            pool = stack.enter_context(ProcessPoolExecutor(max_workers=n))
            each = pool.map(_summarize_session, folders, [root] * len(folders))
        else:
            each = (_summarize_session(f, root) for f in folders)
        for result in each:
            results.append(result)
            say(len(results), len(folders))
    trials = [t for mine, _ in results for t in mine]
    sessions = [s for _, s in results]
    participants = _participants(trials, sessions)
    return {
        "format": FORMAT,
        "protocol": protocol,
        "sessions": sessions,
        "trials": trials,
        "participants": participants,
        "study": _study(participants),
        "outcomes": _vocabularies(trials),  # per question's words (several in format /2.1)
        "measures": measure_answers(folders),  # every answered item (format /2 protocols)
        "measures_missing": missing_answers(folders),  # declined, left, cut off (format /2)
    }
