"""Results by any factors of a format ``/2`` protocol, and the participants' measures.

``by_factors(doc, names)`` groups the summary's final attempts (of kind ``trial``)
by the values of the named factors (each trial's spec carries them; ``method``,
``start_height_cm``, ``condition``, ``block``, ``group``, ``session_number`` and
``vocabulary`` (which outcome question, format /2.1)
always work) and gives, per cell: attempts, successes (the protocol's success
answers), force stops, contacts, capacitive tracking error, and the mean of every
numeric measure answered after those trials (and after a block whose trials all
fall in the cell, such as a questionnaire after each arm's block when grouping by
side). ``measure_answers`` reads every
``measure`` entry of the sessions' journals.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from trialrunner.analysis.sessions import read_session
from trialrunner.inputs.protocol.measures import NASA_TLX_SUBSCALES

Entry = dict[str, Any]
BUILT_IN = ("method", "start_height_cm", "condition", "block", "group", "session_number",
            "vocabulary")  # fmt: skip
MEASURE_COLUMNS = ("participant", "session", "session_number", "step", "block", "index",
                   "attempt", "measure", "item", "item_type", "value", "answered_by")  # fmt: skip
TLX_ITEMS = {s for s, *_ in NASA_TLX_SUBSCALES}


def factor_value(trial: Entry, name: str) -> Any:
    factors = trial.get("factors") or {}
    if name in factors:
        return factors[name]
    return trial.get(name)


def known_factors(trials: Iterable[Entry]) -> list[str]:
    names = list(BUILT_IN)
    for t in trials:
        names += [k for k in (t.get("factors") or {}) if k not in names]
    return names


def measure_answers(session_dirs: Iterable[Path]) -> list[Entry]:
    """Every answered measure item in the sessions' journals, in order."""
    out: list[Entry] = []
    for folder in session_dirs:
        s = read_session(folder)
        protocol = s.protocol()
        modelled = {name for name, m in (protocol.measures if protocol else {}).items()
                    if getattr(m, "simulation", None) is not None}  # fmt: skip
        amended = _measure_amendments(s.journal)
        for e in s.journal:
            if e.get("event") != "measure":
                continue
            value = e.get("number") if e.get("value_kind") == "number" else e.get("text")
            simulated = e.get("answered_by") == "simulator"
            out.append({"participant": s.participant(), "session": folder.name,
                        "session_number": e.get("session", 1),
                        **{k: e.get(k) for k in ("step", "block", "index", "attempt", "measure",
                                                 "item", "item_type", "answered_by")},
                        "value": value,
                        # a simulated answer follows the trial only with a response model
                        "signal": (e.get("measure") in modelled) if simulated else None,
                        })  # fmt: skip
            where = tuple(e.get(k) for k in ("step", "index", "attempt", "measure", "item"))
            if where in amended:  # changed by the operator (the original stays in the journal)
                out[-1].update(value=amended[where], amended_from=value)
    out += _raw_tlx(out)
    return out


def _measure_amendments(journal: list[Entry]) -> dict[tuple[Any, ...], Any]:
    """(step, index, attempt, measure, item) → the amended value (journal order: last wins)."""
    out: dict[tuple[Any, ...], Any] = {}
    for e in journal:
        if e.get("event") == "deviation" and e.get("kind") == "measure_amendment":
            key = tuple(e.get(k) for k in ("step", "index", "attempt", "measure", "item"))
            out[key] = e.get("amended")
    return out


def _raw_tlx(answers: list[Entry]) -> list[Entry]:
    """The raw TLX score (mean of the six subscales) of each completed questionnaire."""
    groups: dict[tuple[Any, ...], dict[str, float]] = {}
    first: dict[tuple[Any, ...], Entry] = {}
    for a in answers:
        if a["item"] in TLX_ITEMS and isinstance(a["value"], int | float):
            key = (a["participant"], a["session"], a["step"], a["index"], a["attempt"],
                   a["measure"])  # fmt: skip
            groups.setdefault(key, {})[a["item"]] = float(a["value"])
            first.setdefault(key, a)
    return [
        {**first[k], "item": "raw_tlx", "value": sum(v.values()) / len(v)}
        for k, v in groups.items()
        if len(v) == len(TLX_ITEMS)
    ]


def _mean(xs: Iterable[float | None]) -> float | None:
    vals = [x for x in xs if x is not None and math.isfinite(x)]
    return sum(vals) / len(vals) if vals else None


def by_factors(doc: Entry, names: list[str]) -> list[Entry]:
    """One row per combination of the named factors' values (see the module doc)."""
    trials = [t for t in doc["trials"] if t.get("final") and t.get("kind") == "trial"]
    answers = doc.get("measures", [])
    cells: dict[tuple[Any, ...], list[Entry]] = {}
    for t in trials:
        cells.setdefault(tuple(factor_value(t, n) for n in names), []).append(t)
    whole_blocks = _whole_blocks(cells)
    rows = []
    for key in sorted(cells, key=lambda k: tuple(level_key(v) for v in k)):
        group = cells[key]
        judged = [t for t in group if t.get("success") is not None]
        row: Entry = dict(zip(names, key, strict=True))
        row.update(
            attempts_n=len(group),
            success_count=sum(1 for t in judged if t["success"]),
            success_fraction=(sum(1 for t in judged if t["success"]) / len(judged))
            if judged
            else None,
            force_stops_n=sum(1 for t in group if t.get("stop_reason") == "force_limit"),
            contact_count=sum(t.get("contact_count") or 0 for t in group),
            tracking_error_mean_cm=_mean(t.get("tracking_error_mean_cm") for t in group),
            # in the study's own words (missed / caught / good …), not success counts only
            outcome_counts=_outcome_counts(group),
        )
        row["measures"] = _cell_measures(group, answers, whole_blocks.get(key, set()))
        rows.append(row)
    return rows


def level_key(value: Any) -> tuple[int, float, str]:
    """Numbers first, in numeric order (5 before 10), then names, then none."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return (0, float(value), "")
    return (2, 0.0, "") if value is None else (1, 0.0, str(value))


def _outcome_counts(group: list[Entry]) -> dict[str, int]:
    out: dict[str, int] = {}
    for t in group:
        out[str(t.get("outcome"))] = out.get(str(t.get("outcome")), 0) + 1
    return dict(sorted(out.items()))


def _whole_blocks(
    cells: dict[tuple[Any, ...], list[Entry]],
) -> dict[tuple[Any, ...], set[tuple[Any, ...]]]:
    """Per cell, the (participant, session, block) whose trials all fall in it: the
    measures asked after such a block describe that cell (e.g. the TLX of one arm)."""
    where: dict[tuple[Any, ...], set[tuple[Any, ...]]] = {}
    for key, group in cells.items():
        for t in group:
            where.setdefault((t["participant"], t["session"], t["block"]), set()).add(key)
    out: dict[tuple[Any, ...], set[tuple[Any, ...]]] = {}
    for block, keys in where.items():
        if len(keys) == 1:
            out.setdefault(next(iter(keys)), set()).add(block)
    return out


def _cell_measures(
    group: list[Entry], answers: list[Entry], blocks: set[tuple[Any, ...]]
) -> dict[str, float | None]:
    """Means of the numeric answers given after this cell's attempts, and after blocks
    wholly inside it."""
    keys = {(t["participant"], t["session"], t["index"], t["attempt"]) for t in group}
    values: dict[str, list[float]] = {}
    for a in answers:
        k = (a["participant"], a["session"], a["index"], a["attempt"])
        after_block = not a["index"] and (a["participant"], a["session"], a["block"]) in blocks
        if (k in keys or after_block) and isinstance(a["value"], int | float):
            values.setdefault(f"{a['measure']}.{a['item']}" if a["measure"] != a["item"]
                              else a["measure"], []).append(float(a["value"]))  # fmt: skip
    return {name: _mean(v) for name, v in sorted(values.items())}


def write_measures_csv(answers: list[Entry], out_dir: Path) -> Path:
    """``measures.csv``: a row per answered item (written whole, then renamed)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(MEASURE_COLUMNS)
    for a in answers:
        w.writerow(["" if a.get(c) is None else a.get(c) for c in MEASURE_COLUMNS])
    path = out_dir / "measures.csv"
    tmp = path.with_suffix(".csv.tmp")
    tmp.write_text(buf.getvalue(), encoding="utf-8")
    os.replace(tmp, path)
    return path


def measure_means(answers: list[Entry]) -> list[Entry]:
    """Per measure item: answers, participants and the mean (numeric items)."""
    groups: dict[tuple[str, str], list[Entry]] = {}
    for a in answers:
        groups.setdefault((a["measure"], a["item"]), []).append(a)
    rows = []
    for (measure, item), group in sorted(groups.items()):
        nums = [float(a["value"]) for a in group if isinstance(a["value"], int | float)]
        rows.append({"measure": measure, "item": item, "answers_n": len(group),
                     "participants_n": len({a["participant"] for a in group}),
                     "mean": _mean(nums),
                     "answered_by": sorted({str(a["answered_by"]) for a in group}),
                     # simulated answers without a response model carry no signal
                     "no_signal": any(a.get("signal") is False for a in group)})  # fmt: skip
    return rows
