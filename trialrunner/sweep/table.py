"""The sweep's tidy table: one row per point × participant × attempt.

Columns: ``point``, one column per axis (its level; a list level as JSON text),
then the attempt as ``summarize`` reports it: participant, trial index, attempt,
whether it is the trial's final attempt, block, kind, method, control law, start
height, condition, recorded, outcome, success (None for an aborted, faulted or
interrupted attempt: not a dressing result), stop reason, peak |F|, force-stop
time, tracking error (mean and RMS |d − d_desired| after settling; against the
simulator's truth too), contacts (count, largest force), distance along the arm and
duration. Every attempt is a row — practice, calibration, repeated attempts — so
filter by ``kind`` and ``final`` the way the summary does.

Rows are ordered by point, participant, trial index and attempt, whatever order the
tasks finished in. Parquet needs pyarrow (extra ``parquet``).
"""

from __future__ import annotations

import csv
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from trialrunner.errors import InputError

ATTEMPT_COLUMNS = (
    "index",
    "attempt",
    "final",
    "block",
    "kind",
    "method",
    "law",
    "start_height_cm",
    "condition",
    "recorded",
    "outcome",
    "success",
    "stop_reason",
    "peak_force_n",
    "force_stop_time_s",
    "tracking_error_mean_cm",
    "tracking_error_rms_cm",
    "true_tracking_error_mean_cm",
    "contact_count",
    "contact_max_force_n",
    "distance_along_arm_cm",
    "duration_s",
)
TRACKING = ("tracking_error_mean_cm", "tracking_error_rms_cm", "true_tracking_error_mean_cm")
Row = dict[str, Any]


# The data dictionary (``columns.md`` in every sweep folder): column → (unit, meaning).
DICTIONARY: dict[str, tuple[str, str]] = {
    "point": ("", "the point's number, in design order (sweep.json lists its levels)"),
    "replicate": ("", "which simulated study at this point (1 … replicates)"),
    "seed": (
        "",
        "the replicate's seed: participants, plans and the world derive from it "
        "(replicate 1: the sweep's seed)",
    ),
    "participant": (
        "",
        "simulated participant SIM01 …; the same person at every point of a replicate",
    ),
    "index": ("", "trial index in the session's plan"),
    "attempt": ("", "attempt number of that trial (1, 2, …)"),
    "final": ("", "true for the trial's last attempt (what the summaries count)"),
    "block": ("", "the protocol block"),
    "kind": ("", "practice, trial, demo or calibration"),
    "method": ("", "the method (open_loop, capacitive, …)"),
    "law": ("", "the control law (open_loop, capacitive_pd, calibration_sweep)"),
    "start_height_cm": ("cm", "planned start height above the fist"),
    "condition": ("", "the trial's condition (demo name, calibration place …)"),
    "recorded": ("", "false for trials the protocol marks as not recorded"),
    "outcome": (
        "",
        "the recorded answer (success, caught, missed …; aborted, fault, "
        "interrupted when the attempt did not run to an answer)",
    ),
    "success": (
        "",
        "the outcome is one of the protocol's success answers; empty when "
        "the attempt has no dressing result (aborted, fault, interrupted) or no "
        "outcome question (calibration)",
    ),
    "stop_reason": ("", "completed, force_limit, … (docs/safety.md)"),
    "peak_force_n": ("N", "peak tared |F| over the control phase"),
    "force_stop_time_s": ("s", "time of the first over-limit sample of a force stop"),
    "tracking_error_mean_cm": (
        "cm",
        "mean |d − d_desired| after the settling window; "
        "capacitive_pd law only (empty otherwise: no set point)",
    ),
    "tracking_error_rms_cm": ("cm", "RMS of the same"),
    "true_tracking_error_mean_cm": ("cm", "the same against the simulator's true distance"),
    "contact_count": ("", "contact events (estimate below the contact threshold)"),
    "contact_max_force_n": ("N", "largest |F| during a contact event"),
    "distance_along_arm_cm": ("cm", "how far the pull came along the arm"),
    "duration_s": ("s", "the attempt's length"),
    "dropped_out_before": (
        "",
        "the trial index before which this participant withdrew "
        "(behaviour.p_dropout_per_trial); empty if they completed",
    ),
}


MEASURE_MEANING = (
    "the numeric answer asked after this attempt (`measure` or `measure.item`): drawn "
    "from the protocol's response model, or uniform (no signal) where it declares none"
)


def measure_columns(points: Iterable[dict[str, Any]]) -> list[str]:
    """The measure columns the attempts carry (``comfort``, ``tlx.effort`` …), sorted."""
    found = {c for doc in points for part in doc["participants"] for e in part["attempts"]
             for c in (e.get("measures") or {})}  # fmt: skip
    return sorted(found - set(ATTEMPT_COLUMNS))


def dictionary_markdown(axis_columns: Sequence[str], measures: Sequence[str] = ()) -> str:
    """The data dictionary of a sweep's table, axis and measure columns included."""
    lines = ["# Columns of table.csv / table.parquet", "",
             "One row per point × replicate × participant × attempt (every attempt: "
             "practice, calibration, repeated and aborted ones too).", "",
             "| column | unit | meaning |", "| --- | --- | --- |"]  # fmt: skip
    for c in columns(axis_columns, measures):
        unit, meaning = DICTIONARY.get(c, ("", "the axis' level at this point (a list as "
                                           "JSON text)"))  # fmt: skip
        if c in measures:
            unit, meaning = "", MEASURE_MEANING
        lines.append(f"| `{c}` | {unit} | {meaning} |")
    return "\n".join(lines) + "\n"


def slim(entry: dict[str, Any]) -> dict[str, Any]:
    """The fields of an attempt entry the table keeps (``record: none``)."""
    kept = {k: entry.get(k) for k in ATTEMPT_COLUMNS}
    if entry.get("measures"):
        kept["measures"] = entry["measures"]  # the answers asked after it, when any were
    return kept


def _level(v: Any) -> Any:
    return json.dumps(v) if isinstance(v, list) else v


def rows(points: Iterable[dict[str, Any]], axis_columns: Sequence[str]) -> list[Row]:
    out: list[Row] = []
    for doc in sorted(points, key=lambda d: int(d["point"])):
        values = doc["values"]
        parts = sorted(doc["participants"], key=lambda p: (p.get("replicate", 1), p["number"]))
        for part in parts:
            for e in sorted(part["attempts"], key=lambda e: (e["index"], e["attempt"])):
                row: Row = {"point": doc["point"]}
                row.update({c: _level(values.get(c)) for c in axis_columns})
                row["replicate"] = part.get("replicate", 1)
                row["seed"] = part.get("seed")
                row["participant"] = part["participant"]
                row["dropped_out_before"] = part.get("dropped_out_before")
                row.update({k: e.get(k) for k in ATTEMPT_COLUMNS})
                for k, v in (e.get("measures") or {}).items():
                    row.setdefault(k, v)  # never over a column of the table's own
                if row["law"] != "capacitive_pd":  # no set point: no tracking error
                    for k in TRACKING:
                        row[k] = None
                out.append(row)
    return out


def columns(axis_columns: Sequence[str], measures: Sequence[str] = ()) -> list[str]:
    return ["point", *axis_columns, "replicate", "seed", "participant", "dropped_out_before",
            *ATTEMPT_COLUMNS, *measures]  # fmt: skip


def _cell(v: Any) -> str:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v).lower() if isinstance(v, bool) else str(v)


def _replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as f:
        os.fsync(f.fileno())
    os.replace(tmp, path)


def write_csv(table: list[Row], cols: list[str], path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in table:
            w.writerow([_cell(r.get(c)) for c in cols])
    _replace(tmp, path)


def require_pyarrow() -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError("the sweep table needs pyarrow: pip install -e '.[parquet]'") from None


def _arrow_type(pa: Any, values: list[Any]) -> Any:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return pa.bool_()
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return pa.int64()
    if present and all(isinstance(v, int | float) and not isinstance(v, bool) for v in present):
        return pa.float64()
    return pa.string()


def write_parquet(table: list[Row], cols: list[str], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for c in cols:
        values = [r.get(c) for r in table]
        typ = _arrow_type(pa, values)
        if typ == pa.string():
            values = [None if v is None else _cell(v) for v in values]
        elif typ == pa.float64():
            values = [None if v is None else float(v) for v in values]
        arrays[c] = pa.array(values, type=typ)
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pa.table(arrays), tmp)
    _replace(tmp, path)
