"""Per-sample tidy tables of every recorded stream (CSV, or Parquet via pyarrow).

One table per topic (``/sim/truth`` → ``sim_truth.csv``) over every recording of
every session at or below the given folders: each attempt's ``trial-NNN-aN.mcap``
and the session-level ``session-run*.mcap`` (what is recorded between attempts:
stops, acknowledgements, the safety state). A row per message with the keys
``participant``, ``session``, ``file``, ``index`` and ``attempt`` (empty for a
session-level file), ``log_time_ns`` and ``t_s`` (s since the attempt's start
marker; in a session-level file, since its first message), then the message's fields.

Columns and their types come from the topic contract (``recording/topics.py``), not
from the data: every field a topic's schema declares is a column, nested objects
flattened with dots (``pose.position.z``, ``result.stop_detail``), in schema order,
whether or not a message has it (empty where it is left out: unknown). Integers are
int64 (``result.attempt`` too), numbers float64, booleans bool, text string; lists,
the trial ``spec`` and other free-form objects are JSON text. A topic whose schema
declares no fields (``/sim/<name>``) takes its columns from the first recording that
has it. A field the schema does not declare goes, as JSON, into ``extra``, so no value
is ever dropped.

Units: each column has a unit (``N``, ``N·m``, ``m``, ``s``, ``ns``, ``counts``; ``1`` for
a dimensionless number such as a quaternion component; empty for text, keys and
flags) and a description, from the schema. Parquet keeps them as field metadata
(``unit``, ``description``); a CSV table gets a data dictionary beside it,
``<table>.columns.csv`` (column, type, unit, description). CSV floats are written
with 10 significant digits (``19.86``, not ``19.860000000000003``), as
``summarize --csv`` writes them.

Tables are written in row groups of up to ``ROW_GROUP_ROWS`` rows (Parquet) or file by
file (CSV), so memory stays bounded by one row group plus one recording.
"""

from __future__ import annotations

import csv
import json
import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from trialrunner.analysis.read import load_recording
from trialrunner.analysis.sessions import SessionFolder, find_sessions, read_session
from trialrunner.errors import InputError
from trialrunner.recording.topics import MEASURES, TOPICS, TRIAL, topic_spec

FORMATS = ("csv", "parquet")
SIGNIFICANT = 10  # as summarize --csv: float noise (…0000000003) is below any measurement
ROW_GROUP_ROWS = 250_000
EXTRA = "extra"
SESSION_RUN = "session-run*.mcap"
FREE_FORM = frozenset({"spec"})  # objects kept whole, as JSON text

INT, FLOAT, BOOL, STR, JSON = "int64", "float64", "bool", "string", "json"


@dataclass(frozen=True, slots=True)
class Column:
    name: str
    path: tuple[str, ...]  # keys into the message (() for a key column)
    kind: str  # INT, FLOAT, BOOL, STR or JSON
    unit: str = ""
    description: str = ""


KEY_COLUMNS = (
    Column("participant", (), STR, "", "participant pseudonym"),
    Column("session", (), STR, "", "session folder"),
    Column("file", (), STR, "", "the MCAP file the row is from"),
    Column("index", (), INT, "", "trial index (empty: a session-level file)"),
    Column("attempt", (), INT, "", "attempt of the trial (empty: a session-level file)"),
    Column("log_time_ns", (), INT, "ns", "MCAP log time (ns since the Unix epoch)"),
    Column("t_s", (), FLOAT, "s", "time since the attempt's start marker (s)"),
)
KEYS = tuple(c.name for c in KEY_COLUMNS)

# ---- units ------------------------------------------------------------------------
_UNIT_IN_TEXT = re.compile(r"\((N·m|N|m/s|m|cm|s|ns|counts|Hz)\)")
_UNIT_BY_SUFFIX = (("_counts", "counts"), ("_cm_s", "cm/s"), ("_m_s", "m/s"), ("_ns", "ns"),
                   ("_cm", "cm"), ("_hz", "Hz"), ("_m", "m"), ("_n", "N"), ("_s", "s"))  # fmt: skip
# fields whose schema says no unit (Foxglove's own schemas; counts of the sensor)
_UNIT_BY_FIELD: dict[str, str] = {
    "raw_counts": "counts", "baseline_counts": "counts", "delta_c": "counts",
    "timestamp.sec": "s", "timestamp.nsec": "ns",
    "pose.position.x": "m", "pose.position.y": "m", "pose.position.z": "m",
    "translation.x": "m", "translation.y": "m", "translation.z": "m",
    "x": "m", "y": "m", "z": "m",  # /command targets
    "fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m",
    "t": "s",  # /sim/truth: session time
}  # fmt: skip
_DIMENSIONLESS = re.compile(r"(^|\.)(orientation|rotation)\.[xyzw]$|^(number|pace)$")


def unit_of(name: str, description: str = "") -> str:
    """A field's unit: from its schema description, a known field, or its name."""
    found = _UNIT_IN_TEXT.search(description)
    if found:
        return found.group(1)
    leaf = name.removeprefix("raw.")  # the raw wrench: the same units as the tared one
    if leaf in _UNIT_BY_FIELD:
        return _UNIT_BY_FIELD[leaf]
    if _DIMENSIONLESS.search(name):
        return "1"
    lower = name.lower()
    for suffix, unit in _UNIT_BY_SUFFIX:
        if lower.endswith(suffix):
            return unit
    return ""


# ---- columns from the contract ---------------------------------------------------
def schema_columns(topic: str, rename: Mapping[str, str] | None = None) -> list[Column] | None:
    """The columns a topic's schema declares, or None (it declares no fields)."""
    spec = topic_spec(topic)
    if spec is None:
        return None
    names = rename or {}
    columns = [
        Column(names.get(c.name, c.name), c.path, c.kind, c.unit, c.description)
        for c in _walk(spec.json_schema, ())
    ]
    # a field that is a key column (the /trial and /safety index and attempt) is the key
    columns = [c for c in columns if c.name not in KEYS]
    return columns or None


def _walk(schema: Mapping[str, Any], prefix: tuple[str, ...]) -> Iterable[Column]:
    for key, field in (schema.get("properties") or {}).items():
        path = (*prefix, key)
        name = ".".join(path)
        text = str(field.get("description", ""))
        kind = field.get("type")
        if kind == "object" and field.get("properties") and key not in FREE_FORM:
            yield from _walk(field, path)
            continue
        if "oneOf" in field:  # an enum of numbers (foxglove.LogLevel)
            yield Column(name, path, INT, "", text)
            continue
        kinds = {"integer": INT, "number": FLOAT, "boolean": BOOL, "string": STR}
        col_kind = kinds.get(str(kind), JSON)
        unit = unit_of(name, text) if col_kind in (INT, FLOAT) else ""
        yield Column(name, path, col_kind, unit, text)


def _declared(schema_cols: list[Column]) -> dict[str, Any]:
    """The tree of declared keys (leaf: None), to find what a message has beyond it."""
    tree: dict[str, Any] = {}
    for c in schema_cols:
        node = tree
        for key in c.path[:-1]:
            node = node.setdefault(key, {})
        node[c.path[-1]] = None
    return tree


@dataclass(frozen=True, slots=True)
class _Level:
    """One level of the declared tree: its keys, and the keys that are objects."""

    keys: frozenset[str]
    nested: tuple[tuple[str, _Level], ...]

    @classmethod
    def of(cls, tree: Mapping[str, Any]) -> _Level:
        nested = tuple((k, cls.of(v)) for k, v in tree.items() if v is not None)
        return cls(frozenset(tree), nested)


def _any_undeclared(messages: list[dict[str, Any]], level: _Level) -> bool:
    """Whether any message has a field its schema does not declare (one set union per
    object level of the batch, so the usual answer, no, is cheap)."""
    if not set().union(*messages) <= level.keys:
        return True
    for key, inner in level.nested:
        values = [m.get(key) for m in messages]
        inside = [v for v in values if type(v) is dict]
        if inside and _any_undeclared(inside, inner):
            return True
    return False


def _undeclared(message: Mapping[str, Any], level: _Level, prefix: str = "") -> dict[str, Any]:
    """The fields of ``message`` its schema does not declare, by dotted name (fast when
    there are none: a subset test per object)."""
    out: dict[str, Any] = {}
    if not message.keys() <= level.keys:
        out.update({f"{prefix}{k}": v for k, v in message.items() if k not in level.keys})
    for key, inner in level.nested:
        value = message.get(key)
        if type(value) is dict:
            out.update(_undeclared(value, inner, f"{prefix}{key}."))
    return out


def inferred_columns(messages: list[tuple[int, dict[str, Any]]]) -> list[Column]:
    """Columns of a topic without declared fields: its first recording's fields."""
    seen: dict[str, Any] = {}
    for _, m in messages:
        for k, v in m.items():
            if k not in seen or seen[k] is None:
                seen[k] = v
    cols = []
    for k, v in seen.items():
        if isinstance(v, bool):
            kind = BOOL
        elif isinstance(v, int):
            kind = INT
        elif isinstance(v, float):
            kind = FLOAT
        elif isinstance(v, str):
            kind = STR
        else:
            kind = JSON
        unit = unit_of(k) if kind in (INT, FLOAT) else ""
        cols.append(Column(k, (k,), FLOAT if kind == INT else kind, unit, "simulator ground truth"))
    return cols


# ---- one table ---------------------------------------------------------------------
class _Table:
    """One output table; its columns are fixed when it is made."""

    def __init__(
        self, path: Path, fmt: str, columns: list[Column], keyed: list[Column] | None = None
    ) -> None:
        """``keyed``: the schema's fields that are key columns (/trial's index, attempt)."""
        self.path, self.fmt = path, fmt
        self.tmp = path.with_name(f".{path.name}.tmp")
        self.columns = [
            *KEY_COLUMNS,
            *columns,
            Column(EXTRA, (), JSON, "", "fields the topic's schema does not declare, as JSON"),
        ]
        self._fields = columns
        self._keyed = keyed or []
        # a message's key fields (the /trial index and attempt) are its key columns
        self._tree = _Level.of({**dict.fromkeys(KEYS), **_declared(columns)})
        self.rows = 0
        self._pending: dict[str, list[Any]] = {c.name: [] for c in self.columns}
        self._pending_rows = 0
        self._parts: list[Any] = []  # Parquet: pyarrow tables of this row group, in order
        self._file: IO[str] | None = None
        self._csv: Any = None
        self._parquet: Any = None
        self._schema: Any = None

    def add(
        self, keys: Mapping[str, Any], times: list[int], t0: int, messages: list[dict[str, Any]]
    ) -> None:
        if not messages:
            return
        n = len(messages)
        pend = self._pending
        for name in ("participant", "session", "file", "index", "attempt"):
            pend[name].extend([keys[name]] * n)
        pend["log_time_ns"].extend(times)
        pend["t_s"].extend([(t - t0) * 1e-9 for t in times])
        for c in self._fields:
            pend[c.name].extend(_values(messages, c))
        tree = self._tree
        if _any_undeclared(messages, tree):
            extras = []
            for m in messages:
                extra = _undeclared(m, tree)
                extras.append(json.dumps(extra, sort_keys=True) if extra else None)
            pend[EXTRA].extend(extras)
        else:
            pend[EXTRA].extend([None] * n)
        self.rows += n
        self._pending_rows += n
        if self.fmt == "csv":
            self.flush()
            return
        import pyarrow as pa

        schema = self._arrow_schema()
        arrays = [pa.array(pend[c.name], type=schema.field(c.name).type) for c in self.columns]
        self._pending = {c.name: [] for c in self.columns}
        self._parts.append(pa.Table.from_arrays(arrays, schema=schema))
        self._flush_when_full()

    def add_arrow(self, keys: Mapping[str, Any], times: list[int], t0: int, fields: Any) -> None:
        """Parquet: rows whose fields pyarrow parsed (``fields``: the topic's columns)."""
        import numpy as np
        import pyarrow as pa

        n = len(times)
        schema = self._arrow_schema()
        stamps = np.asarray(times, dtype=np.int64)
        arrays = [pa.array([keys[k]] * n, type=schema.field(k).type)
                  for k in ("participant", "session", "file", "index", "attempt")]  # fmt: skip
        arrays += [pa.array(stamps), pa.array((stamps - t0) * 1e-9)]
        arrays += [fields.column(c.name) for c in self._fields]
        arrays.append(pa.nulls(n, type=pa.string()))
        self._parts.append(pa.Table.from_arrays(arrays, schema=schema))
        self.rows += n
        self._pending_rows += n
        self._flush_when_full()

    def _flush_when_full(self) -> None:
        if self._pending_rows >= ROW_GROUP_ROWS:
            self.flush()

    def json_schema(self) -> Any:
        """The nested pyarrow schema of the messages (for pyarrow's JSON reader)."""
        import pyarrow as pa

        tree: dict[str, Any] = {}
        for c in [*self._fields, *self._keyed]:
            node = tree
            for key in c.path[:-1]:
                node = node.setdefault(key, {})
            node[c.path[-1]] = c

        def fields(node: dict[str, Any]) -> list[Any]:
            out = []
            for key, value in node.items():
                if isinstance(value, dict):
                    out.append(pa.field(key, pa.struct(fields(value))))
                else:
                    out.append(pa.field(key, _ARROW_TYPES[value.kind](pa)))
            return out

        return pa.schema(fields(tree))

    def _arrow_schema(self) -> Any:
        if self._schema is None:
            import pyarrow as pa

            self._schema = pa.schema([_arrow_field(pa, c) for c in self.columns])
        return self._schema

    def flush(self) -> None:
        if not self._pending_rows:
            return
        if self.fmt == "csv":
            self._write_csv()
            self._pending = {c.name: [] for c in self.columns}
        else:
            self._write_parquet()
            self._parts = []
        self._pending_rows = 0

    def _write_csv(self) -> None:
        if self._csv is None:
            self._file = self.tmp.open("w", newline="", encoding="utf-8")
            self._csv = csv.writer(self._file, lineterminator="\n")
            self._csv.writerow([c.name for c in self.columns])
        cols = [[_csv_cell(v, c.kind) for v in self._pending[c.name]] for c in self.columns]
        self._csv.writerows(zip(*cols, strict=True))

    def _write_parquet(self) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        if self._parquet is None:
            self._parquet = pq.ParquetWriter(self.tmp, self._arrow_schema())
        self._parquet.write_table(pa.concat_tables(self._parts))

    def dictionary(self) -> list[dict[str, str]]:
        return [{"column": c.name, "type": c.kind, "unit": c.unit, "description": c.description}
                for c in self.columns]  # fmt: skip

    def close(self) -> None:
        self.flush()
        if self._file is not None:
            self._file.close()
        if self._parquet is not None:
            self._parquet.close()
        if self.rows:
            os.replace(self.tmp, self.path)
            if self.fmt == "csv":
                _write_dictionary(self.path.with_name(f"{self.path.stem}.columns.csv"),
                                  self.dictionary())  # fmt: skip


def _values(messages: list[dict[str, Any]], c: Column) -> list[Any]:
    """Column ``c`` of ``messages`` (None where a message leaves it out), in its type."""
    path = c.path
    if len(path) == 1:
        key = path[0]
        raw = [m.get(key) for m in messages]
    else:
        raw = [_get(m, path) for m in messages]
    kind = c.kind
    if kind == FLOAT:
        if all(type(v) is float for v in raw):
            return raw
        return [v if type(v) is float or v is None else _float(v) for v in raw]
    if kind == INT:
        return [v if type(v) is int or v is None else _int(v) for v in raw]
    if kind == JSON:
        return [None if v is None else json.dumps(v, sort_keys=True) for v in raw]
    if kind == STR:
        return [v if type(v) is str or v is None else json.dumps(v) for v in raw]
    return [v if type(v) is bool or v is None else None for v in raw]


def _get(message: dict[str, Any], path: tuple[str, ...]) -> Any:
    v: Any = message
    try:
        for key in path:
            v = v[key]
    except (KeyError, TypeError, IndexError):
        return None
    return v


def _float(v: Any) -> float | None:
    return float(v) if isinstance(v, int | float) and not isinstance(v, bool) else None


def _int(v: Any) -> int | None:
    if isinstance(v, bool):
        return int(v)
    if isinstance(v, float) and v.is_integer():
        return int(v)
    return None


def _csv_cell(v: Any, kind: str) -> Any:
    if v is None:
        return ""
    if kind == FLOAT:
        return repr(float(f"{v:.{SIGNIFICANT}g}"))
    return v


_ARROW_TYPES: dict[str, Callable[[Any], Any]] = {
    INT: lambda pa: pa.int64(),
    FLOAT: lambda pa: pa.float64(),
    BOOL: lambda pa: pa.bool_(),
    STR: lambda pa: pa.string(),
    JSON: lambda pa: pa.string(),
}


def _arrow_field(pa: Any, c: Column) -> Any:
    meta = {"unit": c.unit, "description": c.description, "type": c.kind}
    return pa.field(c.name, _ARROW_TYPES[c.kind](pa), metadata=meta)


def _write_dictionary(path: Path, rows: list[dict[str, str]]) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=["column", "type", "unit", "description"],
                                lineterminator="\n")  # fmt: skip
        writer.writeheader()
        writer.writerows(rows)
    os.replace(tmp, path)


# ---- the export ---------------------------------------------------------------------
def table_name(topic: str) -> str:
    return topic.strip("/").replace("/", "_") or "root"


def _recordings(session: SessionFolder) -> list[tuple[int | None, int | None, Path]]:
    runs: list[tuple[int | None, int | None, Path]] = [
        (None, None, p) for p in sorted(session.path.glob(SESSION_RUN))
    ]
    return [*((i, a, p) for i, a, p in session.attempts), *runs]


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
    total)`` is called after each recording."""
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
    plan = [(s, rec) for s in folders for rec in _recordings(s)]
    total = len(plan)
    if progress is not None:
        progress(0, total)
    try:
        for done, (session, (index, attempt, path)) in enumerate(plan, start=1):
            _export_file(session, index, attempt, path, tables, outdir, fmt, read_errors)
            if progress is not None:
                progress(done, total)
        for session in folders:
            _export_measures(session, tables, outdir, fmt)
    finally:
        for table in tables.values():
            table.close()
    return {name: t.rows for name, t in sorted(tables.items())}


def _table(tables: dict[str, _Table], outdir: Path, fmt: str, topic: str,
           first: list[tuple[int, dict[str, Any]]]) -> _Table:  # fmt: skip
    name = f"{table_name(topic)}.{fmt}"
    table = tables.get(name)
    if table is None:
        declared = schema_columns(topic)
        columns = declared if declared is not None else inferred_columns(first)
        spec = topic_spec(topic)
        keyed = [] if spec is None else [c for c in _walk(spec.json_schema, ()) if c.name in KEYS]
        table = tables[name] = _Table(outdir / name, fmt, columns, keyed)
    return table


def _export_file(
    session: SessionFolder,
    index: int | None,
    attempt: int | None,
    path: Path,
    tables: dict[str, _Table],
    outdir: Path,
    fmt: str,
    read_errors: list[str] | None,
) -> None:
    fast = ARROW_TOPICS if fmt == "parquet" else frozenset()
    rec = load_recording(path, None, lazy=fast)
    ended = (index, attempt) in session.journal_ends()  # an empty one it ended: nothing lost
    if rec.error is not None and read_errors is not None and not (rec.empty and ended):
        read_errors.append(f"{path}: {rec.error}")
    start = next((t for t, m in rec.messages(TRIAL) if m.get("marker") == "start"), None)
    firsts = [m[0][0] for m in rec.topics.values() if m] + [
        ts[0] for ts, _ in rec.raw.values() if ts
    ]
    t0 = start if start is not None else min(firsts, default=0)
    keys = {"participant": session.participant(), "session": session.path.name,
            "file": path.name, "index": index, "attempt": attempt}  # fmt: skip
    for topic in sorted({*rec.topics, *(t for t, (ts, _) in rec.raw.items() if ts)}):
        if topic in rec.raw:
            times, payloads = rec.raw[topic]
            table = _table(tables, outdir, fmt, topic, [])
            parsed = _parse_arrow(payloads, table)
            if parsed is not None:
                table.add_arrow(keys, times, t0, parsed)
                continue
            # not as the schema says (an undeclared field, a damaged payload): one by one
            msgs = rec.decode_at(topic, range(len(times)))
        else:
            msgs = rec.topics[topic]
        table = _table(tables, outdir, fmt, topic, msgs)
        table.add(keys, [t for t, _ in msgs], t0, [m for _, m in msgs])


def _arrow_eligible(topic: str) -> bool:
    columns = schema_columns(topic)
    return columns is not None and all(c.kind != JSON for c in columns)


# Parquet: topics whose messages pyarrow parses itself, typed by their schema (their
# fields are scalars and nested objects; the others hold lists or free-form objects)
ARROW_TOPICS = frozenset(t for t in TOPICS if _arrow_eligible(t))


def _parse_arrow(payloads: list[bytes], table: _Table) -> Any:
    """The payloads parsed by pyarrow's JSON reader into the table's field columns,
    or None when a message does not fit the schema (then the caller decodes them)."""
    import pyarrow as pa
    import pyarrow.json as pj

    if not payloads:
        return None
    schema = table.json_schema()
    data = b"\n".join(payloads)
    if data.count(b"\n") != len(payloads) - 1:  # one message per line (JSON text has none)
        return None
    options = pj.ParseOptions(explicit_schema=schema, unexpected_field_behavior="error")
    block = max(1 << 20, len(data) + 1)
    try:
        parsed = pj.read_json(pa.py_buffer(data), read_options=pj.ReadOptions(block_size=block),
                              parse_options=options)  # fmt: skip
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        return None
    while any(pa.types.is_struct(f.type) for f in parsed.schema):
        parsed = parsed.flatten()
    if parsed.num_rows != len(payloads):
        return None
    return parsed


def _export_measures(
    session: SessionFolder, tables: dict[str, _Table], outdir: Path, fmt: str
) -> None:
    """Participant measures (format /2): ``measures.<fmt>``, a row per answered item,
    from the session's ``measures-<n>.mcap`` files (the message's ``session``, the
    session *number*, is the column ``session_number``; ``session`` names the folder)."""
    for path in sorted(session.path.glob("measures-*.mcap")):
        rec = load_recording(path)
        msgs = rec.messages(MEASURES)
        if not msgs:
            continue
        name = f"measures.{fmt}"
        table = tables.get(name)
        if table is None:
            columns = schema_columns(MEASURES, {"session": "session_number"}) or []
            table = tables[name] = _Table(outdir / name, fmt, columns)
        t0 = msgs[0][0]
        for t, m in msgs:  # the trial a measure follows: the key columns (0: none)
            keys = {
                "participant": session.participant(),
                "session": session.path.name,
                "file": path.name,
                "index": m.get("index"),
                "attempt": m.get("attempt"),
            }
            table.add(keys, [t], t0, [m])
