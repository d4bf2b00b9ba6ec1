"""The bench scripts still run against the package and print what the docs quote.

They are measurement tools, not tests of speed (no timing is asserted); this only
keeps them from breaking silently when a recording or a message changes, as the
validation script once did when ``/capacitance`` stopped writing unknown values.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[1]


def _bench(*args: str) -> str:
    proc = subprocess.run(
        [sys.executable, *args],
        cwd=REPO,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def test_validate_sim_writes_the_side_by_side_document(tmp_path: Path) -> None:
    out = tmp_path / "docs"
    _bench("bench/validate_sim.py", "--participants", "1", "--no-sensitivity",
           "--workers", "1", "--out", str(out))  # fmt: skip
    doc = (out / "validation.md").read_text()
    assert "| finding | paper | simulation | agrees |" in doc
    assert "start bump" in doc and "calibration" in doc
    assert list(out.glob("validation-*.png"))


def test_chunk_compression_reads_a_dry_runs_recordings(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    assert main(["dry-run", str(REPO / "protocols/smoke.yaml"), "--participant", "SIM01",
                 "--out", str(runs), "--json"]) == 0  # fmt: skip
    result: dict[str, Any] = json.loads(
        _bench("bench/chunk_compression.py", "--dir", str(runs), "--json")
    )
    settings = result["settings"]
    assert result["chunks"] > 0 and set(settings) == {f"zstd-{n}" for n in (1, 3, 5, 7, 9)} | {
        "lz4"
    }
    assert settings["zstd-3"]["ratio_to_zstd_3"] == 1.0
    assert all(s["bytes"] < result["uncompressed_bytes"] for s in settings.values())


def test_export_speed_reports_the_rows_it_wrote(tmp_path: Path) -> None:
    runs = tmp_path / "runs"
    assert main(["dry-run", str(REPO / "tests/live/data/two-trials.yaml"), "--participant",
                 "SIM01", "--out", str(runs), "--json"]) == 0  # fmt: skip
    result: dict[str, Any] = json.loads(
        _bench("bench/export_speed.py", str(runs), "--format", "parquet", "--json")
    )
    assert result["sessions"] == 1 and result["recordings"] == 3  # two trials, session-run1
    assert result["rows"] > 0 and result["tables"] >= 8
