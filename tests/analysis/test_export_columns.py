"""Exports typed by the topic contract: units, integer types, the result's fields as
columns, 10 significant digits in CSV, and the session-level recording too.

One dry run (``data/export-two.yaml``: a trial stopped by a 2 N force limit, then a
capacitive trial with a tracking error) is exported to CSV and to Parquet."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest

from trialrunner.analysis.export import KEYS, export_streams
from trialrunner.cli import main

PROTOCOL = Path(__file__).resolve().parent / "data" / "export-two.yaml"


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("export")
    runs = tmp / "runs"
    assert main(["dry-run", str(PROTOCOL), "--participant", "SIM01", "--workers", "1",
                 "--out", str(runs)]) == 0  # fmt: skip
    export_streams([runs], tmp / "csv", "csv")
    export_streams([runs], tmp / "pq", "parquet")
    return {"runs": runs, "csv": tmp / "csv", "pq": tmp / "pq"}


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))


def units(path: Path) -> dict[str, str]:
    return {r["column"]: r["unit"] for r in rows(path)}


PHYSICAL = {
    "ft": {"fx": "N", "fz": "N", "tx": "N·m", "tz": "N·m", "raw.fx": "N", "raw.tz": "N·m"},
    "command": {"x": "m", "y": "m", "z": "m"},
    "ee_pose": {"pose.position.x": "m", "pose.position.z": "m", "pose.orientation.w": "1"},
    "capacitance": {"raw_counts": "counts", "delta_c": "counts", "distance_m": "m"},
    "controller": {"d_desired_m": "m", "error_m": "m"},
    "trial": {"result.duration_s": "s", "result.peak_force_n": "N",
              "result.tracking_error_mean_m": "m"},
    "safety": {"force_limit_n": "N", "workspace.z_max": "m"},
}  # fmt: skip


def test_every_physical_column_has_its_unit(exported: dict[str, Path]) -> None:
    for table, expected in PHYSICAL.items():
        got = units(exported["csv"] / f"{table}.columns.csv")
        assert {k: got[k] for k in expected} == expected, table
        assert got["t_s"] == "s" and got["log_time_ns"] == "ns"
    # no float column anywhere without a unit (1: a dimensionless number)
    for dictionary in sorted(exported["csv"].glob("*.columns.csv")):
        for r in rows(dictionary):
            if r["type"] == "float64":
                assert r["unit"], (dictionary.name, r["column"])


def test_parquet_fields_carry_unit_description_and_integer_types(
    exported: dict[str, Path],
) -> None:
    import pyarrow.parquet as pq

    ft = pq.read_schema(exported["pq"] / "ft.parquet")
    meta = ft.field("fx").metadata
    assert meta[b"unit"] == b"N" and b"force along x" in meta[b"description"]
    assert str(ft.field("status").type) == "int64"
    trial = pq.read_table(exported["pq"] / "trial.parquet")
    schema = trial.schema
    for name in ("index", "attempt", "result.index", "result.attempt", "result.contact_count"):
        assert str(schema.field(name).type) == "int64", name
    assert str(schema.field("result.stop_detail").type) == "string"
    assert str(schema.field("result.tracking_error_mean_m").type) == "double"
    ends = [r for r in trial.to_pylist() if r["marker"] == "end"]
    assert [r["result.attempt"] for r in ends] == [1, 1]
    assert ends[0]["result.stop_detail"].endswith("over the 2 N limit")
    assert ends[0]["result.tracking_error_mean_m"] is None  # not tracked: left out, empty
    assert ends[1]["result.tracking_error_mean_m"] > 0 and ends[1]["result.stop_detail"] is None
    assert all(r["extra"] is None for r in trial.to_pylist())  # everything is a column


def test_csv_floats_have_ten_significant_digits(exported: dict[str, Path]) -> None:
    ends = [r for r in rows(exported["csv"] / "trial.csv") if r["marker"] == "end"]
    # the engine's durations are sums of 10 ms ticks (19.959999999999997 in a recording):
    # written with at most 10 significant digits, the tick sum reads as it was meant
    first, second = (r["result.duration_s"] for r in ends)
    assert 1.0 < float(first) < 60.0 and 1.0 < float(second) < 60.0
    assert len(first.replace(".", "")) <= 4, first
    assert len(second.replace(".", "")) <= 4, second
    for r in rows(exported["csv"] / "ft.csv")[:200]:
        for column in ("fx", "fy", "fz", "t_s"):
            digits = r[column].lstrip("-").replace(".", "").split("e")[0].lstrip("0")
            assert len(digits) <= 10, (column, r[column])
    assert ends[1]["result.attempt"] == "1"  # an integer stays an integer


def test_the_session_level_recording_is_exported(exported: dict[str, Path]) -> None:
    (run,) = sorted(exported["runs"].rglob("session-run*.mcap"))
    safety = rows(exported["csv"] / "safety.csv")
    level = [r for r in safety if r["file"] == run.name]
    assert level and all(r["index"] == "" and r["attempt"] == "" for r in level)
    assert {r["state"] for r in level} <= {"idle", "stopped", "armed"}
    in_trials = [r for r in safety if r["file"].startswith("trial-")]
    assert {r["index"] for r in in_trials} == {"1", "2"}
    header = (exported["csv"] / "safety.csv").read_text(encoding="utf-8").split("\n", 1)[0]
    assert header.split(",")[: len(KEYS)] == list(KEYS)


def test_progress_counts_every_recording(exported: dict[str, Path], tmp_path: Path) -> None:
    seen: list[Any] = []
    export_streams([exported["runs"]], tmp_path / "again", "csv",
                   progress=lambda done, total: seen.append((done, total)))  # fmt: skip
    files = len(list(exported["runs"].rglob("trial-*.mcap"))) + 1  # and session-run1
    assert seen[0] == (0, files) and seen[-1] == (files, files)


def test_a_field_the_schema_does_not_declare_goes_to_extra(tmp_path: Path) -> None:
    from trialrunner.analysis.export import _Table, schema_columns

    columns = schema_columns("/ft")
    assert columns is not None
    table = _Table(tmp_path / "ft.csv", "csv", columns)
    wrench = {"fx": 1.0, "fy": 0.0, "fz": 0.0, "tx": 0.0, "ty": 0.0, "tz": 0.0, "status": 0}
    keys = {"participant": "P01", "session": "session-01", "file": "f.mcap", "index": 1,
            "attempt": 1}  # fmt: skip
    raw = {k: v for k, v in wrench.items() if k != "status"}
    odd = {**wrench, "temperature_c": 31.5, "raw": {**raw, "gain": 2}}
    table.add(keys, [0, 1], 0, [dict(wrench), odd])
    table.close()
    got = rows(tmp_path / "ft.csv")
    assert got[0]["extra"] == ""
    assert got[1]["extra"] == '{"raw.gain": 2, "temperature_c": 31.5}'
    assert got[1]["raw.fx"] == "1.0" and got[1]["status"] == "0"


def test_parquet_parses_a_schema_conform_topic_and_refuses_anything_else(
    tmp_path: Path,
) -> None:
    """The Parquet fast path (pyarrow's JSON reader) takes only messages exactly as the
    schema says; anything else (an undeclared field, a wrong type, a damaged payload)
    goes back to the decoding path, which keeps it in ``extra``."""
    from trialrunner.analysis.export import _parse_arrow, _Table, schema_columns

    columns = schema_columns("/command")
    assert columns is not None
    table = _Table(tmp_path / "command.parquet", "parquet", columns)
    good = b'{"x":0.5,"y":0,"z":0.25,"source":"controller","clamped":false}'
    parsed = _parse_arrow([good, good], table)
    assert parsed is not None and parsed.column("y").to_pylist() == [0.0, 0.0]
    assert parsed.column("clamped").to_pylist() == [False, False]
    assert _parse_arrow([good, good[:-1] + b',"speed_m_s":0.1}'], table) is None
    assert _parse_arrow([good, good.replace(b'"z":0.25', b'"z":"high"')], table) is None
    assert _parse_arrow([good, good[:20]], table) is None
