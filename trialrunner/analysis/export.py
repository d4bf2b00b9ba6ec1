"""Per-sample tidy tables of every recorded stream (CSV, or Parquet via pyarrow).

One table per topic (``/sim/truth`` → ``sim_truth.csv``) over every attempt of every
session at or below the given folders: a row per message with ``participant``,
``session``, ``index``, ``attempt``, ``log_time_ns`` and ``t_s`` (s since the
attempt's start marker), then the message's fields, nested objects flattened with
dots (``pose.position.z``), lists and the trial ``spec`` as JSON text. Columns are the
fields of the topic's messages in the first attempt that has it; a field first seen
later goes, as JSON, into the ``extra`` column, so no value is ever dropped. Numbers
are float64 in Parquet (exact for every integer the recorder writes, all < 2^53)
except the int64 keys ``index``, ``attempt`` and ``log_time_ns``. Tables are written attempt by
attempt (CSV rows, Parquet row groups), so memory stays bounded by one attempt.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from trialrunner.analysis.read import load_recording
from trialrunner.analysis.sessions import find_sessions, read_session
from trialrunner.errors import InputError

KEYS = ("participant", "session", "index", "attempt", "log_time_ns", "t_s")
INT_COLUMNS = frozenset({"index", "attempt", "log_time_ns"})
FORMATS = ("csv", "parquet")


def table_name(topic: str) -> str:
    return topic.strip("/").replace("/", "_") or "root"


def flatten(msg: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in msg.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict) and k != "spec":
            out.update(flatten(v, f"{name}."))
        elif isinstance(v, dict | list):
            out[name] = json.dumps(v, sort_keys=True)
        else:
            out[name] = v
    return out


class _Table:
    """One output table; its columns are fixed by the first rows written."""

    def __init__(self, path: Path, fmt: str) -> None:
        self.path, self.fmt = path, fmt
        self.tmp = path.with_name(f".{path.name}.tmp")
        self.columns: list[str] | None = None
        self.rows = 0
        self._file: IO[str] | None = None
        self._csv: Any = None
        self._parquet: Any = None
        self._schema: Any = None

    def _fix(self, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
        if self.columns is None:  # the fields of the first attempt's messages, in order
            seen: dict[str, None] = {}
            for r in rows:
                seen.update(dict.fromkeys(r))
            self.columns = [*seen, "extra"]
        known = set(self.columns)
        fixed = []
        for r in rows:
            extra = {k: v for k, v in r.items() if k not in known}
            row = {c: r.get(c) for c in self.columns}
            row["extra"] = json.dumps(extra, sort_keys=True) if extra else None
            fixed.append(row)
        return fixed

    def write(self, rows: list[dict[str, Any]]) -> None:
        if not rows:
            return
        rows = self._fix(rows)
        assert self.columns is not None
        if self.fmt == "csv":
            if self._csv is None:
                self._file = self.tmp.open("w", newline="", encoding="utf-8")
                self._csv = csv.writer(self._file, lineterminator="\n")
                self._csv.writerow(self.columns)
            self._csv.writerows(
                [["" if r[c] is None else r[c] for c in self.columns] for r in rows]
            )
        else:
            self._write_parquet(rows)
        self.rows += len(rows)

    def _write_parquet(self, rows: list[dict[str, Any]]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        assert self.columns is not None
        if self._schema is None:
            self._schema = pa.schema([(c, _arrow_type(pa, c, rows)) for c in self.columns])
            self._parquet = pq.ParquetWriter(self.tmp, self._schema)
        cols = {
            c: [_coerce(r[c], self._schema.field(c).type, pa) for r in rows] for c in self.columns
        }
        self._parquet.write_table(pa.table(cols, schema=self._schema))

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
        if self._parquet is not None:
            self._parquet.close()
        if self.rows:
            os.replace(self.tmp, self.path)


def _arrow_type(pa: Any, column: str, rows: list[dict[str, Any]]) -> Any:
    if column in INT_COLUMNS:
        return pa.int64()
    values = [r[column] for r in rows if r[column] is not None]
    if values and all(isinstance(v, bool) for v in values):
        return pa.bool_()
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in values):
        return pa.float64()  # all-null columns too: they hold numbers once data arrives
    return pa.string()


def _coerce(v: Any, typ: Any, pa: Any) -> Any:
    if v is None:
        return None
    if typ == pa.string():
        return v if isinstance(v, str) else json.dumps(v)
    if typ == pa.float64():
        return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None
    return v


def export_streams(
    paths: list[Path],
    outdir: Path,
    fmt: str,
    read_errors: list[str] | None = None,
    *,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, int]:
    """Write one table per topic into ``outdir``; returns rows per table file name.

    A file that could not be read in full (damaged chunks are skipped, never
    exported) is appended to ``read_errors`` as ``"FILE: why"``. ``progress(done,
    total)`` is called after each attempt's recording."""
    if fmt not in FORMATS:
        raise InputError(f"--format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError(
                "parquet export needs pyarrow; in a checkout: pip install -e '.[parquet]'"
            ) from None
    sessions = find_sessions(paths)
    if not sessions:
        raise InputError("no sessions (folders with session.json or journal.jsonl) to export")
    outdir.mkdir(parents=True, exist_ok=True)
    tables: dict[str, _Table] = {}
    folders = [read_session(folder) for folder in sessions]
    total, done = sum(len(s.attempts) for s in folders), 0
    try:
        for session in folders:
            folder = session.path
            for index, attempt, path in session.attempts:
                rec = load_recording(path)
                ended = (index, attempt) in session.journal_ends()  # an empty one: nothing lost
                if rec.error is not None and read_errors is not None and not (rec.empty and ended):
                    read_errors.append(f"{path}: {rec.error}")
                start = next(
                    (t for t, m in rec.messages("/trial") if m.get("marker") == "start"), None
                )
                t0 = (
                    start
                    if start is not None
                    else min((m[0][0] for m in rec.topics.values() if m), default=0)
                )
                for topic, msgs in sorted(rec.topics.items()):
                    name = f"{table_name(topic)}.{fmt}"
                    table = tables.setdefault(name, _Table(outdir / name, fmt))
                    base = {"participant": session.participant(), "session": folder.name,
                            "index": index, "attempt": attempt}  # fmt: skip
                    table.write(
                        [
                            {**base, "log_time_ns": t, "t_s": (t - t0) * 1e-9, **flatten(m)}
                            for t, m in msgs
                        ]
                    )
                done += 1
                if progress is not None:
                    progress(done, total)
            _export_measures(session, folder, tables, outdir, fmt)
    finally:
        for table in tables.values():
            table.close()
    return {name: t.rows for name, t in sorted(tables.items())}


def _export_measures(
    session: Any, folder: Path, tables: dict[str, _Table], outdir: Path, fmt: str
) -> None:
    """Participant measures (format /2): ``measures.<fmt>``, a row per answered item,
    from the session's ``measures-<n>.mcap`` files."""
    for path in sorted(folder.glob("measures-*.mcap")):
        rec = load_recording(path)
        msgs = rec.messages("/measures")
        if not msgs:
            continue
        name = f"measures.{fmt}"
        table = tables.setdefault(name, _Table(outdir / name, fmt))
        base = {"participant": session.participant(), "session": folder.name}
        # the message's session is the session *number*; ``session`` names the folder
        rows = [{**base, "log_time_ns": t,
                 **{"session_number" if k == "session" else k: v for k, v in m.items()}}
                for t, m in msgs]  # fmt: skip
        table.write(rows)
