"""Figures, the Markdown report and per-sample exports, all from recordings."""

from __future__ import annotations

import csv
import json
import struct
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tests.analysis.sessionfix import Attempt, spec, write_session
from trialrunner.analysis.export import export_streams
from trialrunner.analysis.report import write_report
from trialrunner.cli import main
from trialrunner.errors import InputError

DATA = Path(__file__).resolve().parent.parent / "data" / "hrl-calibration"


def _study(root: Path) -> Path:
    for p in (1, 2):
        attempts, i = [], 1
        for h in (5.0, 15.0):
            for m in ("open_loop", "capacitive"):
                outcome = "success" if m == "capacitive" or h == 5.0 else "caught"
                attempts.append(
                    Attempt(spec(i, "trial", m, h), outcome=outcome, seed=10 * p + i, steps=30)
                )
                i += 1
        attempts.append(Attempt(spec(i, "demo", "capacitive", 5.0, "tilt"), seed=p, steps=30))
        write_session(root / "study" / f"P0{p}" / "session-01", f"P0{p}", attempts)
    return root


def _png_size(path: Path) -> tuple[int, int]:
    head = path.read_bytes()[:24]
    assert head[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", head[16:24])
    return w, h


def test_report_writes_every_figure_and_embeds_them(tmp_path: Path) -> None:
    root = _study(tmp_path / "runs")
    out = tmp_path / "report"
    assert (
        main(
            [
                "report",
                str(root),
                "--out",
                str(out),
                "--calibration",
                *map(str, sorted(DATA.glob("sweep_x0.[0-3]m_*.csv"))),
            ]
        )
        == 0
    )
    md = (out / "report.md").read_text()
    for name in ("ee_height_along_arm", "estimated_distance", "tilt_trial", "calibration_csv"):
        w, h = _png_size(out / f"{name}.png")
        assert w >= 800 and h >= 500  # readable at a glance
        assert f"]({name}.png)" in md
    assert "| open_loop | 2/2 (100 ± 0 %) | 0/2 (0 ± 0 %) — caught 2 |" in md
    assert "α = 110.20 cm·count" in md  # the fit of the lab's sweeps (default selection)


def test_report_without_matplotlib_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    root = _study(tmp_path / "runs")
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(InputError, match=r"pip install -e '\.\[figures\]'"):
        write_report([root], tmp_path / "out")


def _counts(path: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with path.open("rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def test_csv_export_has_a_row_per_message_with_the_values(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    root = _study(tmp_path / "runs")
    out = tmp_path / "export"
    assert main(["export", str(root), "--format", "csv", "--out", str(out)]) == 0
    files = sorted(root.rglob("trial-*.mcap"))
    expected: dict[str, int] = {}
    for f in files:
        for topic, n in _counts(f).items():
            expected[topic] = expected.get(topic, 0) + n
    for topic, n in expected.items():
        rows = list(
            csv.DictReader(
                (out / f"{topic.strip('/').replace('/', '_')}.csv").read_text().splitlines()
            )
        )
        assert len(rows) == n, topic
    ft = list(csv.DictReader((out / "ft.csv").read_text().splitlines()))
    first = files[0]
    with first.open("rb") as f:
        raw = [json.loads(m.data) for _, c, m in make_reader(f).iter_messages(topics=["/ft"])]
    mine = [r for r in ft if r["participant"] == "P01" and r["index"] == "1"]
    # 10 significant digits, as docs/analysis.md promises (summarize --csv writes the same)
    assert [float(r["fz"]) for r in mine] == [float(f"{m['fz']:.10g}") for m in raw]
    pose = (out / "ee_pose.csv").read_text().splitlines()[0].split(",")
    assert "pose.position.z" in pose and "extra" in pose


def test_parquet_export_reads_back(tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    root = _study(tmp_path / "runs")
    rows = export_streams([root], tmp_path / "pq", "parquet")
    table = pq.read_table(tmp_path / "pq" / "capacitance.parquet")
    assert table.num_rows == rows["capacitance.parquet"]
    assert str(table.schema.field("delta_c").type) == "double"
    assert table.column("delta_c").null_count > 0  # no baseline yet at the start: null, not 0
    assert str(table.schema.field("log_time_ns").type) == "int64"


def test_export_of_a_torn_session_keeps_what_was_recorded(tmp_path: Path) -> None:
    from tests.analysis.mcapfix import tear

    folder = tmp_path / "P09"
    attempts = [
        Attempt(spec(1), seed=1, steps=20),
        Attempt(spec(2), seed=2, steps=20, outcome=None),
    ]
    write_session(folder, "P09", attempts, complete=False, recorder=False)
    clean = _counts(folder / "trial-002-a1.mcap")["/ft"]
    tear(folder / "trial-002-a1.mcap", 0.5)
    rows = export_streams([folder], tmp_path / "out", "csv")
    ft = list(csv.DictReader((tmp_path / "out" / "ft.csv").read_text().splitlines()))
    second = [r for r in ft if r["index"] == "2"]
    assert 0 < len(second) < clean and rows["ft.csv"] == len(ft)
