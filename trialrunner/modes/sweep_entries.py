"""A sweep session's attempts as ``summarize`` reports them, with the measures asked.

``attempt_entry`` runs an attempt's in-memory ``Recording`` through the analysis
code of ``summarize`` (``streams_from_recording``, ``summarize_attempt``), so a
sweep's figures are the summary's figures; ``mark_final`` marks each trial's last
attempt; ``add_measures`` puts the numeric answers asked after a trial into that
attempt's entry (``measures``), so a sweep can rehearse a measure's analysis.
"""

from __future__ import annotations

from typing import Any

from trialrunner.analysis.attempt import DRESSING_FAILURES, summarize_attempt
from trialrunner.analysis.read import Recording
from trialrunner.analysis.streams import streams_from_recording
from trialrunner.analysis.summary import spec_fields

Entry = dict[str, Any]


def attempt_entry(rec: Recording, success: frozenset[str]) -> Entry:
    """One attempt as ``summarize`` reports it (its ``trials`` entries' fields)."""
    streams = streams_from_recording(rec)
    summary = summarize_attempt(streams)
    spec = streams.spec
    dressing = summary["outcome"] not in DRESSING_FAILURES
    return {
        "index": spec.get("index"),
        "attempt": streams.attempt,
        **spec_fields(spec),
        **summary,
        "success": (summary["outcome"] in success) if dressing else None,
    }


def mark_final(entries: list[Entry]) -> None:
    """Each trial's last attempt is ``final`` (as in the summary)."""
    last: dict[int, int] = {}
    for e in entries:
        last[e["index"]] = max(last.get(e["index"], 0), e["attempt"])
    for e in entries:
        e["final"] = e["attempt"] == last[e["index"]]


def measure_column(measure: str, item: str) -> str:
    """A measure's answers as an attempt column: ``comfort`` for a one-item measure
    named like its item, else ``measure.item``."""
    return measure if item == measure else f"{measure}.{item}"


def add_measures(entries: list[Entry], journal: list[dict[str, Any]]) -> None:
    """The numeric answers asked after a trial, as columns of that attempt's entry, so a
    sweep's table and power analysis can rehearse a measure's analysis (with the
    protocol's response model; without one the simulated answers carry no signal)."""
    by_attempt = {(e["index"], e["attempt"]): e for e in entries}
    for e in journal:
        if e.get("event") != "measure" or e.get("value_kind") != "number":
            continue
        entry = by_attempt.get((e.get("index"), e.get("attempt")))
        if entry is not None:
            entry.setdefault("measures", {})[measure_column(e["measure"], e["item"])] = e["number"]
